"""Means and Student-t intervals over replicates (vegasim.report.stats)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vegasim.report.stats import band, estimate, t_quantile


def test_t_quantile_matches_tables():
    assert t_quantile(2) == pytest.approx(12.706, abs=1e-3)
    assert t_quantile(5) == pytest.approx(2.776, abs=1e-3)
    assert t_quantile(31) == pytest.approx(2.042, abs=1e-3)


def test_estimate_by_hand():
    e = estimate([30.0, 31.0, 32.0])
    assert e.mean == pytest.approx(31.0)
    assert e.half == pytest.approx(4.303 * 1.0 / math.sqrt(3), rel=1e-3)
    assert e.n == 3
    assert e.fmt(2) == f"31.00 ± {e.half:.2f}"


def test_one_replicate_has_no_interval_and_none_is_skipped():
    e = estimate([29.5, None, float("nan")])
    assert (e.mean, e.half, e.n) == (29.5, None, 1)
    assert e.fmt(1) == "29.5"
    assert estimate([]).fmt() == "n/a"


def test_a_negative_mean_is_written_with_the_minus_sign():
    e = estimate([-0.5, -0.1])
    assert e.fmt(2) == f"−0.30 ± {e.half:.2f}"
    assert estimate([-1.25]).fmt(1, 100.0, "%") == "−125.0%"


def test_band_pointwise_with_gaps():
    a = np.array([[1.0, 2.0, np.nan], [3.0, 4.0, np.nan], [5.0, 6.0, 7.0]])
    mean, half = band(a)
    assert mean[:2] == pytest.approx([3.0, 4.0])
    assert mean[2] == pytest.approx(7.0)
    assert half[0] == pytest.approx(t_quantile(3) * 2.0 / math.sqrt(3))
    assert np.isnan(half[2])  # one replicate there: no interval
    m1, h1 = band(a[:1])
    assert h1 is None and m1[0] == 1.0


def test_intervals_in_a_log_space_stay_inside_the_range():
    from vegasim.report.stats import POSITIVE, SHARE, SSIM, band_in, estimate_in

    # Two replicates (t = 12.7): the plain interval of an SSIM near 1 runs above 1...
    ssim = [0.990, 0.996]
    plain = estimate(ssim)
    assert plain.mean + plain.half > 1.0
    # ...the one computed in log(1 − SSIM) does not, and holds its centre, the mapped-back mean.
    e = estimate_in(ssim, SSIM)
    assert e.lo < e.centre < e.hi < 1.0
    assert e.centre == pytest.approx(1 - math.sqrt(0.010 * 0.004))
    assert estimate_in([0.99], SSIM) == type(e)(pytest.approx(0.99), None, None, 1)
    # A positive metric (ΔE, latency) stays positive; a share stays in [0, 1] (clipped, its
    # centre the plain mean: every deadline met is a share of exactly 1).
    d = estimate_in([0.2, 3.0], POSITIVE)
    assert 0 < d.lo < d.centre < d.hi and d.centre == pytest.approx(math.sqrt(0.6))
    s = estimate_in([1.0, 0.9], SHARE)
    assert (s.centre, s.hi) == (pytest.approx(0.95), 1.0) and s.lo >= 0.0
    c, lo, hi = band_in(np.array([[0.99, 1.0, np.nan], [0.999, 0.98, 0.9]]), SSIM)
    assert np.all(hi[:2] <= 1.0) and np.all(lo[:2] >= -1.0) and np.isnan(lo[2])
    assert c[2] == pytest.approx(0.9)  # one replicate there: its value, no interval
