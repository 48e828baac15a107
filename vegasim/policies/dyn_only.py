"""``dyn-only``: the Vega greedy with Eq. 8's proximity term dropped (``dyn + δ·age``): an
ablation showing what proximity is worth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .base import Decision, View, fresh_first, greedy_assign


@dataclass(frozen=True)
class DynOnlyPolicy:
    """Ablation of Eq. 8: the greedy by dyn + δ·age (no proximity)."""

    name: ClassVar[str] = "dyn-only"

    def initialize_state(self, seed: int) -> dict:
        return {}

    def decide(self, view: View, state: dict) -> Decision:
        order = fresh_first(view.objects, key=lambda o: o.dyn + view.delta * o.age)
        return Decision(greedy_assign(order, view.budgets_ms, view.processors))
