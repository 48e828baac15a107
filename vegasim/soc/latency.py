"""Linear latency models: ``t_ms = a + Σ b_k · feature_k``.

A model belongs to one (task, processor) pair of a device profile. Features are named
quantities of the work (see :data:`FEATURES`); a model uses the subset it was calibrated on
and treats the others as zero. Predictions that are negative or not finite are errors, not
numbers: a profile that predicts them is broken and must say so.

Jitter is multiplicative and log-normal with mean 1: ``t · exp(σ·Z − σ²/2)``, Z ~ N(0, 1),
so that the mean latency stays the calibrated one whatever σ is.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

FEATURES: Mapping[str, str] = MappingProxyType(
    {
        "gaussians": "Gaussians the task processes",
        "gaussians_log2": "n·log2(n) for n Gaussians (a comparison sort such as the CPU quicksort)",
        "objects": "objects the task processes (culling, per-object dispatch)",
        "tile_pairs": "Gaussian-tile pairs the rasterizer blends (a 16×16 tile per pair)",
        "pixels": "pixels of the rendered image",
        "bytes": "bytes the task reads (a GOV switch loads a new big hash)",
    }
)


def n_log2_n(n: float) -> float:
    """n·log2(n), 0 for n <= 1: the feature of a comparison sort."""
    return float(n) * math.log2(n) if n > 1 else 0.0


@dataclass(frozen=True)
class LatencyModel:
    """``t_ms = a_ms + Σ coef[k] · features[k]`` for one (task, processor)."""

    a_ms: float
    coef: Mapping[str, float] = field(default_factory=dict)
    task: str = ""
    processor: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "coef", MappingProxyType(dict(self.coef)))
        where = f"{self.task}.{self.processor}" if self.task else "latency model"
        unknown = set(self.coef) - set(FEATURES)
        if unknown:
            raise ValueError(
                f"{where}: unknown feature(s) {sorted(unknown)}; known: {sorted(FEATURES)}"
            )
        for k, v in [("a_ms", self.a_ms), *self.coef.items()]:
            if not math.isfinite(v):
                raise ValueError(f"{where}: {k} = {v} is not finite")

    def predict_ms(self, **features: float) -> float:
        """The model's latency in milliseconds for the given features (others count as 0)."""
        t = self.a_ms
        for k, b in self.coef.items():
            t += b * features.get(k, 0.0)
        if not (t >= 0.0 and math.isfinite(t)):
            where = f"{self.task}.{self.processor}" if self.task else "latency model"
            raise ValueError(
                f"{where}: predicted latency {t} ms for {features} is not a finite non-negative number"
            )
        return t

    def predict_ns(self, **features: float) -> int:
        """:meth:`predict_ms` in integer nanoseconds (the DES kernel's unit)."""
        return int(round(self.predict_ms(**features) * 1e6))


class Jitter:
    """Seeded multiplicative log-normal jitter with mean 1, one σ per processor.

    Each processor draws from its own stream (spawned from the run's seed) so that adding a
    task on one processor does not shift the random numbers of another.
    """

    _BLOCK = 256  # normals drawn at a time: one numpy call per block, not per task

    def __init__(self, sigmas: Mapping[str, float], seed: int) -> None:
        names = sorted(sigmas)
        children = np.random.SeedSequence([seed, 0x5EED]).spawn(len(names))
        self._rngs = {n: np.random.default_rng(c) for n, c in zip(names, children)}
        self._sigma = dict(sigmas)
        # Normals drawn ahead, last one next (a block is the stream's next values, so the
        # factors are those of one draw per task, bit for bit).
        self._ahead: dict[str, list[float]] = {n: [] for n in names}

    def factor(self, processor: str) -> float:
        """One multiplicative factor for a task on ``processor`` (1.0 where σ = 0)."""
        s = self._sigma.get(processor, 0.0)
        if s == 0.0:
            return 1.0
        ahead = self._ahead[processor]
        if not ahead:
            ahead += self._rngs[processor].standard_normal(self._BLOCK).tolist()[::-1]
        return math.exp(s * ahead.pop() - 0.5 * s * s)
