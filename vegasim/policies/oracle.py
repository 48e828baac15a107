"""``oracle``: an instrument, not a player: the greedy on the true image error.

Every frame it asks the frame's :class:`~vegasim.policies.base.ErrorProbe` how much of the
image error computing each visible object now would remove: the image MSE against this
frame's ground truth with every drawable object reused, less the MSE with that one object
computed (the probe really renders both, :mod:`vegasim.playback.probe`). It then fills the
same budgets on the same processors as every other policy, with the same per-task estimates
(``est_ms``) and the same §6.3 placement rule (:func:`~.base.greedy_assign`):

1. fresh objects (no results yet, not drawn at all) first, by Eq. 8 priority, as in every
   policy;
2. then the other objects by error removed per millisecond (on the processor where the object
   is cheapest), largest first; an object whose computation would not lower the image error
   (removed ≤ 0: its reused results are as good, or better) is reused.

What it is: an upper *reference* for any policy that keeps to the budgets, measured on the
quantity the reports score (PSNR is a function of the image MSE). What it is not: a proven
optimum. Each object's gain is measured alone (objects that overlap interact), for this
frame only (computing an object also refreshes what later frames reuse), and the packing is
greedy. Its measurements cost nothing on the simulated timeline: the probe runs beside the
DES, as the quality measurement does, so a run of ``oracle`` has the frame times of any policy
that makes the same choices. It needs a rendering run; a timeline-only run with it is a
one-line error.

The probe is asked only about the objects that could still fit once the fresh ones are
placed (an object that fits no remaining budget is reused whatever it would remove), which
keeps its cost to the measurements that can change the decision.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .base import REUSE, Decision, ObjectView, PolicyBase, PolicyError, View, greedy_assign


@dataclass(frozen=True)
class OraclePolicy(PolicyBase):
    """An instrument: the greedy on the true image error removed per ms under the same budgets (an upper reference, not a proven optimum)."""

    name: ClassVar[str] = "oracle"
    needs_probe: ClassVar[bool] = True

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        if view.probe is None:
            raise PolicyError(
                "has no image measurements (View.probe): it plays only on a rendering run",
                where=f"policy {self.name!r}, frame {view.frame}",
            )
        procs = tuple(view.processors)
        fresh = sorted((o for o in view.objects if o.fresh), key=lambda o: (-o.prio, o.id))
        first = greedy_assign(fresh, view.budgets_ms, procs)
        left = dict(view.budgets_ms)
        for o in fresh:
            if first[o.id] != REUSE:
                left[first[o.id]] -= o.est_ms[first[o.id]]
        room = max((left.get(p, 0.0) for p in procs), default=0.0)
        ask = [
            o
            for o in sorted(view.objects, key=lambda o: o.id)
            if not o.fresh and _cheapest_ms(o, procs) <= room
        ]
        removed = view.probe.error_removed([o.id for o in ask]) if ask else {}
        gainful = [o for o in ask if removed[o.id] > 0.0]
        ranked = sorted(
            gainful,
            key=lambda o: (-removed[o.id] / max(_cheapest_ms(o, procs), 1e-9), o.id),
        )
        assign = {o.id: REUSE for o in view.objects}
        assign.update(greedy_assign(fresh + ranked, view.budgets_ms, procs))
        order = [o.id for o in fresh + ranked if assign[o.id] != REUSE]
        return Decision(assign, order=order)


def _cheapest_ms(o: ObjectView, procs: tuple[str, ...]) -> float:
    """The object's estimated time on the processor where it is cheapest."""
    return min(o.est_ms[p] for p in procs)
