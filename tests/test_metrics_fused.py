"""The fused metrics pass (:func:`vegasim.render.metrics.score`) against its oracles:
scikit-image's SSIM with vegasim's settings, colour-science's CIEDE2000, numpy's PSNR, and
against itself on 1 and 2 threads."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim.render import _lab_kernels as K
from vegasim.render import metrics as M

ROOT = Path(__file__).resolve().parents[1]
SSIM_TOL = 1e-10  # the issue asks for 1e-5; the kernels agree to rounding
DE_TOL = 1e-9  # per pixel, against colour-science (float64 both)


def _pair(shape, seed=0, noise=0.05):
    rng = np.random.default_rng(seed)
    a = rng.random(shape)
    return a, np.clip(a + rng.normal(0.0, noise, shape), 0.0, 1.0)


def _smooth(shape, seed=0):
    """A real-looking image: smooth gradients, a few hard-edged discs, mild noise."""
    rng = np.random.default_rng(seed)
    h, w = shape[:2]
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    img = np.stack(
        [0.5 + 0.4 * np.sin(3 * xx + c) * np.cos(2 * yy - c) for c in (0.0, 1.0, 2.0)], -1
    )
    for _ in range(4):
        cy, cx, rad = rng.random(3) * [h, w, max(h, w) / 4]
        img[(np.mgrid[0:h, 0:w][0] - cy) ** 2 + (np.mgrid[0:h, 0:w][1] - cx) ** 2 < rad**2] = (
            rng.random(3)
        )
    return np.clip(img + rng.normal(0, 0.01, img.shape), 0, 1)


def _rendered(w=96, h=64):
    """A ground-truth render of a synthetic scene and the same scene with a third of its
    Gaussians dropped (float32, as the player's images are)."""
    from vegasim.camera import Camera
    from vegasim.render import render
    from vegasim.testing.scenes import surface_scene

    cam = Camera.look_at((0, 0, 0), (0, 0, 1), width=w, height=h, fov_x_deg=60, up=(0, -1, 0))
    g = surface_scene(4000, cam, seed=3, sigma_px=1.5)
    keep = np.arange(g.n)[np.arange(g.n) % 3 != 0]
    return render(g.take(keep), cam).image, render(g, cam).image


@pytest.mark.parametrize(
    "shape", [(11, 11, 3), (12, 17, 3), (37, 53, 3), (48, 64, 3), (101, 160, 3)]
)
@pytest.mark.parametrize("kind", ["random", "smooth"])
def test_ssim_matches_scikit_image(shape, kind):
    if kind == "random":
        a, b = _pair(shape, seed=shape[0])
    else:
        b = _smooth(shape, seed=shape[1])
        a = np.clip(b + np.random.default_rng(1).normal(0, 0.03, shape), 0, 1)
    s = M.score(a, b)
    assert abs(s.ssim - M.ssim(a, b)) < SSIM_TOL
    assert abs(s.psnr_db - M.psnr(a, b)) < 1e-12 * abs(M.psnr(a, b))


def test_rendered_images_match_every_oracle():
    img, gt = _rendered()
    assert img.dtype == np.float32
    s = M.score(img, M.reference(gt), maps=True)
    assert abs(s.ssim - M.ssim(img, gt)) < SSIM_TOL
    assert s.psnr_db == pytest.approx(M.psnr(img, gt), rel=1e-12)
    assert 20.0 < s.psnr_db < 60.0  # a visibly different image: the terms are exercised
    ref_de = M.delta_e2000_map(img, gt)
    assert np.abs(s.delta_e_map - ref_de).max() < DE_TOL
    assert s.delta_e == pytest.approx(ref_de.mean(), abs=1e-12)
    # today's float32 ΔE is within its own stated 1e-3
    assert abs(s.delta_e - M.delta_e2000_fast(img, gt)) < 1e-3
    err = ((np.clip(img, 0, 1).astype(np.float64) - gt.astype(np.float64)) ** 2).mean(axis=2)
    np.testing.assert_allclose(s.error_map, err, rtol=1e-12, atol=1e-18)


def test_identical_and_constant_images():
    a = _smooth((40, 50, 3))
    s = M.score(a, a)
    assert s.psnr_db == M.PSNR_CAP_DB and s.delta_e == 0.0
    assert s.ssim == pytest.approx(1.0, abs=1e-15) and abs(s.ssim - M.ssim(a, a)) < SSIM_TOL
    c, d = np.full((32, 32, 3), 0.5), np.full((32, 32, 3), 0.6)
    c1 = (0.01 * 1.0) ** 2
    assert M.score(c, d).ssim == pytest.approx((2 * 0.5 * 0.6 + c1) / (0.25 + 0.36 + c1), rel=1e-12)
    assert abs(M.score(c, d).ssim - M.ssim(c, d)) < SSIM_TOL
    z = np.zeros((16, 16, 3))
    assert M.score(z, z).ssim == 1.0 and M.score(z, np.ones_like(z)).psnr_db == 0.0


def test_clipping_and_dtypes_as_today():
    a, b = _pair((30, 40, 3), seed=7, noise=0.3)
    a = a * 1.4 - 0.2  # outside [0, 1]: every metric clips first
    ref = M.reference(b * 1.2 - 0.1)
    s = M.score(a.astype(np.float32), ref)
    assert abs(s.ssim - M.ssim(a.astype(np.float32), b * 1.2 - 0.1)) < SSIM_TOL
    assert s.psnr_db == pytest.approx(M.psnr(a.astype(np.float32), b * 1.2 - 0.1), rel=1e-12)
    assert s.delta_e == pytest.approx(M.delta_e2000(a.astype(np.float32), b * 1.2 - 0.1), abs=1e-9)
    # integer input is read as float, like every other metric
    q = (b > 0.5).astype(np.int64)
    assert M.score(q, q.astype(np.float64)).psnr_db == M.PSNR_CAP_DB
    assert M.score(q, 1.0 - q).psnr_db == 0.0


def test_one_reference_serves_many_images():
    gt = _smooth((45, 61, 3), seed=4)
    ref = M.reference(gt)
    for seed in range(3):
        img = np.clip(gt + np.random.default_rng(seed).normal(0, 0.02 * (seed + 1), gt.shape), 0, 1)
        assert M.score(img, ref) == M.score(img, gt)


def test_reused_reference_buffers_give_the_same_terms():
    a, b = _smooth((40, 52, 3), seed=5), _smooth((40, 52, 3), seed=6)
    img = np.clip(a + 0.05, 0, 1).astype(np.float32)
    old = M.reference(a.astype(np.float32))
    new = M.reference(b.astype(np.float32), reuse=old)
    assert new.mean is old.mean  # overwritten, not allocated
    fresh = M.reference(b.astype(np.float32))
    assert all(
        np.array_equal(getattr(new, k), getattr(fresh, k)) for k in ("image", "mean", "var", "lab")
    )
    assert M.score(img, new) == M.score(img, fresh)
    other = M.reference(np.zeros((30, 30, 3)), reuse=fresh)  # another size: fresh arrays
    assert other.mean is not fresh.mean and M.score(img, fresh) == M.score(
        img, b.astype(np.float32)
    )


def test_bad_inputs():
    a = np.zeros((20, 20, 3))
    with pytest.raises(ValueError, match="shapes differ"):
        M.score(a, a[:15])
    with pytest.raises(ValueError, match=r"\[H, W, 3\]"):
        M.reference(np.zeros((20, 20)))
    with pytest.raises(ValueError, match="window exceeds"):
        M.reference(np.zeros((10, 40, 3)))


def test_an_images_lab_computed_once_scores_it_against_every_reference():
    """The display scores a held frame against each refresh's truth with the frame's Lab
    computed once (:func:`image_lab`): the same scores and maps, bit for bit, and the Lab is
    left as it was."""
    img = _smooth((40, 48, 3), seed=5).astype(np.float32) * np.float32(1.1)  # some above 1
    lab = M.image_lab(img)
    kept = lab.copy()
    for seed in (6, 7):
        ref = M.reference(_smooth((40, 48, 3), seed=seed))
        once, each = M.score(img, ref, maps=True, lab=lab), M.score(img, ref, maps=True)
        assert once[:3] == each[:3]
        assert np.array_equal(once.error_map, each.error_map)
        assert np.array_equal(once.delta_e_map, each.delta_e_map)
    assert np.array_equal(lab, kept)
    with pytest.raises(ValueError, match="image_lab"):
        M.score(img, ref, lab=lab[:, :, :40])


def test_reference_terms_are_scipys_filter():
    """The cached local means and variances are scikit-image's own (its Gaussian filter on
    the interior), to rounding."""
    from scipy.ndimage import gaussian_filter

    b = _smooth((30, 36, 3), seed=2)
    ref = M.reference(b)
    for c in range(3):
        mu = gaussian_filter(b[..., c], sigma=1.5, truncate=3.5, mode="reflect")
        var = gaussian_filter(b[..., c] ** 2, sigma=1.5, truncate=3.5, mode="reflect") - mu * mu
        np.testing.assert_allclose(ref.mean[:, c::3], mu[5:-5, 5:-5], rtol=0, atol=1e-15)
        np.testing.assert_allclose(ref.var[:, c::3], var[5:-5, 5:-5], rtol=0, atol=1e-15)


# -- ΔE2000 ------------------------------------------------------------------------------
def _de_colour(lab1, lab2):
    import colour

    return colour.delta_E(np.asarray(lab1, float), np.asarray(lab2, float), method="CIE 2000")


def _de_kernel(lab1, lab2):
    pairs = zip(np.asarray(lab1, float), np.asarray(lab2, float))
    return np.array([K.ciede2000(*p, *q, math.hypot(q[1], q[2])) for p, q in pairs])


def test_sharma_pairs_and_symmetry():
    from test_metrics import SHARMA

    lab1 = [p[0] for p in SHARMA]
    lab2 = [p[1] for p in SHARMA]
    np.testing.assert_allclose(_de_kernel(lab1, lab2), [p[2] for p in SHARMA], atol=1e-4)
    np.testing.assert_allclose(_de_kernel(lab1, lab2), _de_colour(lab1, lab2), atol=DE_TOL)
    np.testing.assert_allclose(_de_kernel(lab2, lab1), _de_colour(lab1, lab2), atol=DE_TOL)


def test_hue_branches():
    """Exactly and nearly opposite hues (the angle rules), an achromatic colour against a
    chromatic one, hue sums either side of 360, and the mean hue across 0/360."""
    pairs = [
        ((50, 20, 0), (50, -20, 0)),
        ((50, 0, 20), (50, 0, -20)),
        ((60, 10, 10), (40, -10, -10)),
        ((50, 20, 1e-9), (50, -20, 0)),
        ((50, 20, 1e-4), (50, -20, 0)),
        ((50, 0, 0), (50, 30, -30)),
        ((50, 30, -30), (50, 0, 0)),
        ((50, 0, 0), (70, 0, 0)),
        ((50, 30, 1), (50, 30, -1)),
        ((50, 30, 0), (50, 30, -1e-12)),
        ((50, -5, -30), (50, 5, -30)),
        ((50, 10, -40), (55, -30, 5)),
        ((50, -30, 5), (55, 10, -40)),
        ((20, 1e-3, 0), (20, 0, 1e-3)),
    ]
    lab1, lab2 = zip(*pairs)
    np.testing.assert_allclose(
        _de_kernel(lab1, lab2), _de_colour(lab1, lab2), atol=DE_TOL, rtol=1e-12
    )


@pytest.mark.parametrize("noise", [0.01, 0.05, 1.0])
def test_delta_e_map_matches_colour_science(noise):
    x, y = _pair((24, 32, 3), seed=3, noise=noise)
    if noise == 1.0:
        y = np.random.default_rng(4).random(x.shape)  # unrelated colours: every hue branch
    s = M.score(x, y, maps=True)
    assert np.abs(s.delta_e_map - M.delta_e2000_map(x, y)).max() < DE_TOL


def test_delta_e_edge_colours():
    vals = np.array([0.0, 0.02, 0.040449936, 0.04045, 0.5, 1.0, 1.3, -0.1])
    grid = np.stack(np.meshgrid(vals, vals, vals, indexing="ij"), -1).reshape(16, 32, 3)
    other = grid[::-1, ::-1]
    s = M.score(grid, other, maps=True)
    assert np.abs(s.delta_e_map - M.delta_e2000_map(grid, other)).max() < DE_TOL
    assert M.score(grid, grid).delta_e == 0.0


def test_lab_is_colour_sciences():
    import colour

    from vegasim.render._lab_kernels import SRGB_THRESHOLD

    assert SRGB_THRESHOLD == float(colour.models.eotf_inverse_sRGB(0.0031308))
    x = np.random.default_rng(5).random((200, 3))
    ours = np.array([K.lab(*p) for p in x])
    np.testing.assert_allclose(ours, M._lab_colour_science(x), rtol=0, atol=1e-10)


def test_kernel_building_blocks_match_libm():
    """The pow-free decoding and cube root, and R_T's polynomial angle, exp and sin, against
    libm over their whole ranges."""
    rng = np.random.default_rng(6)
    v = np.concatenate(
        [rng.uniform(K.SRGB_THRESHOLD, 1.0, 1500), [np.nextafter(K.SRGB_THRESHOLD, 1), 1.0]]
    )
    ours = np.array([K._decode(x) for x in v])
    assert np.abs(ours / ((v + 0.055) / 1.055) ** 2.4 - 1).max() < 4e-15
    assert K._decode(0.02) == 0.02 / 12.92 and K._decode(0.0) == 0.0
    t = np.concatenate([rng.uniform(1 / 512, 1.0002, 1500), [1 / 512, 1 / 64, 0.125, 1.0, 1.0002]])
    assert np.abs(np.array([K._cbrt(x) for x in t]) / np.cbrt(t) - 1).max() < 2e-15
    ang = rng.uniform(0, 2 * np.pi, 1500)
    deg = np.array([K._angle_deg(math.cos(a), math.sin(a)) for a in ang])
    want = np.degrees(np.arctan2(np.sin(ang), np.cos(ang))) % 360
    assert np.abs(deg - want).max() < 1e-12 and deg.min() >= 0 and deg.max() < 360
    y = rng.uniform(0, 40, 1500)
    assert np.abs(np.array([K._exp_neg(x) for x in y]) / np.exp(-y) - 1).max() < 1e-13
    x = rng.uniform(0, np.pi / 3, 1500)
    assert np.abs(np.array([K._sin(a) for a in x]) - np.sin(x)).max() < 1e-15


_unit = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(_unit, _unit, _unit, _unit, _unit, _unit), min_size=1, max_size=32))
def test_delta_e_property(pairs):
    """Any colour pairs: within 1e-9 of colour-science."""
    p = np.array(pairs, np.float64)
    lab1, lab2 = M._lab_colour_science(p[:, :3]), M._lab_colour_science(p[:, 3:])
    np.testing.assert_allclose(
        _de_kernel(lab1, lab2), _de_colour(lab1, lab2), atol=DE_TOL, rtol=1e-12
    )


# -- determinism -------------------------------------------------------------------------
def test_same_bits_on_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba's pool has one thread here")
    from vegasim._jit import numba_threads

    a, b = _pair((157, 203, 3), seed=9)
    a = a.astype(np.float32)
    out = []
    for n in (1, 2):
        with numba_threads(n):
            ref = M.reference(b)
            out.append((M.score(a, ref, maps=True), ref))
    (s1, r1), (s2, r2) = out
    assert s1[:3] == s2[:3]
    for u, v in (
        (s1.error_map, s2.error_map),
        (s1.delta_e_map, s2.delta_e_map),
        (r1.mean, r2.mean),
        (r1.var, r2.var),
        (r1.lab, r2.lab),
    ):
        assert np.array_equal(u, v)


_PROBE = """
import numpy as np
from vegasim.render import metrics as M
rng = np.random.default_rng(11)
b = rng.random((64, 80, 3)); a = np.clip(b + rng.normal(0, 0.05, b.shape), 0, 1).astype(np.float32)
s = M.score(a, M.reference(b), maps=True)
print(repr(s[:3]), hash(s.error_map.tobytes()), hash(s.delta_e_map.tobytes()))
"""


@pytest.mark.slow
def test_same_bits_for_the_haswell_target(tmp_path):
    """Compiled for ``NUMBA_CPU_NAME=haswell`` (AVX2) and for the host, the kernels give the
    same bits (no fastmath: no reordered sums, no fused multiply-adds). Compiles from cold."""
    outs = []
    for cpu in ("", "haswell"):
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": str(tmp_path / (cpu or "host")),
            "PYTHONHASHSEED": "0",
        }
        if cpu:
            env["NUMBA_CPU_NAME"] = cpu
        else:
            env.pop("NUMBA_CPU_NAME", None)
        r = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=True,
            timeout=600,
        )
        outs.append(r.stdout.strip())
    assert outs[0] == outs[1]
