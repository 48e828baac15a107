"""The renderer on inputs at the edge of what it can represent: huge but finite scales (once
a heap corruption in the fast path), means at and behind the near plane, extreme focal
lengths and opacities. Anything that runs the numba kernels on such inputs runs in a child
process, so that a crash fails the test instead of killing pytest.

The rule for huge scales is :data:`vegasim.render.common.SCALE_PX_MAX`: every backend caps a
Gaussian's linear scales, per view, at ``scale_cap * z``, so that no splat is drawn with a 2D
standard deviation above 1e5 px; the fast path, the torch twin and the oracle agree on the
result.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_render_fast import assert_matches

from vegasim.camera import Camera
from vegasim.gaussians import Gaussians
from vegasim.render.common import camera_consts, scale_cap
from vegasim.render.oracle import render_oracle

HERE = Path(__file__).resolve().parent
# Isotropic and one-axis-huge log-scales, as in the PLY that corrupted the heap.
HUGE_LOG_SCALES = [
    (40, 40, 40),
    (60, 60, 60),
    (80, 80, 80),
    (80, -3, -3),
    (-3, 60, -3),
    (40, -3, 80),
]


def _child(code: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter with this folder importable (numba's kernel cache
    is inherited through ``NUMBA_CACHE_DIR``)."""
    prelude = f"import sys; sys.path.insert(0, {str(HERE)!r})\n"
    return subprocess.run(
        [sys.executable, "-c", prelude + code], capture_output=True, text=True, timeout=timeout
    )


def _camera(w: int = 64, h: int = 48) -> Camera:
    return Camera.look_at((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), width=w, height=h, fov_x_deg=60)


def huge_scene() -> Gaussians:
    """80 ordinary Gaussians in front of the camera and, among them, six with huge log-scales
    (some isotropic, some with one huge axis, all at moderate opacity)."""
    rng = np.random.default_rng(5)
    n = 80
    means = rng.normal(size=(n, 3)) * [0.6, 0.4, 0.3] + [0.0, 0.0, 3.0]
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    log_s = rng.uniform(-4.0, -2.0, (n, 3))
    k = len(HUGE_LOG_SCALES)
    log_s[10 : 10 + k] = HUGE_LOG_SCALES
    opac = rng.uniform(0.2, 0.95, n)
    opac[10 : 10 + k] = 0.15
    return Gaussians(
        means,
        q,
        np.exp(log_s).astype(np.float32),
        opac,
        rng.normal(0, 0.3, (n, 9, 3)),
        (np.arange(n) % 3).astype(np.int32),
    )


def test_huge_scales_render_and_every_backend_agrees(tmp_path):
    out = tmp_path / "fast.npz"
    r = _child(
        "import numpy as np\n"
        "from test_render_robust import huge_scene, _camera\n"
        "from vegasim.render import render\n"
        "g, cam = huge_scene(), _camera()\n"
        "f = render(g, cam, alpha=True, object_map=True)\n"
        "t = render(g, cam, backend='torch', alpha=True)\n"
        f"np.savez({str(out)!r}, image=f.image, alpha=f.alpha, omap=f.object_map, torch=t.image,\n"
        "         n_drawn=f.stats['n_drawn'], pairs=f.stats['tile_pairs'], torch_pairs=t.stats['tile_pairs'])\n"
    )
    assert r.returncode == 0, (
        f"fast/torch render of huge scales died (rc {r.returncode}): {r.stderr[-2000:]}"
    )
    got = np.load(out)
    g, cam = huge_scene(), _camera()
    ref = render_oracle(g, cam, alpha=True, object_map=True)
    assert_matches(got["image"], ref.image)
    assert_matches(got["torch"], ref.image)
    np.testing.assert_allclose(got["alpha"], ref.alpha, atol=1e-5)
    assert (got["omap"] != ref.object_map).mean() <= 1e-3
    assert int(got["n_drawn"]) == ref.stats["n_drawn"] == g.n
    assert int(got["pairs"]) == int(got["torch_pairs"]) == ref.stats["tile_pairs"]
    # The six huge splats are drawn over every tile (4 x 3 of them), and they show: the four
    # huge along two or three axes cover the view, leaving 0.85^4 of the background at most.
    assert ref.stats["tile_pairs"] >= 6 * 12
    assert ref.alpha.min() >= 1.0 - 0.85**4 - 1e-6


def test_huge_scales_are_capped_by_the_documented_rule():
    """The image equals that of the same Gaussians with their scales capped by hand at
    ``scale_cap * z`` (z the view depth), which the oracle renders without any cap acting."""
    g, cam = huge_scene(), _camera()
    c = camera_consts(cam)
    z = cam.to_view(g.means)[:, 2]
    cap = scale_cap(c.fx, c.fy, c.tan_fovx, c.tan_fovy) * z
    capped = g.with_(scales=np.minimum(g.scales, cap[:, None]))
    assert (capped.scales < g.scales).sum() == 13  # the huge axes only
    # A capped splat is wide: 1e5 px standard deviation along its long axis.
    assert float(capped.scales.max() * c.fx / z[np.argmax(capped.scales.max(1))]) > 1e4
    assert_matches(render_oracle(g, cam).image, render_oracle(capped, cam).image)


def _render_cli(tmp_path: Path, g: Gaussians) -> subprocess.CompletedProcess:
    from vegasim.camera import write_cameras_json
    from vegasim.scene.ply import write_ply

    write_ply(tmp_path / "huge.ply", g)
    write_cameras_json(tmp_path / "cameras.json", [_camera()])
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "vegasim",
            "render",
            str(tmp_path / "huge.ply"),
            "--cameras",
            str(tmp_path / "cameras.json"),
            "--out",
            str(tmp_path / "view"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_huge_log_scales_in_a_ply_render_from_the_cli(tmp_path):
    """The largest log-scales the PLY reader accepts (13.8: 1e6 m, 1e7 px wide here) render
    through ``vegasim render``, capped, as the oracle renders them; the reproducer's 40..80
    are refused by the reader in one line. Neither crashes."""
    g = huge_scene()
    log_s = np.log(g.scales.astype(np.float64))
    edge = g.with_(scales=np.exp(np.minimum(log_s, 13.8)).astype(np.float32))
    r = _render_cli(tmp_path, edge)
    assert r.returncode == 0, f"vegasim render died (rc {r.returncode}): {r.stderr[-2000:]}"
    from vegasim.scene.ply import read_ply

    ref = render_oracle(read_ply(tmp_path / "huge.ply"), _camera())
    assert_matches(np.load(tmp_path / "view.npy"), ref.image)
    r = _render_cli(tmp_path, g)
    assert r.returncode in (0, 2), f"vegasim render died (rc {r.returncode}): {r.stderr[-2000:]}"
    if r.returncode == 2:
        assert r.stderr.count("\n") == 1 and "huge.ply" in r.stderr and "log-scale" in r.stderr, (
            r.stderr
        )


def test_bad_camera_and_tensors_are_one_line_errors():
    import torch

    from vegasim.render import render
    from vegasim.render.torch_twin import rasterize_torch

    g = huge_scene()
    cam = _camera()
    for bad in (float("nan"), float("inf")):
        # Camera refuses these itself; the renderer checks again for a camera that got by.
        nan_cam = Camera(cam.width, cam.height, cam.fx, cam.fy, cam.rotation, cam.position)
        object.__setattr__(nan_cam, "fx", bad)
        for backend in ("fast", "torch", "oracle"):
            with pytest.raises(
                ValueError, match=r"^camera fx must be a finite positive number"
            ) as e:
                render(g, nan_cam, backend=backend)
            assert "\n" not in str(e.value)
    arrays = [
        torch.from_numpy(np.array(a, np.float64))
        for a in (g.means, g.quats, g.scales, g.opacities, g.sh)
    ]
    for i, name in enumerate(("means", "quats", "scales", "opacities", "colors_or_sh")):
        bad = [a.clone() for a in arrays]
        bad[i].view(-1)[3] = float("nan") if i % 2 else float("inf")
        with pytest.raises(ValueError, match=rf"^{name} is not finite$"):
            rasterize_torch(*bad, cam)


# -- random extreme inputs ---------------------------------------------------------------


def check_extreme(case: dict) -> str:
    """Render one random extreme case with the fast path: either a ValueError (one line) or
    an image that is finite, within the bounds blending allows, and equal to the oracle's."""
    from vegasim.render import render

    n = len(case["means"])
    rng = np.random.default_rng(case["seed"])
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    colors = rng.uniform(0.0, 1.0, (n, 3)).astype(np.float32)
    try:
        cam = Camera(case["w"], case["h"], case["fx"], case["fy"], np.eye(3), (0.0, 0.0, 0.0))
        g = Gaussians(
            np.array(case["means"]),
            q,
            np.exp(np.array(case["log_scales"])).astype(np.float32),
            np.array(case["opacity"]),
            rng.normal(0, 1, (n, 4, 3)),
            np.zeros(n, np.int32),
        )
    except ValueError as e:
        assert "\n" not in str(e)
        return "rejected"
    bg = (0.25, 0.5, 1.0)
    try:
        out = render(g, cam, colors=colors, background=bg, alpha=True)
    except ValueError as e:
        assert "\n" not in str(e)
        return "rejected"
    img, alpha = out.image, out.alpha
    assert (
        img.shape == (case["h"], case["w"], 3)
        and np.isfinite(img).all()
        and np.isfinite(alpha).all()
    )
    assert 0.0 <= alpha.min() and alpha.max() <= 1.0
    # C + T bg, C a sum of colours in [0, 1] with weights adding up to 1 - T = alpha.
    a = alpha[..., None].astype(np.float64)
    assert img.min() >= 0.0 and (img <= a + (1.0 - a) * np.asarray(bg) + 1e-5).all()
    sh = render(g, cam, background=bg)
    assert np.isfinite(sh.image).all() and sh.image.min() >= 0.0
    if case["w"] * case["h"] <= 1024:
        ref = render_oracle(g, cam, colors=colors, background=bg, alpha=True)
        assert (
            out.stats["n_drawn"] == ref.stats["n_drawn"]
            and out.stats["tile_pairs"] == ref.stats["tile_pairs"]
        )
        assert np.abs(img.astype(np.float64) - ref.image).max() <= 1e-3
    return "rendered"


def explore(max_examples: int, derandomize: bool) -> dict:
    """Drive :func:`check_extreme` with hypothesis; returns how many cases rendered and how
    many were rejected."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    edge = st.sampled_from(
        [
            0.0,
            0.2,
            float(np.float32(0.2)),
            0.2000001,
            0.19999,
            1e-30,
            -1e-30,
            1e30,
            -1e30,
            3e38,
            -3e38,
        ]
    )
    coord = st.one_of(st.floats(-5.0, 5.0), st.floats(-1e6, 1e6), edge)
    depth = st.one_of(st.floats(-1.0, 10.0), st.floats(0.19, 0.21), st.floats(0.0, 1e7), edge)
    log_scale = st.one_of(
        st.floats(-100.0, 88.0), st.sampled_from([-100.0, -5.0, 0.0, 40.0, 60.0, 80.0, 88.0])
    )
    opacity = st.one_of(
        st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0, 1 / 255, np.nextafter(1 / 255, 0), 0.99])
    )
    focal = st.one_of(
        st.floats(1e-3, 1e4),
        st.floats(1e-3, 1e4),
        st.floats(1e-3, 1e4),
        st.sampled_from(
            [1e-300, 1e-30, 1e-6, 1e6, 1e30, 1e300, 0.0, -1.0, float("inf"), float("nan")]
        ),
    )
    gaussian = st.tuples(
        st.tuples(coord, coord, depth), st.tuples(log_scale, log_scale, log_scale), opacity
    )
    counts = {"rendered": 0, "rejected": 0}

    @settings(
        max_examples=max_examples,
        derandomize=derandomize,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(
        st.lists(gaussian, min_size=1, max_size=8),
        st.integers(1, 48),
        st.integers(1, 40),
        focal,
        focal,
        st.integers(0, 2**31),
    )
    def prop(gs, w, h, fx, fy, seed):
        case = {
            "means": [m for m, _, _ in gs],
            "log_scales": [s for _, s, _ in gs],
            "opacity": [o for _, _, o in gs],
            "w": w,
            "h": h,
            "fx": fx,
            "fy": fy,
            "seed": seed,
        }
        counts[check_extreme(case)] += 1

    prop()
    return counts


def _explore_in_child(max_examples: int, derandomize: bool) -> dict:
    r = _child(
        "import json\nfrom test_render_robust import explore\n"
        f"print(json.dumps(explore({max_examples}, {derandomize})))\n",
        timeout=1800,
    )
    assert r.returncode == 0, (
        f"the fast path died or failed on an extreme input (rc {r.returncode}):\n{r.stdout[-3000:]}{r.stderr[-6000:]}"
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_random_extreme_inputs_never_crash():
    counts = _explore_in_child(60, True)
    assert counts["rendered"] > 10 and counts["rejected"] > 0  # both branches were exercised


@pytest.mark.slow
def test_random_extreme_inputs_never_crash_long():
    counts = _explore_in_child(2000, False)
    assert counts["rendered"] > 100
