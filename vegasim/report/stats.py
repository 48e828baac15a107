"""Means with 95% confidence intervals over replicates (seeds × viewpoint traces).

A replicate is one run of a (policy, device, configuration) cell with another seed or
viewpoint trace. The interval is Student's t on the replicates' values,
``mean ± t(0.975, n−1) · s / √n`` with ``s`` the sample standard deviation, so that a 0.5 dB
gap can be told from noise. With one replicate there is no interval (``half = None``).

An interval must stay inside its metric's range: SSIM is at most 1, ΔE and latency are
positive, a share lies in [0, 1]. :class:`Space` says where an interval is computed. Per-frame
bands (:func:`band_in`) of SSIM, ΔE and latency are computed in a log space and mapped back
(``log(1 − SSIM)``, ``log ΔE``, ``log latency``: their spread across replicates is
multiplicative, and the back-mapped interval cannot leave the range, however few the
replicates); the centre is then the mapped-back mean of the transformed values (a geometric
mean, equal to the plain mean for one replicate and within rounding of it for tight data).
Shares and frame rates, which can sit exactly on their bound (every deadline met), get the
plain interval clipped to the range (:func:`estimate_in`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

LEVEL = 0.95


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n`` replicates and the half-width of its 95% interval (None if n < 2)."""

    mean: float | None
    half: float | None
    n: int

    def fmt(self, digits: int = 2, scale: float = 1.0, suffix: str = "") -> str:
        """``31.20 ± 0.41`` (or ``31.20`` with one replicate, ``n/a`` with none); a negative
        mean with the minus sign (``−0.30``) that the report's differences use."""
        if self.mean is None:
            return "n/a"
        m = f"{self.mean * scale:.{digits}f}".replace("-", "−") + suffix
        return m if self.half is None else f"{m} ± {self.half * scale:.{digits}f}"


def t_quantile(n: int, level: float = LEVEL) -> float:
    """Two-sided Student-t quantile for ``n`` replicates (``n − 1`` degrees of freedom)."""
    from scipy.stats import t

    return float(t.ppf(0.5 + level / 2, n - 1))


def estimate(values: Iterable[float | None], level: float = LEVEL) -> Estimate:
    """Mean and interval half-width of the finite values among ``values``."""
    xs = np.asarray([float(v) for v in values if v is not None and math.isfinite(float(v))], float)
    n = int(xs.size)
    if n == 0:
        return Estimate(None, None, 0)
    m = float(xs.mean())
    if n < 2:
        return Estimate(m, None, 1)
    half = t_quantile(n, level) * float(xs.std(ddof=1)) / math.sqrt(n)
    return Estimate(m, half, n)


def band(
    series: Sequence[np.ndarray], level: float = LEVEL
) -> tuple[np.ndarray, np.ndarray | None]:
    """Pointwise mean and half-width over replicate series of equal length (``[R, T]``);
    NaNs (a replicate with no value there) are left out point by point."""
    a = np.asarray(series, float)  # [R, T]
    assert a.ndim == 2, "series: [R, T]"
    a = np.where(np.isfinite(a), a, np.nan)
    n = np.sum(np.isfinite(a), axis=0)
    with warnings.catch_warnings():  # all-NaN columns are expected (nobody showed that frame)
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(a, axis=0) if a.shape[0] else np.full(a.shape[1], np.nan)
        if a.shape[0] < 2:
            return mean, None
        sd = np.nanstd(a, axis=0, ddof=1)
    from scipy.stats import t

    q = np.where(n >= 2, t.ppf(0.5 + level / 2, np.maximum(n - 1, 1)), np.nan)
    half = q * sd / np.sqrt(np.maximum(n, 1))
    return mean, half


# -- intervals inside a metric's range --------------------------------------------------------
TINY = 1e-6
"""Where a log space floors its argument: an SSIM of exactly 1 (or a ΔE of exactly 0) reads
as 1 − 1e-6 (1e-6), so that a perfect frame has a finite log."""


@dataclass(frozen=True)
class Space:
    """Where an interval is computed, and the metric's range ``[lo, hi]``.

    ``linear``: the plain Student-t interval, clipped to the range; ``log``: the interval of
    ``log x`` mapped back (positive metrics); ``log1m``: of ``log(1 − x)`` (metrics at most 1,
    SSIM)."""

    kind: Literal["linear", "log", "log1m"] = "linear"
    lo: float = -math.inf
    hi: float = math.inf

    def forward(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        if self.kind == "log":
            return np.log(np.maximum(x, TINY))
        if self.kind == "log1m":
            return np.log(np.maximum(1.0 - x, TINY))
        return x

    def inverse(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, float)
        if self.kind == "log":
            x = np.exp(y)
        elif self.kind == "log1m":
            x = 1.0 - np.exp(y)
        else:
            x = y
        return np.clip(x, self.lo, self.hi)


LINEAR = Space()
SHARE = Space("linear", 0.0, 1.0)  # deadlines met, utilisation, computed share
NON_NEGATIVE = Space("linear", 0.0, math.inf)  # frame rate, PSNR
POSITIVE = Space("log", 0.0, math.inf)  # ΔE2000, latency
SSIM = Space("log1m", -1.0, 1.0)

SPACES: dict[str, Space] = {
    "psnr_db": NON_NEGATIVE,
    "ssim": SSIM,
    "delta_e2000": POSITIVE,
    "latency_ms": POSITIVE,
    "psnr_mean": NON_NEGATIVE,
    "ssim_mean": SSIM,
    "delta_e2000_mean": POSITIVE,
    "fps": NON_NEGATIVE,
    "deadline_met_ratio": SHARE,
}
"""The space of each per-frame column and summary key the report draws intervals of."""


def space_of(key: str) -> Space:
    """:data:`SPACES` entry for ``key`` (``utilisation.*`` are shares; anything else linear)."""
    if key.startswith("utilisation."):
        return SHARE
    return SPACES.get(key, LINEAR)


@dataclass(frozen=True)
class Interval:
    """A centre and its 95% interval ``[lo, hi]`` (both None with fewer than two values)."""

    centre: float | None
    lo: float | None
    hi: float | None
    n: int


def estimate_in(
    values: Iterable[float | None], space: Space = LINEAR, level: float = LEVEL
) -> Interval:
    """:func:`estimate` computed in ``space`` and mapped back (see the module docstring)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not xs:
        return Interval(None, None, None, 0)
    e = estimate(space.forward(np.asarray(xs)).tolist(), level)
    assert e.mean is not None  # xs is not empty
    centre = float(space.inverse(np.asarray(e.mean)))
    if e.half is None:
        return Interval(centre, None, None, e.n)
    a, b = (float(v) for v in space.inverse(np.array([e.mean - e.half, e.mean + e.half])))
    return Interval(centre, min(a, b), max(a, b), e.n)


def band_in(
    series: Sequence[np.ndarray] | np.ndarray, space: Space = LINEAR, level: float = LEVEL
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Pointwise centre, lower and upper bound over replicate series ``[R, T]`` (as
    :func:`band`), computed in ``space`` and mapped back: every bound lies in the metric's
    range. Bounds are None with fewer than two replicates."""
    a = np.asarray(series, float)
    assert a.ndim == 2, "series: [R, T]"
    y = np.where(np.isfinite(a), space.forward(np.where(np.isfinite(a), a, 0.0)), np.nan)
    mean, half = band(list(y), level)
    centre = space.inverse(mean)
    if half is None:
        return centre, None, None
    lo, hi = space.inverse(mean - half), space.inverse(mean + half)
    return centre, np.minimum(lo, hi), np.maximum(lo, hi)


def ratio_estimate(
    num: Sequence[float | None], den: Sequence[float | None], level: float = LEVEL
) -> Estimate:
    """The ratio of means ``q = mean(a) / mean(b)`` of paired values (``num[i]`` and
    ``den[i]`` from the same replicate; a pair with a None is left out), with its 95% interval
    by the delta method: the Student-t interval of the residuals ``a_i − q·b_i`` divided by
    ``|mean(b)|``. A ratio of means, not a mean of ratios: one replicate whose denominator is
    near zero cannot blow it up. ``mean`` None when the pairs' denominators average to zero
    or less (no headroom: there is nothing to take a share of)."""
    pairs = [
        (float(a), float(b))
        for a, b in zip(num, den, strict=True)
        if a is not None and b is not None and math.isfinite(float(a)) and math.isfinite(float(b))
    ]
    n = len(pairs)
    if n == 0:
        return Estimate(None, None, 0)
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    mb = float(b.mean())
    if not mb > 0:
        return Estimate(None, None, n)
    q = float(a.mean()) / mb
    if n < 2:
        return Estimate(q, None, 1)
    d = a - q * b
    half = t_quantile(n, level) * float(d.std(ddof=1)) / math.sqrt(n) / mb
    return Estimate(q, half, n)
