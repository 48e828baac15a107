"""The paper's priority-based greedy (§6.3) and its two ablations: one class, three keys.

Visible objects are sorted by a key (fresh objects, which have no results yet, first); from
the highest, each object goes to the processor where its estimated time (hash + sort, + MLP
when the MLP shares that processor) fits the remaining budget, to the one with the smaller
remaining-budget / time ratio when both fit; an object that fits nowhere is reused. The
budgets already hold back the scenario's ``player.safety_margin`` (default 10%; 0 is the
paper's literal rule), which absorbs latency jitter: the DES runs the actual, jittered
times, so a schedule can still miss.

==========  =====================  =========================================================
name        key                    what it is
==========  =====================  =========================================================
vega        ``dyn + prox + δ·age``  Eq. 8, the paper's policy
dyn-only    ``dyn + δ·age``         ablation: what proximity is worth
prox-only   ``prox + δ·age``        ablation: what dynamicity is worth
==========  =====================  =========================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from .base import Decision, ObjectView, PolicyBase, View, fresh_first, greedy_assign

Key = Literal["prio", "dyn", "prox"]

_KEYS: dict[str, Callable[[ObjectView, float], float]] = {
    "prio": lambda o, delta: o.prio,
    "dyn": lambda o, delta: o.dyn + delta * o.age,
    "prox": lambda o, delta: o.prox + delta * o.age,
}


@dataclass(frozen=True)
class GreedyPolicy(PolicyBase):
    """The §6.3 greedy into the CPU/GPU budgets, in the order of ``key`` (see the module docstring)."""

    name: ClassVar[str] = "greedy"
    key: Key = "prio"
    """What to rank by: ``prio`` (Eq. 8), ``dyn`` (dyn + δ·age) or ``prox`` (prox + δ·age)."""

    def __post_init__(self) -> None:
        if self.key not in _KEYS:
            raise ValueError(f"key must be one of {', '.join(_KEYS)}, not {self.key!r}")

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        rank = _KEYS[self.key]
        order = fresh_first(view.objects, key=lambda o: rank(o, view.delta))
        return Decision(greedy_assign(order, view.budgets_ms, view.processors))


@dataclass(frozen=True)
class VegaPolicy(GreedyPolicy):
    """The paper's §6.3 greedy: objects by Eq. 8 priority (dyn + prox + δ·age) into the CPU/GPU budgets."""

    name: ClassVar[str] = "vega"


@dataclass(frozen=True)
class DynOnlyPolicy(GreedyPolicy):
    """Ablation of Eq. 8: the greedy by dyn + δ·age (no proximity)."""

    name: ClassVar[str] = "dyn-only"
    key: Key = "dyn"


@dataclass(frozen=True)
class ProxOnlyPolicy(GreedyPolicy):
    """Ablation of Eq. 8: the greedy by prox + δ·age (no dynamicity)."""

    name: ClassVar[str] = "prox-only"
    key: Key = "prox"
