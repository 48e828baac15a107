"""A frame's tasks on the processor lanes: the serial part, every computed object's task
graph (:class:`~.pipeline.Routing`), then the raster when the last of them ends.

:class:`FrameTasks` is one frame's book-keeping (tasks outstanding, busy time by processor,
each object's last task, the event that ends the frame); :class:`Dispatcher` submits tasks
to :class:`~.lanes.Lanes` with the right queue key, estimate and continuation. Queue keys:
``(-1,)`` for the serial part and the raster (first come, first served among themselves),
``(rank, slot)`` for object tasks (objects in the plan's order, one object's tasks in the
pipeline's slot order).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from itertools import count
from typing import Any

import numpy as np

from ..core import Environment, Event
from ..soc.latency import LatencyModel
from .lanes import Lanes, QueueKey, Task
from .pipeline import Estimates, ObjectTask, Routing
from .steps import Plan, SerialPart

FRAME_KEY: QueueKey = (-1,)

_Fixed = tuple[
    str, str, LatencyModel, Mapping[str, float], int, float, int, tuple[ObjectTask, ...], str
]
"""An object task's parts that are the same every frame (see :meth:`Dispatcher._fix`)."""
"""Queue key of the serial part and the raster."""


class FrameTasks:
    """Book-keeping of one frame's tasks (the lanes add each task's actual and estimated ns
    to ``act_ns`` and ``est_ns`` by processor as it ends). ``tracing``: keep each object's
    last task (``last_end``), which only the trace's arrows into the raster need."""

    __slots__ = (
        "k",
        "v",
        "truth",
        "preroll",
        "tracing",
        "outstanding",
        "done",
        "act_ns",
        "est_ns",
        "last_end",
        "raster",
        "raster_cb",
    )

    def __init__(
        self, k: int, v: int, env: Environment, preroll: bool, truth: int, *, tracing: bool = True
    ) -> None:
        self.k, self.v, self.truth, self.preroll, self.tracing = k, v, truth, preroll, tracing
        self.outstanding = 0
        self.done = env.event()
        self.act_ns: dict[str, int] = {}
        self.est_ns: dict[str, int] = {}
        self.last_end: dict[int, Task] = {}
        self.raster: Task | None = None
        self.raster_cb: Callable[[], None] | None = None

    def finished(self, t: Task) -> None:
        """An object task ended: the frame's raster goes once none is left (the pre-roll,
        which has no raster, ends then)."""
        if self.tracing:
            prev = self.last_end.get(t.obj)
            if prev is None or t.end_ns >= prev.end_ns:
                self.last_end[t.obj] = t
        self.outstanding -= 1
        if self.outstanding == 0:
            if self.raster_cb is not None:
                self.raster_cb()
            elif self.preroll:
                self.done.succeed()

    def observed(self) -> dict[str, float | None]:
        """Actual over estimated time by processor (what the next frame's view shows)."""
        return {
            p: a / e if (e := self.est_ns.get(p, 0)) > 0 else None for p, a in self.act_ns.items()
        }


class Dispatcher:
    """Submits a frame's tasks (see the module docstring)."""

    def __init__(
        self, lanes: Lanes, routing: Routing, estimates: Estimates, trace: Any, *, tracing: bool
    ) -> None:
        self.lanes, self.routing, self.est, self.trace, self.tracing = (
            lanes,
            routing,
            estimates,
            trace,
            tracing,
        )
        self.models = estimates.models
        self._flow = count(1)
        self._fixed: dict[tuple[str, int, str], _Fixed] = {}

    def task(
        self,
        run: FrameTasks,
        name: str,
        proc: str,
        feats: Mapping[str, float],
        key: QueueKey,
        obj: int,
        then: Callable[[Task], None],
        i: int = -1,
    ) -> Task:
        """A task of ``run``; per-object tasks (object index ``i``) take their estimate from
        the run's table."""
        est = self.est.table.get((name, proc, i)) if i >= 0 else None
        return Task(
            name,
            proc,
            self.models[(name, proc)],
            feats,
            key,
            run.k,
            obj,
            int(feats.get("gaussians", 0)),
            then,
            run,
            est,
        )

    def serial(self, run: FrameTasks, part: SerialPart, ended: Event) -> float:
        """Submit the serial part (``ended`` succeeds when its last task ends, at once when
        it has none); returns its estimate in ms."""

        def end(_t: Task) -> None:
            ended.succeed()

        ms = 0.0
        tasks = part.tasks
        last = len(tasks) - 1
        for j, s in enumerate(tasks):
            then = end if j == last else _noop
            t = self.lanes.submit(
                self.task(
                    run,
                    s.name,
                    self.routing.serial_on[s.name],
                    s.features,
                    FRAME_KEY,
                    s.obj,
                    then,
                    s.obj_index,
                )
            )
            ms += t.est_ns / 1e6
        if not tasks:
            ended.succeed()
        return ms

    def objects(self, run: FrameTasks, plan: Plan, index_of: Mapping[int, int]) -> None:
        """Submit the task graph of every computed object, ranks in the plan's order."""
        roots, submit = self.routing.roots, self.lanes.submit
        n_tasks = len(self.routing.tasks)
        for rank, (o, p) in enumerate(zip(plan.computed, plan.placed_on, strict=True)):
            i = index_of[o.id]
            run.outstanding += n_tasks
            for spec in roots:
                submit(self._task(run, spec, i, rank, o.id, p, None))

    def _task(
        self,
        run: FrameTasks,
        spec: ObjectTask,
        i: int,
        rank: int,
        oid: int,
        placed: str,
        parent: Task | None,
    ) -> Task:
        """Object ``oid``'s (index ``i``) task ``spec``, released by ``parent`` (None: at
        dispatch); its continuation traces the dependency and releases the task's own
        dependents before counting it finished."""
        fixed = self._fixed.get((spec.name, i, placed))
        if fixed is None:
            fixed = self._fix(spec, i, placed)
        name, proc, model, feats, gaussians, est_ms, est_ns, children, arrow = fixed
        if parent is None and not children:
            then: Callable[[Task], None] = run.finished
        else:

            def then(t: Task) -> None:
                if parent is not None and self.tracing:
                    self.trace.flow(
                        next(self._flow), parent.track, parent.start_ns, t.track, t.start_ns, arrow
                    )
                for c in children:
                    self.lanes.submit(self._task(run, c, i, rank, oid, placed, t))
                run.finished(t)

        return Task(
            name,
            proc,
            model,
            feats,
            (rank, spec.slot),
            run.k,
            oid,
            gaussians,
            then,
            run,
            est_ms,
            est_ns,
        )

    def _fix(self, spec: ObjectTask, i: int, placed: str) -> _Fixed:
        """What task ``spec`` of object index ``i`` placed on ``placed`` is in every frame:
        its processor, model, features, Gaussians, estimate (ms, ns), dependents and the
        name of the trace's arrow from the task that releases it."""
        name = spec.name
        own = self.routing.own[name]
        proc = placed if own is None else own
        feats = self.est.features[name][i]
        model = self.models[(name, proc)]
        est = self.est.table.get((name, proc, i))
        if est is None:
            est = model.predict_ms(**feats)
        fixed = (
            name,
            proc,
            model,
            feats,
            int(feats.get("gaussians", 0)),
            est,
            int(round(est * 1e6)),
            self.routing.children[name],
            f"{spec.after}->{name}",
        )
        self._fixed[(name, i, placed)] = fixed
        return fixed

    def raster(self, run: FrameTasks, feats: Mapping[str, float]) -> None:
        """Submit the frame's raster; the frame is done when it ends."""

        def shown(_r: Task) -> None:
            run.done.succeed()

        run.raster = self.lanes.submit(
            self.task(
                run,
                self.routing.pipeline.raster,
                self.routing.raster_on,
                feats,
                FRAME_KEY,
                -1,
                shown,
            )
        )

    def flows_into_raster(self, run: FrameTasks) -> None:
        """Trace arrows from each object's last task into the raster."""
        r = run.raster
        if not self.tracing or r is None:
            return
        for t in run.last_end.values():
            self.trace.flow(
                next(self._flow),
                t.track,
                t.end_ns - 1 if t.end_ns > t.start_ns else t.end_ns,
                r.track,
                r.start_ns,
                "into raster",
            )


def _noop(_t: Task) -> None:
    pass


def index_map(object_ids: np.ndarray, visible: np.ndarray) -> dict[int, int]:
    """Object id -> index, for the visible objects."""
    return dict(zip(object_ids[visible].tolist(), visible.tolist(), strict=True))
