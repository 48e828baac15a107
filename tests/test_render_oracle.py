"""The float64 oracle against hand-computed values of the 3DGS forward semantics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vegasim.camera import Camera
from vegasim.gaussians import Gaussians, rgb_to_sh_dc
from vegasim.render.common import SH_C0, SH_C1, TILE, camera_consts, eval_sh, tile_rect
from vegasim.render.oracle import _project_one, render_oracle


def _camera(w=64, h=32, fov=60.0) -> Camera:
    # Identity pose: view space = world space (x right, y down, z forward).
    fx = 0.5 * w / math.tan(math.radians(fov) / 2)
    return Camera(w, h, fx, fx, np.eye(3), np.zeros(3))


def _one(mean, scale, opacity=0.8, rgb=(1.0, 0.5, 0.25), quat=(1, 0, 0, 0), obj=0) -> Gaussians:
    sh = rgb_to_sh_dc(np.asarray([rgb], np.float32))[:, None, :]
    return Gaussians(
        np.asarray([mean], np.float32),
        np.asarray([quat], np.float32),
        np.asarray([scale], np.float32),
        np.asarray([opacity], np.float32),
        sh,
        np.asarray([obj], np.int32),
    )


def test_single_gaussian_matches_closed_form():
    cam = _camera()
    z = 4.0
    g = _one((0.1, -0.05, z), (0.05, 0.05, 0.05))
    out = render_oracle(g, cam, alpha=True, depth=True)
    # Hand-computed EWA covariance: Σ = s² I, J at the (unclamped) view point.
    x, y = 0.1, -0.05
    fx = cam.fx
    jac = np.array([[fx / z, 0, -fx * x / z**2], [0, fx / z, -fx * y / z**2]])
    cov = 0.05**2 * jac @ jac.T + 0.3 * np.eye(2)
    conic = np.linalg.inv(cov)
    mx = fx * x / z + cam.width / 2 - 0.5
    my = fx * y / z + cam.height / 2 - 0.5
    ys, xs = np.mgrid[0 : cam.height, 0 : cam.width]
    d = np.stack([mx - xs, my - ys], -1)
    power = -0.5 * np.einsum("...i,ij,...j->...", d, conic, d)
    a = np.minimum(0.99, np.float32(0.8) * np.exp(power))
    a = np.where(a >= 1 / 255, a, 0.0)
    # The 3-sigma square's tiles: radius from the larger eigenvalue.
    radius = math.ceil(3 * math.sqrt(np.linalg.eigvalsh(cov).max()))
    x0, y0, x1, y1 = tile_rect(mx, my, radius, camera_consts(cam).grid)
    inside = (xs >= x0 * TILE) & (xs < x1 * TILE) & (ys >= y0 * TILE) & (ys < y1 * TILE)
    a = np.where(inside, a, 0.0)
    rgb = np.maximum(SH_C0 * rgb_to_sh_dc(np.array([1.0, 0.5, 0.25])) + 0.5, 0)
    np.testing.assert_allclose(out.image, a[..., None] * rgb, atol=1e-6)
    np.testing.assert_allclose(out.alpha, a, atol=1e-6)
    np.testing.assert_allclose(out.depth, a * z, atol=1e-5)
    assert out.stats["n_drawn"] == 1
    assert out.stats["tile_pairs"] == (x1 - x0) * (y1 - y0)


def test_near_plane_and_behind_are_dropped():
    cam = _camera()
    for z in (0.2, 0.1, -1.0):
        out = render_oracle(_one((0, 0, z), (0.01,) * 3), cam, background=(0.1, 0.2, 0.3))
        assert out.stats["n_drawn"] == 0
        np.testing.assert_array_equal(
            out.image, np.broadcast_to(np.float32([0.1, 0.2, 0.3]), out.image.shape)
        )
    assert render_oracle(_one((0, 0, 0.2001), (0.0001,) * 3), cam).stats["n_drawn"] == 1


def rect_edge_case() -> tuple[Gaussians, Camera, int]:
    """One opaque Gaussian whose tile rectangle ends at pixel column 32 although its alpha
    at column 32 passes 1/255; returns it, the camera and the pixel row of its mean."""
    cam = _camera(64, 32)
    cc = camera_consts(cam)
    z, s = 4.0, 0.17
    mx_target = 2 * TILE - 9.5  # pixel column 32 starts tile 2
    for _ in range(3):  # the radius depends weakly on the position: settle it
        x = (mx_target + 0.5 - cam.width / 2) * z / cam.fx
        p = _project_one(np.array([x, 0.0, z]), np.array([1.0, 0, 0, 0]), np.full(3, s), cc)
        ca, cb, cc_ = p["conic"]
        r = math.ceil(3 * math.sqrt(np.linalg.eigvalsh(np.linalg.inv([[ca, cb], [cb, cc_]])).max()))
        mx_target = 2 * TILE - r + 0.5
    assert p["rect"][2] == 2  # tiles 0..1 only
    dx = p["mean2d"][0] - 32
    assert math.exp(-0.5 * p["conic"][0] * dx * dx) > 1 / 255  # the exact test would draw it
    return _one((x, 0.0, z), (s, s, s), opacity=1.0), cam, int(round(p["mean2d"][1]))


def test_tile_rectangle_limits_the_splat():
    """A pixel just outside the Gaussian's tile rectangle stays background even where alpha
    would pass 1/255 (the CUDA rasterizer never gives that tile the splat)."""
    g, cam, row = rect_edge_case()
    out = render_oracle(g, cam)
    assert out.image[row, 32].max() == 0.0
    assert out.image[row, 31].max() > 0.0


def test_alpha_clamp_and_early_stop():
    cam = _camera(16, 16)
    # Twenty opaque, large splats stacked in depth: 0.99 each, T drops by 100x per splat,
    # so the third one would take T below 1e-4 and the pixel stops after two (T = 1e-4).
    n = 20
    means = np.array([[0.0, 0.0, 2.0 + 0.1 * i] for i in range(n)], np.float32)
    colours = np.array([[1.0, 0, 0], [0, 1.0, 0]] + [[0, 0, 1.0]] * (n - 2), np.float32)
    g = Gaussians(
        means,
        np.tile([1, 0, 0, 0], (n, 1)),
        np.full((n, 3), 1.0),
        np.ones(n),
        np.zeros((n, 1, 3)),
        np.zeros(n, np.int32),
    )
    out = render_oracle(g, cam, colors=colours, alpha=True, background=(1, 1, 1))
    c = out.image[8, 8]
    np.testing.assert_allclose(c, [0.99 + 1e-4, 0.01 * 0.99 + 1e-4, 1e-4], rtol=1e-4)  # + T·bg
    np.testing.assert_allclose(out.alpha[8, 8], 1 - 1e-4, rtol=1e-6)


def test_sh_basis_directions():
    # Degree-1 SH: colour = C0 dc - C1 y c1 + C1 z c2 - C1 x c3 along the unit direction.
    rng = np.random.default_rng(0)
    sh = rng.normal(size=(5, 4, 3))
    d = rng.normal(size=(5, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    want = (
        SH_C0 * sh[:, 0]
        - SH_C1 * d[:, 1:2] * sh[:, 1]
        + SH_C1 * d[:, 2:3] * sh[:, 2]
        - SH_C1 * d[:, 0:1] * sh[:, 3]
    )
    np.testing.assert_allclose(eval_sh(sh, d), want)


def test_order_and_object_map():
    cam = _camera(32, 16)
    a = _one((0, 0, 2.0), (0.3,) * 3, opacity=0.6, rgb=(1, 0, 0), obj=7)
    b = _one((0, 0, 3.0), (0.3,) * 3, opacity=0.6, rgb=(0, 1, 0), obj=9)
    g = Gaussians.concat([a, b])
    sorted_out = render_oracle(g, cam, object_map=True)
    stale = render_oracle(g, cam, order=np.array([1, 0]), object_map=True)
    only_b = render_oracle(g, cam, order=np.array([1]))
    c = (8, 16)
    assert sorted_out.image[c][0] > sorted_out.image[c][1]  # red in front
    assert stale.image[c][1] > stale.image[c][0]  # the stale order puts green first
    assert sorted_out.object_map[c] == 7 and stale.object_map[c] == 9
    assert only_b.image[c][0] < 1e-6  # green only (red is 0 up to the SH round trip)
    assert sorted_out.object_map[0, 0] == -1 or sorted_out.image[0, 0].max() > 0


def test_bad_inputs():
    cam = _camera()
    g = _one((0, 0, 2), (0.1,) * 3)
    with pytest.raises(ValueError, match="colors"):
        render_oracle(g, cam, colors=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="order"):
        render_oracle(g, cam, order=np.array([3]))
    with pytest.raises(ValueError, match="background"):
        render_oracle(g, cam, background=(1, 2))
