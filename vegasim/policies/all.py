"""``all``: Vega (Base) of Table 1: every visible object computed every frame, no deadline.

Placement follows :data:`vegasim.soc.BASE_PLACEMENT` where the configuration allows it (hash
and sort on the GPU; the MLP goes to the NPU by the configuration) and falls back to the
first allowed processor (the CPU in the ``cpu`` configuration). Budgets are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ..soc.configs import BASE_PLACEMENT
from .base import Decision, PolicyBase, View


@dataclass(frozen=True)
class AllPolicy(PolicyBase):
    """Vega (Base) in Table 1: every visible object computed every frame, whatever the deadline."""

    name: ClassVar[str] = "all"

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        want = BASE_PLACEMENT["hash"]
        proc = want if want in view.processors else view.processors[0]
        return Decision({o.id: proc for o in view.objects})
