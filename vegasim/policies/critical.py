"""``critical``: our policy. The paper's Eq. 8 order, with two things the DES knows and the
greedy ignores.

1. **Observed latencies instead of a fixed margin.** The greedy holds back a fixed fraction of
   each budget (``player.safety_margin``) against jitter. This policy keeps the last
   ``window`` frames' actual/estimate ratios per processor (the engine reports them in the
   view) and scales each estimate by their ``quantile``; the budget then holds back only
   ``floor_margin``, and the frame's fixed part (cull, raster) is scaled by the worst of the
   processors' ratios, since the frame ends after it. Where latencies are steady it spends
   budget the fixed margin wastes; where they drift (thermal throttling, a busy phone) it
   backs off on its own. Until ``warmup`` ratios are known it uses the scenario's budgets
   (its margin), as ``vega`` does.
2. **The MLP on the NPU is on the critical path.** With an NPU, an object's MLP starts when
   its hash ends, and the raster waits for the last MLP: the frame ends after the last
   object's MLP, not after its hash and sort. So an object fits on ``p`` only if
   ``used[p] + t_p + t_mlp <= budget`` (its MLP may be the tail), and the NPU's total MLP time
   must fit the budget too (both compute processors feed it).

3. **Optionally, the object's real error** (``error_weight > 0``, rendering runs only): the
   engine reports what reusing each object last cost the image (its share of the image MSE
   when drawn reused, less its share when computed); the priority becomes
   ``prio + error_weight · e / e_max`` (``e_max`` the largest among the visible objects; an
   object never measured counts as ``e_max``). Eq. 8 cannot
   tell a large static background that is cheap to reuse from a moving actor that is not;
   the measured error can. With it, the timeline depends on the rendered images, so a
   ``--no-render`` run differs.

Processor choice when both fit is the paper's ratio rule, so differences against ``vega``
come from the budget, the critical path and (optionally) the error alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .base import REUSE, Decision, PolicyBase, View, fresh_first


@dataclass(frozen=True)
class CriticalPathPolicy(PolicyBase):
    """Eq. 8 order, budgets from observed latencies, the NPU's MLPs as the frame's tail."""

    name: ClassVar[str] = "critical"
    quantile: float = 0.95
    """Quantile of the recent actual/estimate ratios that scales each estimate."""
    window: int = 30
    """Frames of ratio history kept per processor."""
    warmup: int = 5
    """Ratios needed before they replace the scenario's safety margin."""
    floor_margin: float = 0.05
    """Fraction of the budget always held back (the raster's own jitter)."""
    error_weight: float = 0.0
    """Weight of the measured reuse error in the priority (0: Eq. 8 alone; see item 3)."""

    def __post_init__(self) -> None:
        if not 0.5 <= self.quantile <= 1.0:
            raise ValueError("quantile must lie in [0.5, 1]")
        if not 1 <= self.warmup <= self.window <= 10_000:
            raise ValueError("window and warmup must satisfy 1 <= warmup <= window <= 10000")
        if not 0.0 <= self.floor_margin < 1.0:
            raise ValueError("floor_margin must lie in [0, 1)")
        if self.error_weight < 0:
            raise ValueError("error_weight must be >= 0")

    def initialize_state(self, seed: int) -> dict[str, Any]:
        return {"ratios": {}}

    def _scale(self, state: dict[str, Any], view: View, proc: str) -> float | None:
        hist = state["ratios"].setdefault(proc, [])
        r = view.observed_ratio.get(proc)
        if r is not None and state.get("seen_frame") != view.frame:
            hist.append(float(r))
            del hist[: -self.window]
        if len(hist) < self.warmup:
            return None
        return max(1.0, float(np.quantile(hist, self.quantile)))

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        procs = list(view.processors) + (["npu"] if view.mlp_on_npu else [])
        seen = {p: self._scale(state, view, p) for p in procs}
        state["seen_frame"] = view.frame
        scales: dict[str, float] = {p: s for p, s in seen.items() if s is not None}
        if len(scales) < len(seen):
            # Not enough history: the scenario's margin, as vega uses it.
            budget = {p: view.budgets_ms[p] for p in view.processors}
            scales = {p: 1.0 for p in procs}
            budget_npu = max(view.budgets_ms.values(), default=0.0)
        else:
            # The serial part and the raster jitter too: scale them by the worst ratio.
            worst = max(scales.values())
            raw = max(0.0, view.period_ms - view.fixed_ms * worst) * (1.0 - self.floor_margin)
            budget = {p: raw for p in view.processors}
            budget_npu = raw
        used = {p: 0.0 for p in view.processors}
        npu_used = 0.0
        out: dict[int, str] = {}
        prio = {o.id: o.prio for o in view.objects}
        if self.error_weight > 0:
            known = [o.reuse_error for o in view.objects if o.reuse_error is not None]
            top = max(known, default=0.0)
            for o in view.objects:
                e = 1.0 if o.reuse_error is None or top <= 0 else o.reuse_error / top
                prio[o.id] += self.error_weight * e
        for o in fresh_first(view.objects, key=lambda o: prio[o.id]):
            mlp = (o.est_mlp_npu_ms or 0.0) * scales.get("npu", 1.0) if view.mlp_on_npu else 0.0
            best, best_ratio = REUSE, float("inf")
            for p in view.processors:
                t = o.est_ms[p] * scales[p]
                rem = budget[p] - used[p]
                if t + mlp <= rem and npu_used + mlp <= budget_npu:
                    ratio = rem / t if t > 0 else float("inf")
                    if best == REUSE or ratio < best_ratio:
                        best, best_ratio = p, ratio
            out[o.id] = best
            if best != REUSE:
                used[best] += o.est_ms[best] * scales[best]
                npu_used += mlp
        return Decision(out)
