"""What a policy sees and returns: a frozen :class:`View` in, a frozen :class:`Decision` out.

A policy is a small pure decision (docs/architecture.md, "Contracts"): its knobs are
dataclass fields, its running state is the dict that :meth:`Policy.initialize_state` returns
and that the engine passes back on every call. It never touches the simulator: everything it
may know is in the view. :class:`PolicyBase` gives the defaults (no state), so a policy is
a frozen dataclass with a ``name`` and a ``decide``.

The engine validates every decision (:func:`validate_decision`): each visible object must be
decided, nothing else may be, and each value must be ``"reuse"`` or a processor that the
configuration lets hash and sort run on. A bad decision is a :class:`PolicyError` naming the
policy.

Helpers shared by the greedy policies are here too: :func:`fresh_first` (objects with no
results yet go first in every policy) and :func:`greedy_assign` (the paper's §6.3 rule).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Protocol, runtime_checkable

from ..errors import UserError

REUSE = "reuse"


class PolicyError(UserError):
    """A policy returned a decision the engine cannot apply."""


@dataclass(frozen=True, slots=True)
class ObjectView:
    """One visible object, as a policy sees it.

    ``est_ms[p]`` is the estimated time of computing the object on compute processor ``p``:
    hash + sort, plus the MLP when the MLP runs on ``p`` too (no NPU). ``est_mlp_npu_ms`` is
    the NPU's MLP time where the configuration has an NPU (else None). ``reuse_error`` is what
    reusing the object cost the image when last measured: its share of the image MSE against
    ground truth (its squared error over the pixels it dominates, over all pixels) the last
    time it was drawn reused, less that share the last time it was computed (the encoder's
    own error, which computing cannot remove). None: not rendering, or never seen reused.
    """

    id: int
    dyn: float
    prox: float
    age: int
    fresh: bool
    gaussians: int
    distance: float
    prio: float
    est_ms: Mapping[str, float]
    est_mlp_npu_ms: float | None = None
    reuse_error: float | None = None


@runtime_checkable
class ErrorProbe(Protocol):
    """What an instrument policy may ask of the frame's real images (docs/policies.md,
    "Instruments"). The engine builds one per frame for a policy whose class sets
    ``needs_probe = True``, and only on a rendering run; asking costs host time, never
    simulated time."""

    def error_removed(self, ids: Sequence[int]) -> Mapping[int, float]:
        """For each visible object id in ``ids``: the image MSE against this frame's ground
        truth with every drawable object reused, less the MSE with that one object computed
        now (the others reused). Positive: computing it helps the image; negative: it hurts."""
        ...


@dataclass(frozen=True, slots=True)
class View:
    """A read-only snapshot of one frame at decision time.

    ``budgets_ms[p]`` is what the policy may spend on processor ``p``: the frame period minus
    the estimated serial part of the frame (``fixed_ms``: GOV switch, reconstruction, culling
    and the raster), times ``1 − safety_margin``. ``observed_ratio[p]`` is the last frame's
    actual over estimated time of every task that ran on ``p`` (the serial part and the
    raster included; None before any).
    """

    frame: int
    video_frame: int
    objects: tuple[ObjectView, ...]
    budgets_ms: Mapping[str, float]
    processors: tuple[str, ...]
    mlp_on_npu: bool
    delta: float
    period_ms: float
    fixed_ms: float
    safety_margin: float
    observed_ratio: Mapping[str, float | None]
    probe: ErrorProbe | None = None
    """Measurements of the real images, handed only to a policy that declares
    ``needs_probe`` (an instrument such as ``oracle``) on a rendering run; None otherwise."""

    def by_id(self) -> dict[int, ObjectView]:
        return {o.id: o for o in self.objects}


class Decision(Mapping[int, str]):
    """A frozen mapping object id -> ``"cpu"``, ``"gpu"`` (compute there) or ``"reuse"``.

    ``order`` (optional) is the order in which the computed objects' tasks queue on the
    lanes, first first: the ids of every computed object, each once. Without it the engine
    queues them by Eq. 8 priority, fresh objects first (:func:`fresh_first`).
    """

    __slots__ = ("_m", "order")
    _m: MappingProxyType[int, str]
    order: tuple[int, ...] | None

    def __init__(
        self,
        assign: Mapping[int, str] | Sequence[tuple[int, str]] = (),
        order: Sequence[int] | None = None,
    ) -> None:
        object.__setattr__(self, "_m", MappingProxyType(dict(assign)))
        object.__setattr__(self, "order", None if order is None else tuple(int(i) for i in order))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Decision is frozen")

    def __getitem__(self, key: int) -> str:
        return self._m[key]

    def __iter__(self) -> Iterator[int]:
        return iter(self._m)

    def __len__(self) -> int:
        return len(self._m)

    def __repr__(self) -> str:
        extra = "" if self.order is None else f", order={list(self.order)!r}"
        return f"Decision({dict(self._m)!r}{extra})"

    def computed(self) -> dict[int, str]:
        """Objects to compute and where."""
        return {k: v for k, v in self._m.items() if v != REUSE}


@runtime_checkable
class Policy(Protocol):
    """A scheduling policy: ``decide(view, state) -> Decision``."""

    name: ClassVar[str]

    def initialize_state(self, seed: int) -> dict[str, Any]:
        """Fresh running state for one run, from the run's seed."""
        ...

    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        """Which visible objects to compute, and where."""
        ...


@dataclass(frozen=True)
class PolicyBase(ABC):
    """The defaults of a policy: no running state. Subclass it as a frozen dataclass, give it
    a ``name`` and a :meth:`decide`; fields are knobs (``player.policy_params``)."""

    name: ClassVar[str] = "unnamed"
    needs_probe: ClassVar[bool] = False
    """True for an instrument that measures the images (``View.probe``): it plays only on a
    rendering run."""

    def initialize_state(self, seed: int) -> dict[str, Any]:
        """No state by default; override to keep some (seed any randomness from ``seed``)."""
        return {}

    @abstractmethod
    def decide(self, view: View, state: dict[str, Any]) -> Decision:
        """Which visible objects to compute, and where."""


def needs_probe(policy: Any) -> bool:
    """Whether ``policy`` declares that it measures the images (``needs_probe``)."""
    return bool(getattr(policy, "needs_probe", False))


def require_rendering(policy: Any, rendering: bool) -> None:
    """A one-line :class:`PolicyError` when a policy that measures the images is asked to play
    a timeline-only run (there are no images to measure)."""
    if needs_probe(policy) and not rendering:
        name = getattr(policy, "name", type(policy).__name__)
        raise PolicyError(
            f"policy {name!r} measures the rendered images, so it needs a rendering run: "
            "drop --no-render (or set output.render = true)",
            where="player.policy",
        )


def validate_decision(decision: Any, view: View, policy: str) -> Decision:
    """The decision, checked against the view; a :class:`PolicyError` naming the policy
    otherwise."""
    where = f"policy {policy!r}, frame {view.frame}"
    if not isinstance(decision, Mapping):
        raise PolicyError(
            f"decide() returned {type(decision).__name__}, not a Decision", where=where
        )
    visible = {o.id for o in view.objects}
    extra = [k for k in decision if k not in visible]
    if extra:
        raise PolicyError(
            f"decided object(s) {sorted(extra)[:5]} that are not visible", where=where
        )
    missing = sorted(visible - set(decision))
    if missing:
        raise PolicyError(f"no decision for visible object(s) {missing[:5]}", where=where)
    allowed = set(view.processors) | {REUSE}
    for k, v in decision.items():
        if v not in allowed:
            raise PolicyError(
                f"object {k}: {v!r} is not allowed here (allowed: {', '.join(sorted(allowed))})",
                where=where,
            )
    order = getattr(decision, "order", None)
    if order is not None:
        computed = {k for k, v in decision.items() if v != REUSE}
        if len(order) != len(set(order)) or set(order) != computed:
            raise PolicyError(
                "Decision.order must list every computed object once, and nothing else", where=where
            )
    return decision if isinstance(decision, Decision) else Decision(decision)


def fresh_first(
    objects: Sequence[ObjectView], key: Callable[[ObjectView], float]
) -> list[ObjectView]:
    """Objects with no results yet first, then by ``key`` descending; ties by id (stable)."""
    return sorted(objects, key=lambda o: (not o.fresh, -key(o), o.id))


def greedy_assign(
    order: Sequence[ObjectView], budgets_ms: Mapping[str, float], processors: Sequence[str]
) -> dict[int, str]:
    """The paper's §6.3 greedy: walk ``order``; an object goes to the processor where it fits
    (``est_ms[p] <= remaining[p]``); when it fits on several, to the one whose
    remaining-budget / execution-time ratio is smaller (the tighter fit; ties: the first in
    ``processors``); when it fits nowhere it is reused. Returns object id -> processor or
    ``"reuse"``."""
    remaining = {p: float(budgets_ms.get(p, 0.0)) for p in processors}
    out: dict[int, str] = {}
    for o in order:
        best, best_ratio = REUSE, float("inf")
        for p in processors:
            t = o.est_ms[p]
            rem = remaining[p]
            if t <= rem:
                ratio = rem / t if t > 0 else float("inf")
                if best == REUSE or ratio < best_ratio:
                    best, best_ratio = p, ratio
        out[o.id] = best
        if best != REUSE:
            remaining[best] -= o.est_ms[best]
    return out


def spent_ms(decision: Mapping[int, str], view: View) -> dict[str, float]:
    """Estimated time the decision puts on each compute processor."""
    by_id = view.by_id()
    out = {p: 0.0 for p in view.processors}
    for k, p in decision.items():
        if p != REUSE:
            out[p] += by_id[k].est_ms[p]
    return out
