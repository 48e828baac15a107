"""``optimal``: the exact two-budget selection problem of §6.3, as an upper bound to the greedy.

Maximise ``Σ prio(O)·(y_cpu(O) + y_gpu(O))`` subject to ``Σ y_p(O)·T_p(O) <= budget_p`` for each
compute processor ``p`` and ``y_cpu + y_gpu <= 1`` (the paper's formulation, with our budgets).
Fresh objects (no results yet) go first in every policy, so here their value is
``prio + M`` with ``M`` larger than the sum of every priority of the frame: a lexicographic
objective (as many fresh objects as fit, then the largest Σ prio).

Method: dynamic programming over a grid of both budgets (a 2-D knapsack where each item goes
in one of two bins or none). Times are rounded **up** to the grid step and budgets down, so
every DP solution is feasible for the true times; the DP is exact on the rounded problem
and can miss a true optimum only by that rounding (one step is ``max budget / resolution``,
0.5% of the budget at the default resolution of 200). The greedy's own solution is kept when
it scores higher (it may pack a budget to the last microsecond, which the rounded grid cannot
see), so ``optimal`` is never below ``vega`` in Σ prio. Cost: ``O(n · resolution²)`` numpy
work per frame (a few ms for 50 objects).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .base import REUSE, Decision, ObjectView, PolicyBase, View, fresh_first, greedy_assign


@dataclass(frozen=True)
class OptimalPolicy(PolicyBase):
    """The two-budget knapsack for the largest total priority (the greedy's bound), by DP on a fine grid of both budgets."""

    name: ClassVar[str] = "optimal"
    resolution: int = 200
    """Grid steps per budget (the larger budget is split into this many steps), 10 to 2000:
    the DP holds ``resolution²`` cells per object."""

    def __post_init__(self) -> None:
        if not (isinstance(self.resolution, int) and 10 <= self.resolution <= 2000):
            raise ValueError(
                f"resolution must be an integer from 10 to 2000, not {self.resolution!r}"
            )

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        objs = sorted(view.objects, key=lambda o: o.id)
        procs = tuple(view.processors)
        if len(procs) > 2:
            raise ValueError("optimal: at most two compute processors are supported")
        greedy = greedy_assign(fresh_first(objs, key=lambda o: o.prio), view.budgets_ms, procs)
        if not objs:
            return Decision({})
        m = 1.0 + sum(max(o.prio, 0.0) for o in objs)
        value = np.array([o.prio + (m if o.fresh else 0.0) for o in objs])
        dp_assign = _knapsack(objs, value, procs, view.budgets_ms, self.resolution)

        def score(a: Mapping[int, str]) -> float:
            return float(sum(v for o, v in zip(objs, value) if a[o.id] != REUSE))

        best = dp_assign if score(dp_assign) >= score(greedy) else greedy
        return Decision(best)


def _knapsack(
    objs: list[ObjectView],
    value: np.ndarray,
    procs: tuple[str, ...],
    budgets: Mapping[str, float],
    resolution: int,
) -> dict[int, str]:
    """The DP of the module docstring; returns object id -> processor or reuse."""
    b = [max(0.0, float(budgets.get(p, 0.0))) for p in procs] + [0.0] * (2 - len(procs))
    top = max(b)
    step = top / resolution
    if not step > 0:  # no budget, or one too small to grid (the greedy incumbent covers it)
        return {o.id: REUSE for o in objs}
    cap = [int(math.floor(x / step + 1e-9)) for x in b]
    big = 1 << 30
    w = np.full((len(objs), 2), big, np.int64)  # rounded-up times in steps; big = cannot go there
    for i, o in enumerate(objs):
        for j, p in enumerate(procs):
            x = o.est_ms[p] / step
            if x <= cap[j] + 1:  # anything larger cannot go there anyway
                w[i, j] = int(math.ceil(x - 1e-9))
    dp = np.zeros((cap[0] + 1, cap[1] + 1))
    choice = np.zeros((len(objs), cap[0] + 1, cap[1] + 1), np.int8)
    for i in range(len(objs)):
        new = dp.copy()
        c0, c1 = w[i]
        if c0 <= cap[0]:
            cand = dp[: cap[0] + 1 - c0, :] + value[i]
            better = cand > new[c0:, :]
            new[c0:, :][better] = cand[better]
            choice[i, c0:, :][better] = 1
        if c1 <= cap[1]:
            cand = dp[:, : cap[1] + 1 - c1] + value[i]
            better = cand > new[:, c1:]
            new[:, c1:][better] = cand[better]
            choice[i, :, c1:][better] = 2
        dp = new
    out: dict[int, str] = {}
    a0, a1 = cap
    for i in range(len(objs) - 1, -1, -1):
        c = choice[i, a0, a1]
        if c == 1:
            out[objs[i].id] = procs[0]
            a0 -= w[i, 0]
        elif c == 2:
            out[objs[i].id] = procs[1]
            a1 -= w[i, 1]
        else:
            out[objs[i].id] = REUSE
    return out
