"""The numba fast path against the float64 oracle (and the real scene)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from vegasim.camera import Camera
from vegasim.gaussians import Gaussians
from vegasim.render import render
from vegasim.render.fast import draw, project
from vegasim.render.metrics import psnr
from vegasim.render.oracle import render_oracle
from vegasim.testing.scenes import edge_case_scene, surface_scene

REAL = (
    Path(__file__).resolve().parents[1]
    / ".."
    / "shared"
    / "data"
    / "real"
    / "fruit_drops_minimal.ply"
)


def assert_matches(img: np.ndarray, ref: np.ndarray) -> None:
    """The agreement the renderer promises: PSNR >= 80 dB and at most 0.1% of pixels off
    by more than 1e-3 in any channel."""
    assert np.isfinite(img).all()
    assert psnr(img, ref) >= 80.0
    bad = (np.abs(img.astype(np.float64) - ref) > 1e-3).any(axis=-1).mean()
    assert bad <= 1e-3


def _cam(w: int, h: int) -> Camera:
    return Camera.look_at((0.3, 0.1, -1.0), (0.0, 0.0, 3.0), width=w, height=h, fov_x_deg=70)


@pytest.mark.parametrize(
    "w,h,seed,deg",
    [(75, 53, 0, 3), (64, 48, 1, 0), (33, 17, 2, 1), (100, 61, 3, 2), (16, 16, 4, 3)],
)
def test_fast_matches_oracle_sh(w, h, seed, deg):
    cam = _cam(w, h)
    g = edge_case_scene(700, cam, seed=seed, sh_degree=deg)
    kw = dict(background=(0.2, 0.5, 1.0), depth=True, alpha=True, object_map=True)
    a = render(g, cam, **kw)
    b = render_oracle(g, cam, **kw)
    assert a.image.dtype == np.float32 and a.image.shape == (h, w, 3)
    assert_matches(a.image, b.image)
    np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-5)
    np.testing.assert_allclose(a.depth, b.depth, atol=1e-4 * float(np.abs(b.depth).max() + 1))
    assert (a.object_map != b.object_map).mean() <= 1e-3
    assert a.stats["n_drawn"] == b.stats["n_drawn"] > 0
    assert a.stats["tile_pairs"] == b.stats["tile_pairs"]
    assert abs(a.stats["blends"] - b.stats["blends"]) <= 1e-3 * b.stats["blends"]
    assert set(a.stats["timings_ms"]) == {"preprocess", "binning", "blend"}


def test_fast_matches_oracle_rgb_and_order():
    cam = _cam(70, 45)
    g = edge_case_scene(600, cam, seed=7)
    rng = np.random.default_rng(7)
    colors = rng.uniform(-0.2, 1.2, (g.n, 3)).astype(np.float32)  # negatives are clamped
    order = rng.permutation(g.n)[:450]  # a stale pipeline order over a subset
    for kw in (dict(colors=colors), dict(order=order), dict(colors=colors, order=order)):
        a = render(g, cam, object_map=True, **kw)
        b = render_oracle(g, cam, object_map=True, **kw)
        assert_matches(a.image, b.image)
        assert (a.object_map != b.object_map).mean() <= 1e-3
        assert a.stats["n_drawn"] == b.stats["n_drawn"]


def test_supplied_order_differs_from_depth_sort():
    cam = _cam(48, 32)
    g = surface_scene(3000, cam, seed=3, outside_fraction=0.0)
    sorted_img = render(g, cam).image
    depth = cam.to_view(g.means)[:, 2]
    assert np.array_equal(render(g, cam, order=np.argsort(depth, kind="stable")).image, sorted_img)
    back_to_front = render(g, cam, order=np.argsort(-depth, kind="stable")).image
    assert psnr(back_to_front, sorted_img) < 40


def test_tile_rectangle_limits_the_splat():
    from test_render_oracle import rect_edge_case

    g, cam, row = rect_edge_case()
    for backend in ("fast", "torch"):
        img = render(g, cam, backend=backend).image
        assert img[row, 32].max() == 0.0 and img[row, 31].max() > 0.0


def test_deterministic_bytes():
    cam = _cam(96, 64)
    g = surface_scene(5000, cam, seed=11)
    a = render(g, cam, depth=True, object_map=True)
    b = render(g, cam, depth=True, object_map=True)
    assert a.image.tobytes() == b.image.tobytes()
    assert a.depth.tobytes() == b.depth.tobytes()
    assert a.object_map.tobytes() == b.object_map.tobytes()


def _tile_view(img: np.ndarray, gy: int, gx: int) -> np.ndarray:
    """[gy, gx, 16, 16, 3] tiles of an image padded to the tile grid with NaN."""
    pad = np.full((gy * 16, gx * 16, 3), np.nan, np.float32)
    pad[: img.shape[0], : img.shape[1]] = img
    return pad.reshape(gy, 16, gx, 16, 3).swapaxes(1, 2)


def test_blending_some_tiles_gives_those_tiles_bit_for_bit():
    cam = _cam(75, 53)  # a partial last tile column and row
    gx, gy = (75 + 15) // 16, (53 + 15) // 16
    g = surface_scene(4000, cam, seed=5)
    bg = (0.1, 0.2, 0.3)
    whole = render(g, cam, background=bg).image
    rng = np.random.default_rng(5)
    tiles = rng.random((gy, gx)) < 0.4
    tiles[-1, -1] = True
    part = draw([project(g, cam)], cam, by_depth=True, background=bg, tiles=tiles).image
    a, b = _tile_view(part, gy, gx), _tile_view(whole, gy, gx)
    assert np.array_equal(a[tiles], b[tiles], equal_nan=True)
    rest = a[~tiles]
    assert np.all(np.isnan(rest) | (rest == np.float32(bg)))  # left out: the background
    assert not np.array_equal(whole, part)
    with pytest.raises(ValueError, match="tile grid"):
        draw([project(g, cam)], cam, by_depth=True, tiles=np.ones((gx, gy), bool))


def test_sets_projected_apart_draw_as_their_concatenation():
    """A record depends on its Gaussian alone: two sets projected apart and drawn together
    are the render of the two concatenated, bit for bit, by depth and in a merged sequence."""
    cam = _cam(96, 64)
    g = surface_scene(5000, cam, seed=9)
    cut = 2100
    a, b = g.take(np.arange(cut)), g.take(np.arange(cut, g.n))
    kw = dict(background=(0.3, 0.2, 0.1), depth=True, object_map=True)
    want = render(g, cam, **kw)
    got = draw([project(a, cam), project(b, cam)], cam, by_depth=True, **kw)
    for x, y in (
        (got.image, want.image),
        (got.depth, want.depth),
        (got.object_map, want.object_map),
    ):
        assert x.tobytes() == y.tobytes()
    assert got.stats["n_drawn"] == want.stats["n_drawn"]
    # Each set in its own (stale) order, merged by key as the player merges objects.
    rng = np.random.default_rng(9)
    oa, ob = rng.permutation(a.n), rng.permutation(b.n)
    ka, kb = (
        np.sort(rng.random(a.n)).astype(np.float32),
        np.sort(rng.random(b.n)).astype(np.float32),
    )
    seq = np.argsort(np.concatenate([ka, kb]), kind="stable")
    order = np.concatenate([oa, ob + cut])[seq]
    want = render(g, cam, order=order).image
    got = draw(
        [project(a, cam, order=oa), project(b, cam, order=ob)], cam, by_depth=False, sequence=seq
    )
    assert got.image.tobytes() == want.tobytes()


def test_coverage_is_where_drawing_a_set_can_change_the_image():
    cam = _cam(96, 64)
    g = surface_scene(3000, cam, seed=8)
    v = cam.to_view(g.means)
    some = np.flatnonzero(v[:, 0] / v[:, 2] < -0.4)  # a strip at the left of the view
    cover = project(g, cam, order=some).coverage(cam)
    assert cover.shape == (4, 6) and cover.any() and not cover.all()
    rest = np.setdiff1d(np.arange(g.n), some)
    with_some = _tile_view(render(g, cam).image, 4, 6)
    without = _tile_view(render(g, cam, order=_by_depth(g, cam, rest)).image, 4, 6)
    assert np.array_equal(with_some[~cover], without[~cover], equal_nan=True)
    assert not np.array_equal(with_some[cover], without[cover], equal_nan=True)


def _by_depth(g: Gaussians, cam: Camera, idx: np.ndarray) -> np.ndarray:
    """``idx`` in the rasterizer's own depth order (float32 view depths, stable)."""
    z = cam.to_view(g.means[idx])[:, 2].astype(np.float32)
    return idx[np.argsort(z, kind="stable")]


def test_empty_and_fully_culled():
    cam = _cam(20, 20)
    bg = (0.25, 0.5, 0.75)
    for g in (Gaussians.empty(), edge_case_scene(50, cam, seed=0).take(np.zeros(0, np.int64))):
        out = render(g, cam, background=bg, alpha=True, object_map=True)
        np.testing.assert_array_equal(out.image, np.broadcast_to(np.float32(bg), (20, 20, 3)))
        assert out.stats["n_drawn"] == 0 and (out.object_map == -1).all() and (out.alpha == 0).all()
    g = edge_case_scene(50, cam, seed=0)
    behind = g.take(np.flatnonzero(cam.to_view(g.means)[:, 2] <= 0.2))
    assert behind.n > 0 and render(behind, cam).stats["n_drawn"] == 0
    assert render(g, cam, order=np.array([], np.int64)).stats["n_drawn"] == 0


def test_numba_cache_dir_is_configured():
    from vegasim import _jit

    assert os.environ.get("NUMBA_CACHE_DIR")
    assert Path(os.environ["NUMBA_CACHE_DIR"]) == _jit.cache_dir()


def _real_scene():
    if not REAL.exists():
        pytest.skip(f"real scene not found at {REAL} (shared data absent)")
    from vegasim.scene.ply import read_ply

    return read_ply(REAL)


def _real_camera(g: Gaussians, w: int, h: int) -> Camera:
    # The sign faces +z with y down (a COLMAP-style scene): look back along -z at its centre,
    # far enough that its x extent fills ~80% of a 45-degree view.
    lo, hi = g.means.min(0).astype(np.float64), g.means.max(0).astype(np.float64)
    centre = (lo + hi) / 2
    dist = 0.5 * (hi[0] - lo[0]) / 0.8 / np.tan(np.radians(22.5))
    return Camera.look_at(
        centre + [0, 0, dist + (hi[2] - lo[2]) / 2],
        centre,
        width=w,
        height=h,
        fov_x_deg=45,
        up=(0, -1, 0),
    )


def test_real_scene_matches_oracle():
    g = _real_scene()
    cam = _real_camera(g, 150, 96)
    a = render(g, cam, alpha=True)
    b = render_oracle(g, cam, alpha=True)
    assert a.stats["n_drawn"] == b.stats["n_drawn"] > 0.9 * g.n  # it is framed
    assert b.alpha.mean() > 0.5  # and covers most of the view
    assert_matches(a.image, b.image)
    t = render(g, cam, backend="torch").image
    assert_matches(t, b.image)


def test_real_scene_full_size_is_finite():
    g = _real_scene()
    cam = _real_camera(g, 1352, 1014)
    out = render(g, cam, depth=True, alpha=True, object_map=True)
    assert np.isfinite(out.image).all() and np.isfinite(out.depth).all()
    assert 0.0 <= out.image.min() and out.image.max() < 2.0


def test_flat_splat_at_the_alpha_threshold_matches_the_oracle():
    """A huge splat whose opacity is float32(1/255), a hair above ALPHA_MIN: alpha equals the
    threshold to within float32 rounding over the whole image, and only the pixel at its
    centre passes in float64. Deciding the test on the float32 alpha drew every pixel (found
    by tests/test_render_robust.py's extreme inputs); the fast path decides it on the power."""
    cam = Camera(1, 3, 1.0, 6.0, np.eye(3), np.zeros(3))
    g = Gaussians(
        np.array([[0.0, 0.0, 1.0]]),
        np.array([[1.0, 0.0, 0.0, 0.0]]),
        np.exp(np.array([[0.0, 6.0, 6.0]])),
        np.array([1 / 255]),
        np.zeros((1, 1, 3)),
        np.zeros(1, np.int32),
    )
    colors = np.array([[0.9, 0.2, 0.1]], np.float32)
    kw = dict(colors=colors, background=(0.25, 0.5, 1.0), alpha=True)
    a, b = render(g, cam, **kw), render_oracle(g, cam, **kw)
    assert b.stats["blends"] == 1 and a.stats["blends"] == 1
    np.testing.assert_allclose(a.image, b.image, atol=1e-6)
    np.testing.assert_array_equal(a.alpha > 0, b.alpha > 0)


def test_offscreen_splats_whose_rectangle_reaches_the_view_are_drawn():
    """The preprocess culls a splat before its covariance only where a bound of its radius
    keeps the tile rectangle outside the grid: large splats centred beside or above the view
    still get the oracle's rectangles (and small ones there are culled alike)."""
    cam = _cam(64, 48)
    rng = np.random.default_rng(5)
    n = 400
    view = rng.uniform(-1.0, 1.0, (n, 3)) * [8.0, 8.0, 2.0] + [0.0, 0.0, 5.0]  # distinct depths
    means = cam.position + view @ cam.rotation.T  # view space -> world
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    scales = np.exp(rng.uniform(-5.0, 0.5, (n, 3)))
    g = Gaussians(
        means,
        q,
        scales,
        rng.uniform(0.05, 1.0, n),
        rng.normal(size=(n, 1, 3)) * 0.3,
        np.zeros(n, np.int32),
    )
    a, b = render(g, cam), render_oracle(g, cam)
    proj = cam.project(g.means)
    outside = (proj[:, 0] < 0) | (proj[:, 0] > 64) | (proj[:, 1] < 0) | (proj[:, 1] > 48)
    assert outside.sum() > n // 2  # most centres lie outside the view ...
    assert a.stats["n_drawn"] == b.stats["n_drawn"] > n - outside.sum()  # ... some still drawn
    assert a.stats["tile_pairs"] == b.stats["tile_pairs"]
    assert_matches(a.image, b.image)
