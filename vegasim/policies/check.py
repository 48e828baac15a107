"""Checking a policy: the contract every policy must keep, and views to test one with.

:func:`check_policy` is what the project's own tests run on every registered policy, shipped
so that a policy written elsewhere goes through the same checks before it is compared with
the built-ins::

    from vegasim.policies import check_policy
    check_policy(MyPolicy())          # raises PolicyError naming the broken rule

:func:`build_view` and :func:`object_view` build the frozen :class:`View` a policy gets from
the engine, with defaults for everything a test does not care about.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

from .base import (
    REUSE,
    Decision,
    ErrorProbe,
    ObjectView,
    PolicyError,
    View,
    needs_probe,
    spent_ms,
    validate_decision,
)


class TableProbe:
    """An :class:`~vegasim.policies.base.ErrorProbe` that answers from a table (object id ->
    error removed; 0 for an id it lacks) and records what it was asked: for testing an
    instrument policy without rendering anything."""

    def __init__(self, removed: Mapping[int, float]) -> None:
        self.removed = dict(removed)
        self.asked: list[int] = []

    def error_removed(self, ids: Sequence[int]) -> dict[int, float]:
        self.asked += [int(i) for i in ids]
        return {int(i): float(self.removed.get(int(i), 0.0)) for i in ids}


def _probe_for(policy: Any, objects: Sequence[ObjectView]) -> ErrorProbe | None:
    """A table probe of fixed, distinct values for a policy that measures images (some
    negative: computing may hurt), else None."""
    if not needs_probe(policy):
        return None
    return TableProbe({o.id: ((o.id * 37) % 11 - 3) * 1e-5 for o in objects})


def object_view(
    id: int,
    *,
    est_ms: Mapping[str, float],
    prio: float | None = None,
    dyn: float = 0.5,
    prox: float = 0.5,
    age: int = 1,
    fresh: bool = False,
    gaussians: int = 1000,
    distance: float = 2.0,
    est_mlp_npu_ms: float | None = 0.5,
    reuse_error: float | None = None,
) -> ObjectView:
    """One visible object as a policy sees it; ``prio`` defaults to Eq. 8's ``dyn + prox +
    0.05·age`` (a fresh object has age 0)."""
    age = 0 if fresh else age
    if prio is None:
        prio = dyn + prox + 0.05 * age
    return ObjectView(
        int(id),
        float(dyn),
        float(prox),
        int(age),
        bool(fresh),
        int(gaussians),
        float(distance),
        float(prio),
        MappingProxyType(dict(est_ms)),
        est_mlp_npu_ms,
        reuse_error,
    )


def build_view(
    objects: Sequence[ObjectView],
    budgets_ms: Mapping[str, float],
    *,
    processors: Sequence[str] | None = None,
    mlp_on_npu: bool = True,
    frame: int = 5,
    video_frame: int | None = None,
    period_ms: float = 1000.0 / 30,
    fixed_ms: float = 5.0,
    safety_margin: float = 0.1,
    delta: float = 0.05,
    observed_ratio: Mapping[str, float | None] | None = None,
    probe: ErrorProbe | None = None,
) -> View:
    """A frame's view, as the engine builds it (``processors`` default to the budgets' keys)."""
    procs = tuple(processors if processors is not None else budgets_ms)
    ratios = observed_ratio if observed_ratio is not None else {p: None for p in (*procs, "npu")}
    return View(
        int(frame),
        int(frame if video_frame is None else video_frame),
        tuple(objects),
        MappingProxyType(dict(budgets_ms)),
        procs,
        bool(mlp_on_npu),
        float(delta),
        float(period_ms),
        float(fixed_ms),
        float(safety_margin),
        MappingProxyType(dict(ratios)),
        probe,
    )


def _fail(policy: Any, rule: str) -> PolicyError:
    return PolicyError(rule, where=f"policy {getattr(policy, 'name', type(policy).__name__)!r}")


def check_policy(policy: Any, *, seed: int = 7, budgeted: bool = False) -> None:
    """Run the contract checks on ``policy``; raises :class:`PolicyError` naming the first
    broken rule. The rules:

    1. every decision covers exactly the visible objects, with processors the configuration
       allows (``validate_decision``), for one and for two compute processors;
    2. fresh objects (no results yet) are computed whenever there is room for all of them;
    3. an empty view gives an empty decision;
    4. the same seed and the same views give the same decisions, frame after frame;
    5. with ``budgeted=True`` (for a policy that promises to keep to the view's budgets, as
       ``vega`` and ``random`` do; ``all`` and ``critical`` set their own), no decision plans
       more than a processor's budget.

    A policy that measures the images (``needs_probe``) gets a :class:`TableProbe` of fixed
    values in every view.
    """
    name = str(getattr(policy, "name", type(policy).__name__))
    for need in ("decide", "initialize_state"):
        if not callable(getattr(policy, need, None)):
            raise _fail(policy, f"has no {need}()")
    fresh = [
        object_view(i, est_ms={"cpu": 2.0, "gpu": 1.0}, prio=0.1, fresh=True) for i in (10, 11, 12)
    ]
    old = [object_view(i, est_ms={"cpu": 3.0, "gpu": 2.0}, prio=2.5 - 0.1 * i) for i in range(8)]
    room = sum(o.est_ms["cpu"] + (o.est_mlp_npu_ms or 0.0) for o in fresh)
    state = policy.initialize_state(seed)
    for procs in (("cpu",), ("cpu", "gpu")):
        objs = fresh + old
        view = build_view(objs, {p: room for p in procs}, probe=_probe_for(policy, objs))
        d = validate_decision(policy.decide(view, state), view, name)
        if any(d[o.id] == REUSE for o in fresh):
            raise _fail(policy, f"reused a fresh object although all fresh objects fit ({procs})")
        if budgeted:
            _check_budget(policy, d, view)
    empty = build_view([], {"cpu": 10.0, "gpu": 10.0}, probe=_probe_for(policy, []))
    if dict(validate_decision(policy.decide(empty, state), empty, name)):
        raise _fail(policy, "decided something for an empty view")

    def frame_objects(f: int) -> list[ObjectView]:
        return [
            object_view(
                i, est_ms={"cpu": 1.0 + i % 3, "gpu": 0.5 + i % 2}, prio=(i * 7 + f) % 5 * 0.3
            )
            for i in range(12)
        ]

    views = [
        build_view(
            frame_objects(f),
            {"cpu": 6.0, "gpu": 4.0},
            frame=f,
            observed_ratio={"cpu": 1.0 + 0.01 * f, "gpu": 0.98, "npu": 1.0},
            probe=_probe_for(policy, frame_objects(f)),
        )
        for f in range(12)
    ]

    def play() -> list[tuple[dict[int, str], tuple[int, ...] | None]]:
        st = policy.initialize_state(seed)
        out = []
        for v in views:
            d = validate_decision(policy.decide(v, st), v, name)
            if budgeted:
                _check_budget(policy, d, v)
            out.append((dict(d), getattr(d, "order", None)))
        return out

    if play() != play():
        raise _fail(policy, f"two runs with seed {seed} on the same views decided differently")


def _check_budget(policy: Any, d: Decision, view: View) -> None:
    spent = spent_ms(d, view)
    for p in view.processors:
        if spent[p] > view.budgets_ms[p] + 1e-9:
            raise _fail(
                policy,
                f"planned {spent[p]:.3f} ms on {p}, over its {view.budgets_ms[p]:.3f} ms budget "
                f"(frame {view.frame})",
            )
