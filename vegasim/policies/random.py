"""``random``: the paper's baseline (Fig. 12): random objects under the same budgets.

Each frame the visible objects are shuffled (fresh objects still first, as in every policy)
and assigned with the same greedy rule and budgets as ``vega``: only the order differs, so
the gap between the two is what the priority is worth. Seeded from the run's seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .base import Decision, PolicyBase, View, greedy_assign


@dataclass(frozen=True)
class RandomPolicy(PolicyBase):
    """The paper's baseline (Fig. 12): the same greedy and budgets in a random order."""

    name: ClassVar[str] = "random"

    def initialize_state(self, seed: int) -> dict[str, Any]:
        return {"rng": np.random.default_rng(np.random.SeedSequence([int(seed), 0x52414E44]))}

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        objs = sorted(view.objects, key=lambda o: o.id)
        perm = state["rng"].permutation(len(objs))
        shuffled = [objs[i] for i in perm]
        order = [o for o in shuffled if o.fresh] + [o for o in shuffled if not o.fresh]
        return Decision(greedy_assign(order, view.budgets_ms, view.processors))
