"""Simulated processors: lanes, a latency table, busy time, power and heat.

A :class:`Processor` has ``lanes`` slots; its behaviour comes from data (the device
profile), never from branches on its name. It does not queue tasks itself: the player's lane
servers (:mod:`vegasim.playback.lanes`) hold its lanes, ask :meth:`Processor.duration_ns` how
long a task takes and add the time to ``busy_ns`` (docs/architecture.md, "One lane
mechanism", says why that is not the kernel's ``PriorityResource``).

Accounting:

- ``busy_ns`` is lane-time spent on tasks; utilisation over an interval is
  ``busy_ns / (lanes · interval)``.
- Energy: a processor draws ``idle_w`` all the time and ``active_w − idle_w`` more per
  fully busy processor, so ``E = idle_w·T + (active_w − idle_w)·busy_ns/lanes``.
- Thermal (optional): a heat state ``h`` follows utilisation with time constant ``tau_s``
  (first order: over an interval of length dt with busy fraction u, ``h ← u + (h − u)·e^(−dt/τ)``);
  past ``threshold`` throughput falls, ``speed = max(min_speed, 1 − slope·(h − threshold))``,
  and a task's time is divided by ``speed``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ..core import Environment
from .latency import Jitter, LatencyModel
from .profile import ProcessorSpec, ThermalSpec


class Processor:
    """A CPU, GPU, NPU (or any processor a profile names): ``lanes`` slots, busy time, power
    and heat."""

    __slots__ = (
        "env",
        "name",
        "spec",
        "thermal",
        "busy_ns",
        "_jitter",
        "_heat",
        "_heat_t",
        "_heat_busy",
    )

    def __init__(
        self,
        env: Environment,
        name: str,
        spec: ProcessorSpec,
        *,
        jitter: Jitter | None = None,
        thermal: ThermalSpec | None = None,
    ) -> None:
        self.env = env
        self.name = name
        self.spec = spec
        self.thermal = thermal
        self.busy_ns = 0
        self._jitter = jitter
        self._heat = 0.0
        self._heat_t = 0
        self._heat_busy = 0

    @property
    def kind(self) -> str:
        return self.spec.kind

    @property
    def lanes(self) -> int:
        return self.spec.lanes

    # -- time ----------------------------------------------------------------------------
    def speed(self) -> float:
        """Current throughput factor (1.0 unless the thermal model throttles)."""
        th = self.thermal
        if th is None:
            return 1.0
        now = self.env.now
        dt = now - self._heat_t
        if dt > 0:
            u = min(1.0, (self.busy_ns - self._heat_busy) / (dt * self.lanes))
            self._heat = u + (self._heat - u) * math.exp(-dt / (th.tau_s * 1e9))
            self._heat_t, self._heat_busy = now, self.busy_ns
        return max(th.min_speed, 1.0 - th.slope * max(0.0, self._heat - th.threshold))

    @property
    def heat(self) -> float:
        """The thermal heat state h in [0, 1] (0 when the thermal model is off)."""
        return self._heat

    def duration_ns(
        self, model: LatencyModel, features: Mapping[str, float], base_ms: float | None = None
    ) -> int:
        """Actual time of a task here: the model's time × jitter ÷ thermal speed, in ns.
        ``base_ms`` is the model's prediction when the caller already has it (the player
        precomputes its per-object estimates once)."""
        t_ms = model.predict_ms(**features) if base_ms is None else base_ms
        if self._jitter is not None:
            t_ms *= self._jitter.factor(self.name)
        return max(0, int(round(t_ms * 1e6 / self.speed())))

    # -- accounting ----------------------------------------------------------------------
    def utilisation(self, elapsed_ns: int) -> float:
        """Busy fraction over ``elapsed_ns`` of simulated time."""
        return self.busy_ns / (self.lanes * elapsed_ns) if elapsed_ns > 0 else 0.0

    def energy_j(self, elapsed_ns: int, busy_ns: int | None = None) -> float:
        """Energy in joules over ``elapsed_ns`` with ``busy_ns`` lane-time busy (default: all so far)."""
        busy = self.busy_ns if busy_ns is None else busy_ns
        s = self.spec
        return (s.idle_w * elapsed_ns + (s.active_w - s.idle_w) * busy / self.lanes) * 1e-9
