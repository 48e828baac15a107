"""Means with 95% confidence intervals over replicates (seeds × viewpoint traces).

A replicate is one run of a (policy, device, configuration) cell with another seed or
viewpoint trace. The interval is Student's t on the replicates' values,
``mean ± t(0.975, n−1) · s / √n`` with ``s`` the sample standard deviation, so that a 0.5 dB
gap can be told from noise. With one replicate there is no interval (``half = None``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

LEVEL = 0.95


@dataclass(frozen=True)
class Estimate:
    """A mean over ``n`` replicates and the half-width of its 95% interval (None if n < 2)."""

    mean: float | None
    half: float | None
    n: int

    def fmt(self, digits: int = 2, scale: float = 1.0, suffix: str = "") -> str:
        """``31.20 ± 0.41`` (or ``31.20`` with one replicate, ``n/a`` with none)."""
        if self.mean is None:
            return "n/a"
        m = f"{self.mean * scale:.{digits}f}{suffix}"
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


def band(series: Sequence[np.ndarray], level: float = LEVEL) -> tuple[np.ndarray, np.ndarray | None]:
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
