"""``prox-only``: the Vega greedy with Eq. 8's dynamicity term dropped (``prox + δ·age``): an
ablation showing what dynamicity is worth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .base import Decision, View, fresh_first, greedy_assign


@dataclass(frozen=True)
class ProxOnlyPolicy:
    """Ablation of Eq. 8: the greedy by prox + δ·age (no dynamicity)."""

    name: ClassVar[str] = "prox-only"

    def initialize_state(self, seed: int) -> dict:
        return {}

    def decide(self, view: View, state: dict) -> Decision:
        order = fresh_first(view.objects, key=lambda o: o.prox + view.delta * o.age)
        return Decision(greedy_assign(order, view.budgets_ms, view.processors))
