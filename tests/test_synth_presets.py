"""Presets: sizes like the paper's videos, ~20% moving in the kitchen, scenarios and traces."""

import numpy as np
import pytest

from vegasim.errors import UserError
from vegasim.scenario import load_scenario
from vegasim.scene.synth import PRESETS, build_preset
from vegasim.viewpoint import ViewpointTrace

SMALL = 0.05


@pytest.fixture(scope="module")
def scenes():
    return {name: build_preset(name, scale=SMALL) for name in PRESETS}


def _moving(scene, frames=(0, 7, 45, 89)):
    """Object ids whose Gaussians move or whose colour changes between the given frames."""
    gs = [scene.frame(i) for i in frames]
    out = set()
    for o in scene.objects:
        sl = gs[0].object_ids == o.id
        for g in gs[1:]:
            if (
                np.abs(g.means[sl] - gs[0].means[sl]).max() > 1e-4
                or np.abs(g.sh[sl, 0] - gs[0].sh[sl, 0]).max() > 1e-4
            ):
                out.add(o.id)
    return out


@pytest.mark.parametrize(
    "name,objects,total,frames",
    [
        ("quickstart", 6, 50_000, 90),
        ("kitchen", 49, 49 * 10_130, 300),
        ("court", 10, 10 * 25_210, 150),
    ],
)
def test_sizes(scenes, name, objects, total, frames):
    s = scenes[name]
    assert len(s.objects) == objects and s.n_frames == frames and s.fps == 30.0
    assert [o.id for o in s.objects] == list(range(objects))
    # Scaled down, small objects hit their floors: allow 15% over (20% for the tiny one).
    slack = 1.2 if name == "quickstart" else 1.15
    assert SMALL * total * 0.95 < s.n_gaussians < SMALL * total * slack


def test_quickstart_full_size():
    s = build_preset("quickstart")
    assert 40_000 <= s.n_gaussians <= 60_000
    assert s.n_gaussians == pytest.approx(50_000, rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("name,avg", [("kitchen", 10_130), ("court", 25_210)])
def test_full_size_average_per_object(name, avg):
    s = build_preset(name)
    assert s.n_gaussians / len(s.objects) == pytest.approx(avg, rel=0.03)


def test_kitchen_is_about_one_fifth_dynamic_as_measured(scenes):
    s = scenes["kitchen"]
    moving = _moving(s)
    assert moving == {o.id for o in s.objects if o.role == "dynamic"}
    assert len(moving) == 10  # 10/49 ≈ 20%, as the paper's Fig. 15


def test_court_is_mostly_dynamic(scenes):
    s = scenes["court"]
    moving = _moving(s, (0, 20, 70))
    assert len(moving) >= 7
    assert moving == {o.id for o in s.objects if o.role == "dynamic"}


def test_counts_are_heavy_tailed(scenes):
    counts = np.array([o.n_gaussians for o in build_preset("kitchen", scale=0.1).objects])
    assert counts.max() / np.median(counts) > 5
    top = np.sort(counts)[::-1]
    assert top[:4].sum() / counts.sum() > 0.3  # a few big objects (walls, counter, floor)


def test_rigs(scenes):
    for name, n in (("quickstart", 12), ("kitchen", 20), ("court", 31)):
        cams = scenes[name].rig(320, 240)
        assert len(cams) == n and cams[0].name == "cam_00" and cams[-1].name == f"cam_{n - 1:02d}"
        assert all(c.width == 320 and c.height == 240 for c in cams)


def test_build_preset_arguments():
    with pytest.raises(UserError, match="court, kitchen, quickstart"):
        build_preset("kitchn")
    with pytest.raises(UserError):
        build_preset("quickstart", frames=-1)
    assert build_preset("quickstart", scale=0.02, frames=7).n_frames == 7
    assert build_preset("quickstart", scale=0.02, frames=0).n_frames == 90


@pytest.mark.parametrize(
    "name,size",
    [
        ("quickstart", (480, 270)),
        ("kitchen", (1352, 1014)),
        ("court", (640, 360)),
    ],
)
def test_shipped_scenarios(scenes, name, size):
    sc = load_scenario(name)
    assert sc.scene.source == "preset" and sc.scene.preset == name
    assert (sc.render.width, sc.render.height) == size
    assert sc.network.trace == "traces/bw-constant-300.csv" and sc.description
    trace = ViewpointTrace.from_csv(sc.resolve_path(sc.viewpoint.trace, "viewpoint.trace"))
    video_s = scenes[name].n_frames / scenes[name].fps
    assert trace.duration_s >= 0.85 * video_s


def test_shipped_traces_are_what_the_script_makes():
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "traces"
    spec = importlib.util.spec_from_file_location("make_traces", root / "make_traces.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for fname, tr in mod.traces().items():
        shipped = ViewpointTrace.from_csv(root / fname)
        np.testing.assert_allclose(shipped.positions, tr.positions, atol=1e-7, err_msg=fname)
        np.testing.assert_allclose(shipped.quats, tr.quats, atol=1e-7, err_msg=fname)


def _visible(cam, lo, hi):
    """Whether a box intersects the view frustum (conservative plane test)."""
    planes = cam.frustum_planes()
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    return all((corners @ p[:3] + p[3] >= 0).any() for p in planes)


def test_kitchen_viewer_sees_the_cook_and_sometimes_looks_away(scenes):
    s = scenes["kitchen"]
    tr = ViewpointTrace.from_csv(
        load_scenario("kitchen").resolve_path("traces/kitchen-seated.csv", "t")
    )
    ids = {o.name: o.id for o in s.objects}
    seen = {"cook": [], "island": []}
    for t in np.arange(0, 10, 0.25):
        g = s.frame(min(int(t * 30), s.n_frames - 1))
        cam = tr.camera_at(float(t), 1352, 1014, 60.0)
        for name in seen:
            m = g.means[g.object_ids == ids[name]]
            seen[name].append(_visible(cam, m.min(0), m.max(0)))
        if t == 0:
            head = g.means[g.object_ids == ids["cook"]].max(0)
            u, v, z = cam.project(head[None])[0]
            assert z > 0 and 0 < u < 1352 and 0 < v < 1014
    for name, vis in seen.items():
        assert 0.5 < np.mean(vis) < 1.0, name  # mostly in view, out of it while the head turns
