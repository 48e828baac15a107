"""Image metrics against known values and the colour-science oracle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim.render import metrics as M

REAL = (
    Path(__file__).resolve().parents[1]
    / ".."
    / "shared"
    / "data"
    / "real"
    / "fruit_drops_minimal.ply"
)


def _images(seed=0, shape=(48, 64, 3), noise=0.05):
    rng = np.random.default_rng(seed)
    a = rng.random(shape)
    return a, np.clip(a + rng.normal(0.0, noise, shape), 0.0, 1.0)


def test_psnr_known_values():
    a = np.full((10, 12, 3), 0.4)
    assert M.psnr(a, a) == M.PSNR_CAP_DB == 100.0
    assert M.psnr(a + 0.1, a) == pytest.approx(20.0, abs=1e-9)  # MSE 0.01
    # Clipping first: 1.5 counts as 1.0 and -0.5 as 0.
    assert M.psnr(np.full_like(a, 1.5), np.full_like(a, 0.9)) == pytest.approx(
        -10 * math.log10(0.01)
    )
    assert M.psnr(np.full_like(a, -0.5), np.zeros_like(a)) == 100.0
    assert M.mse(a + 0.1, a) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="shapes"):
        M.psnr(a, a[:5])


def test_ssim_known_values():
    a = np.full((32, 32, 3), 0.5)
    b = np.full((32, 32, 3), 0.6)
    assert M.ssim(a, a) == pytest.approx(1.0)
    # Constant images: only the luminance term is left, (2 mu_a mu_b + C1) / (mu_a^2 + mu_b^2 + C1).
    c1 = (0.01 * 1.0) ** 2
    assert M.ssim(a, b) == pytest.approx((2 * 0.5 * 0.6 + c1) / (0.25 + 0.36 + c1), rel=1e-6)
    x, y = _images(1)
    assert 0.0 < M.ssim(x, y) < 1.0


# Sharma, Wu & Dalal (2005), "The CIEDE2000 color-difference formula: implementation notes",
# test pairs 1, 2, 7, 17, 25 and two more.
SHARMA = [
    ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
    ((50.0, 3.1571, -77.2803), (50.0, 0.0, -82.7485), 2.8615),
    ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
    ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
    ((50.0, 2.5, 0.0), (50.0, 0.0, -2.5), 4.3065),
    ((2.0776, 0.0795, -1.1350), (0.9033, -0.0636, -0.5514), 0.9082),
]


def test_ciede2000_fast_on_sharma_pairs():
    lab1 = np.array([p[0] for p in SHARMA], np.float32)
    lab2 = np.array([p[1] for p in SHARMA], np.float32)
    np.testing.assert_allclose(M._ciede2000(lab1, lab2), [p[2] for p in SHARMA], atol=1e-4)


def test_lab_matches_colour_science():
    x, _ = _images(2)
    np.testing.assert_allclose(M.srgb_to_lab(x), M._lab_colour_science(x), atol=2e-3)


@pytest.mark.parametrize("noise", [0.01, 0.05, 1.0])
def test_delta_e_fast_matches_colour_science_random(noise):
    x, y = _images(3, noise=noise)
    if noise == 1.0:
        y = np.random.default_rng(4).random(x.shape)  # unrelated colours: every hue branch
    ref = M.delta_e2000_map(x, y)
    fast = M.delta_e2000_fast_map(x, y)
    assert np.abs(fast - ref).max() < 1e-3
    assert abs(M.delta_e2000_fast(x, y) - M.delta_e2000(x, y)) < 1e-3


def test_delta_e_edge_colours():
    # Greys (achromatic: hue 0), black, white, primaries, and values outside [0, 1].
    vals = np.array([0.0, 0.02, 0.04045, 0.5, 1.0, 1.3, -0.1])
    grid = np.stack(np.meshgrid(vals, vals, vals, indexing="ij"), -1).reshape(7, 49, 3)
    other = grid[:, ::-1]
    assert np.abs(M.delta_e2000_fast_map(grid, other) - M.delta_e2000_map(grid, other)).max() < 1e-3
    assert M.delta_e2000(grid, grid) == 0.0 and M.delta_e2000_fast(grid, grid) == 0.0


def test_delta_e_fast_on_a_real_render():
    if not REAL.exists():
        pytest.skip(f"real scene not found at {REAL} (shared data absent)")
    from test_render_fast import _real_camera

    from vegasim.render import render
    from vegasim.scene.ply import read_ply

    g = read_ply(REAL)
    cam = _real_camera(g, 128, 80)
    ref = render(g, cam, background=(1, 1, 1)).image
    test = render(g.take(np.arange(0, g.n, 2)), cam, background=(1, 1, 1)).image  # half dropped
    d = M.delta_e2000_map(test, ref)
    assert d.mean() > 0.1
    assert np.abs(M.delta_e2000_fast_map(test, ref) - d).max() < 1e-3


@pytest.mark.skipif(not M.flip_available(), reason="flip-evaluator not installed")
def test_flip():
    x, y = _images(5, shape=(64, 64, 3))
    assert M.flip(x, x) == pytest.approx(0.0, abs=1e-6)
    assert 0.0 < M.flip(y, x) < 1.0


_unit = st.floats(0.0, 1.0, allow_nan=False, width=32)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(_unit, _unit, _unit, _unit, _unit, _unit), min_size=1, max_size=16))
def test_delta_e_fast_property(pairs):
    """Any colour pairs: the float32 path is within 1e-3 of colour-science, symmetric, and
    zero on identical colours."""
    p = np.array(pairs, np.float64)
    a, b = p[None, :, :3], p[None, :, 3:]
    fast = M.delta_e2000_fast_map(a, b)
    assert np.abs(fast - M.delta_e2000_map(a, b)).max() < 1e-3
    assert np.abs(fast - M.delta_e2000_fast_map(b, a)).max() < 1e-3
    assert M.delta_e2000_fast_map(a, a).max() == 0.0
