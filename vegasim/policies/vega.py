"""``vega``: the paper's priority-based greedy (§6.3).

Visible objects are sorted by Eq. 8 priority, ``prio = dyn + prox + δ·age`` (fresh objects,
which have no results yet, first); from the highest, each object goes to the processor where
its estimated time (hash + sort, + MLP when the MLP shares that processor) fits the remaining
budget, to the one with the smaller remaining-budget / time ratio when both fit; an object
that fits nowhere is reused. The budgets already hold back the scenario's
``player.safety_margin`` (default 10%; 0 is the paper's literal rule), which absorbs latency
jitter: the DES runs the actual, jittered times, so a schedule can still miss.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .base import Decision, View, fresh_first, greedy_assign


@dataclass(frozen=True)
class VegaPolicy:
    """The paper's §6.3 greedy: objects by Eq. 8 priority (dyn + prox + δ·age) into the CPU/GPU budgets."""

    name: ClassVar[str] = "vega"

    def initialize_state(self, seed: int) -> dict:
        return {}

    def decide(self, view: View, state: dict) -> Decision:
        order = fresh_first(view.objects, key=lambda o: o.prio)
        return Decision(greedy_assign(order, view.budgets_ms, view.processors))
