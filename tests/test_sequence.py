"""PLY sources: per-frame sequences and one PLY plus scripted motions; the build_scene factory."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vegasim.camera import Camera, write_cameras_json
from vegasim.errors import UserError
from vegasim.gaussians import Gaussians
from vegasim.scenario import Scenario
from vegasim.scenario_tables import MotionSpec, SceneConfig
from vegasim.scene import build_scene
from vegasim.scene.motion import compose
from vegasim.scene.ply import write_ply
from vegasim.scene.sequence import PlyMotion, PlySequence


def _gaussians(ids, seed=0, shift=0.0) -> Gaussians:
    ids = np.asarray(ids, np.int32)
    n = ids.size
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    means = rng.normal(size=(n, 3)) + ids[:, None] * 3.0 + shift
    return Gaussians(means, q, np.full((n, 3), 0.05), rng.uniform(0.2, 0.9, n),
                     rng.normal(size=(n, 4, 3)) * 0.1, ids)  # fmt: skip


IDS = [2, 0, 2, 1, 0, 2, 1, 2]  # unsorted on purpose: 0 x2, 1 x2, 2 x4


@pytest.fixture
def seq_dir(tmp_path):
    d = tmp_path / "seq"
    d.mkdir()
    for k, name in [(0, "f_1.ply"), (1, "f_2.ply"), (2, "f_10.ply")]:  # numeric, not lexical
        write_ply(d / name, _gaussians(IDS, seed=0, shift=float(k)))
    return d


# -- PlySequence ---------------------------------------------------------------------------
def test_sequence_orders_frames_by_number_and_gaussians_by_object(seq_dir):
    src = PlySequence(seq_dir, fps=24)
    assert src.n_frames == 3 and src.fps == 24 and src.name == "seq"
    assert [(o.id, o.n_gaussians) for o in src.objects] == [(0, 2), (1, 2), (2, 4)]
    order = np.argsort(IDS, kind="stable")  # [1, 4, 3, 6, 0, 2, 5, 7]
    for k in range(3):
        ref = _gaussians(IDS, shift=float(k))
        f = src.frame(k)
        np.testing.assert_array_equal(f.object_ids, [0, 0, 1, 1, 2, 2, 2, 2])
        np.testing.assert_array_equal(f.means, ref.means[order])
        np.testing.assert_array_equal(f.sh, ref.sh[order])
    assert len(src._cache) <= 2  # frames read on demand, at most two held
    with pytest.raises(IndexError):
        src.frame(3)
    assert PlySequence(seq_dir, frames=2).n_frames == 2


def test_sequence_count_mismatch_names_the_frame_file(seq_dir):
    write_ply(seq_dir / "f_10.ply", _gaussians([2, 0, 2, 1, 1, 2, 1, 2]))
    src = PlySequence(seq_dir)
    src.frame(1)
    with pytest.raises(UserError) as e:
        src.frame(2)
    msg = str(e.value)
    assert "f_10.ply" in msg and "object 0 has 1 Gaussians but 2 in frame 0" in msg


def test_sequence_sidecar_labels_apply_to_every_frame(seq_dir, tmp_path):
    (tmp_path / "l.json").write_text(json.dumps([5, 5, 5, 5, 3, 3, 3, 3]))
    src = PlySequence(seq_dir, tmp_path / "l.json")
    assert [(o.id, o.n_gaussians) for o in src.objects] == [(3, 4), (5, 4)]
    np.testing.assert_array_equal(src.frame(2).object_ids, [3] * 4 + [5] * 4)
    write_ply(seq_dir / "f_2.ply", _gaussians(IDS[:7]))
    with pytest.raises(UserError, match=r"f_2\.ply: 7 Gaussians but labels \(l\.json\)"):
        src.frame(1)


def test_sequence_without_labels_clusters_frame_0(tmp_path):
    d = tmp_path / "s"
    d.mkdir()
    for k in range(2):
        write_ply(d / f"{k}.ply", _gaussians(IDS, shift=float(k)), object_ids=False)
    src = PlySequence(d, cluster_objects=3)
    assert len(src.objects) == 3 and sum(o.n_gaussians for o in src.objects) == 8
    np.testing.assert_array_equal(src.frame(0).object_ids, src.frame(1).object_ids)


def test_sequence_bad_folders(tmp_path):
    with pytest.raises(UserError, match="folder not found"):
        PlySequence(tmp_path / "nope")
    (tmp_path / "e").mkdir()
    with pytest.raises(UserError, match="no .ply files"):
        PlySequence(tmp_path / "e")
    (tmp_path / "d").mkdir()
    write_ply(tmp_path / "d" / "a_1.ply", _gaussians(IDS))
    write_ply(tmp_path / "d" / "b_01.ply", _gaussians(IDS))
    with pytest.raises(UserError, match="frame number 1 appears twice"):
        PlySequence(tmp_path / "d")


def test_sequence_rig_from_cameras_json_and_params(seq_dir):
    src = PlySequence(seq_dir)
    h0 = src.content_hash()
    cam = Camera.look_at([0, 0, 10], [0, 0, 0], width=200, height=100, name="c0")
    write_cameras_json(seq_dir / "cameras.json", [cam])
    src = PlySequence(seq_dir)
    rig = src.rig(400, 200)
    assert len(rig) == 1 and rig[0].width == 400 and rig[0].fx == pytest.approx(2 * cam.fx)
    h1 = src.content_hash()
    assert h1 != h0  # the rig file is part of the content
    write_ply(seq_dir / "f_2.ply", _gaussians(IDS, seed=9))
    assert PlySequence(seq_dir).content_hash() not in (h0, h1)
    assert PlySequence(seq_dir).content_hash() == PlySequence(seq_dir).content_hash()


def test_sequence_bounds_cover_every_frame(seq_dir):
    src = PlySequence(seq_dir)
    lo, hi = src.bounds()
    for k in range(3):
        m = src.frame(k).means
        assert (m >= lo - 1e-6).all() and (m <= hi + 1e-6).all()


# -- PlyMotion -----------------------------------------------------------------------------
@pytest.fixture
def static_ply(tmp_path):
    write_ply(tmp_path / "s.ply", _gaussians(IDS, seed=3))
    return tmp_path / "s.ply"


def _spin_and_bounce():
    return (
        MotionSpec(object=2, kind="bounce", params={"height": 1.0, "period_s": 1.0}),
        MotionSpec(object=2, kind="spin", params={"period_s": 2.0, "axis": [0, 0, 1]}),
        MotionSpec(
            object=0, kind="path", params={"waypoints": [[0, 0, 0], [3, 0, 0]], "times_s": [0, 1]}
        ),
    )


def test_motion_moves_only_scripted_objects(static_ply):
    src = PlyMotion(static_ply, None, _spin_and_bounce(), fps=10, duration_s=2.0)
    assert src.n_frames == 20
    roles = {o.id: o.role for o in src.objects}
    assert roles == {0: "dynamic", 1: "static", 2: "dynamic"}
    rest = src.frame(0)
    f = src.frame(5)  # t = 0.5 s
    still = rest.object_ids == 1
    assert f.means[still].tobytes() == rest.means[still].tobytes()
    assert f.quats[still].tobytes() == rest.quats[still].tobytes()
    # Object 0: halfway along its path.
    obj0 = rest.object_ids == 0
    np.testing.assert_allclose(f.means[obj0], rest.means[obj0] + [1.5, 0, 0], atol=1e-5)
    # Object 2: its centroid at the top of the hop (the up of PLY scenes is -y), spun in place.
    obj2 = rest.object_ids == 2
    c0 = rest.means[obj2].astype(float).mean(0)
    np.testing.assert_allclose(f.means[obj2].astype(float).mean(0), c0 + [0, -1, 0], atol=1e-5)
    rot, tr = compose(src._by_object[2], 0.5, c0, c0)
    np.testing.assert_allclose(f.means[obj2], rest.means[obj2] @ rot.T + tr, atol=1e-5)
    # Scales, opacities and colours never change; identity is stable.
    for name in ("scales", "opacities", "sh", "object_ids"):
        assert getattr(f, name).tobytes() == getattr(rest, name).tobytes()


def test_motion_is_deterministic_and_bounds_cover_all_frames(static_ply):
    a = PlyMotion(static_ply, None, _spin_and_bounce(), fps=10, duration_s=2.0)
    b = PlyMotion(static_ply, None, _spin_and_bounce(), fps=10, duration_s=2.0)
    assert a.content_hash() == b.content_hash()
    assert a.frame(13).means.tobytes() == b.frame(13).means.tobytes()
    lo, hi = a.bounds()
    for k in range(a.n_frames):
        m = a.frame(k).means
        assert (m >= lo - 1e-5).all() and (m <= hi + 1e-5).all()
    c = PlyMotion(static_ply, None, _spin_and_bounce()[:2], fps=10, duration_s=2.0)
    assert c.content_hash() != a.content_hash()


def test_motion_unknown_object_and_truncation(static_ply):
    spec = MotionSpec(object=7, kind="spin", params={"period_s": 1})
    with pytest.raises(
        UserError, match=r"s\.toml: scene\.motions\[0\]\.object: no object 7.*0, 1, 2"
    ):
        PlyMotion(static_ply, None, [spec], where="s.toml")
    assert PlyMotion(static_ply, None, (), fps=30, duration_s=1.0, frames=5).n_frames == 5
    assert PlyMotion(static_ply, None, (), fps=30, duration_s=0.01).n_frames == 1


def test_motion_on_the_real_scene_and_its_rig(real_scene):
    ply = real_scene / "fruit_drops_minimal.ply"
    labels = real_scene / "fruit_drops_minimal.labels.json"
    spec = MotionSpec(object=4, kind="bounce", params={"height": 0.05, "period_s": 1.0})
    src = PlyMotion(ply, labels, [spec], fps=30, duration_s=1.0)
    assert src.n_gaussians == 4721 and len(src.objects) == 9
    f = src.frame(15)
    obj = f.object_ids == 4
    np.testing.assert_allclose(
        f.means[obj, 1].mean() - src.frame(0).means[obj, 1].mean(), -0.05, atol=1e-5
    )
    pytest.importorskip("vegasim.scene.rigs", reason="rigs (other engineer) not available")
    cams = src.rig(480, 270)
    assert len(cams) == 20
    mid = cams[len(cams) // 2 - 1 : len(cams) // 2 + 1]
    for c in mid:  # on the +z side looking down -z, image down = world +y (y-down scene)
        assert c.forward @ [0, 0, -1] > 0.99 and c.rotation[:, 1] @ [0, 1, 0] > 0.99
    # The whole card is in view of every camera.
    for c in cams:
        uvz = c.project(f.means)
        assert (uvz[:, 2] > 0).all()
        inside = (uvz[:, 0] >= 0) & (uvz[:, 0] < 480) & (uvz[:, 1] >= 0) & (uvz[:, 1] < 270)
        assert inside.mean() > 0.99


# -- the factory ---------------------------------------------------------------------------
def test_build_scene_dispatches_ply_sources(seq_dir, static_ply, tmp_path):
    toml = tmp_path / "x.toml"
    toml.write_text("")
    s = Scenario(
        scene=SceneConfig(source="ply-sequence", path="seq", frames=2), source_file=str(toml)
    )
    src = build_scene(s)
    assert isinstance(src, PlySequence) and src.n_frames == 2
    s = Scenario(
        scene=SceneConfig(
            source="ply-motion", path="s.ply", motions=_spin_and_bounce(), fps=10, duration_s=1.0
        ),
        source_file=str(toml),
    )
    src = build_scene(s)
    assert isinstance(src, PlyMotion) and src.n_frames == 10
    s = Scenario(scene=SceneConfig(source="ply-motion", path="missing.ply"), source_file=str(toml))
    with pytest.raises(UserError, match="scene.path: file not found"):
        build_scene(s)


def test_build_scene_preset_goes_to_synth(monkeypatch):
    synth = pytest.importorskip("vegasim.scene.synth", reason="synthetic presets not available")
    if not hasattr(synth, "build_preset"):
        pytest.skip("vegasim.scene.synth.build_preset not written yet")
    calls = {}

    def fake(name, *, seed, scale, frames):
        calls.update(name=name, seed=seed, scale=scale, frames=frames)
        return "scene"

    monkeypatch.setattr(synth, "build_preset", fake)
    s = Scenario(seed=7, scene=SceneConfig(preset="kitchen", scale=0.5, frames=12))
    assert build_scene(s) == "scene"
    assert calls == {"name": "kitchen", "seed": 7, "scale": 0.5, "frames": 12}
