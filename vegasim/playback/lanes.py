"""The processors' queues and lane servers: the one way the player holds a processor.

Each processor has one priority queue of ready tasks and one server process per lane: the
server pops the task with the lowest key (ties: first submitted), holds the lane for the
task's *actual* time (the latency model × jitter ÷ thermal speed, from
:meth:`vegasim.soc.Processor.duration_ns`), adds it to the processor's busy time, writes the
slice to the trace and calls the task's continuation, which submits whatever depended on it
(an MLP after its hash, the raster after the frame's last task). That is the queue
discipline of :class:`vegasim.core.PriorityResource` (non-preemptive, lower key first, FIFO
on ties) with one timeout per task and no process per task. One difference, deliberate:
tasks submitted at the same instant are all in the queue before an idle lane picks one, so
a batch the player dispatches at once is served in key order, not submission order.

Why not the kernel's ``PriorityResource`` with one process per task: the court timeline took
1.3 times the CPU time that way, and the same-instant difference changes every frame's schedule
(docs/architecture.md, "One lane mechanism"; ``benchmarks/player_bench.py lanes``).
tests/test_lanes.py checks these servers against that reference where the two agree.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Mapping
from heapq import heappop, heappush
from itertools import count
from typing import Any, Protocol

from ..core import Environment, Event
from ..soc.latency import LatencyModel
from ..soc.processor import Processor
from ..trace import NullTrace

QueueKey = tuple[int, ...]
"""A task's place in its processor's queue: lower first."""


class TaskBook(Protocol):
    """Where a task's lane time is booked: actual and estimated ns by processor."""

    act_ns: dict[str, int]
    est_ns: dict[str, int]


class HasProcessors(Protocol):
    """A device: its processors by name (:class:`vegasim.soc.Device`)."""

    @property
    def processors(self) -> Mapping[str, Processor]: ...


class Task:
    """One task run: what, where, its features and queue key, and its continuation."""

    __slots__ = (
        "task",
        "proc",
        "model",
        "feats",
        "key",
        "frame",
        "obj",
        "gaussians",
        "est_ms",
        "est_ns",
        "then",
        "start_ns",
        "end_ns",
        "track",
        "run",
    )

    def __init__(
        self,
        task: str,
        proc: str,
        model: LatencyModel,
        feats: Mapping[str, float],
        key: QueueKey,
        frame: int,
        obj: int,
        gaussians: int,
        then: Callable[[Task], None],
        run: TaskBook,
        est_ms: float | None = None,
        est_ns: int | None = None,
    ) -> None:
        self.task = task
        self.proc = proc
        self.model = model
        self.feats = feats
        self.key = key
        self.frame = frame
        self.obj = obj
        self.gaussians = gaussians
        self.then = then
        self.run = run
        # What a policy would expect (the model without jitter); callers that know it pass it
        # (and its ns, ``int(round(est_ms * 1e6))``).
        if est_ms is None:
            est_ms = model.predict_ms(**feats)
        self.est_ms = est_ms
        self.est_ns = int(round(est_ms * 1e6)) if est_ns is None else est_ns
        self.start_ns = self.end_ns = 0
        self.track = ""


class _Queue:
    __slots__ = ("name", "proc", "heap", "idle", "depth_ts", "depth")

    def __init__(self, name: str, proc: Processor) -> None:
        self.name, self.proc = name, proc
        self.heap: list[tuple[QueueKey, int, Task]] = []
        self.idle: list[Event] = []  # events of idle lanes, lowest lane first
        self.depth_ts, self.depth = -1, 0  # queue-depth counter sample waiting to be written


class Lanes:
    """Queues and lane servers of every processor of ``device`` on ``env``. ``tracing``
    (default: unless ``trace`` is a :class:`~vegasim.trace.NullTrace`) writes each task's
    slice and the queue depths; off, nothing is formatted that nobody would write."""

    def __init__(
        self, env: Environment, device: HasProcessors, trace: Any, *, tracing: bool | None = None
    ) -> None:
        self.env, self.trace = env, trace
        self.tracing = not isinstance(trace, NullTrace) if tracing is None else tracing
        # The trace's one-int counter fast path, when it has one (TraceWriter does).
        self._counter: Callable[[str, int, str, int], None] | None = (
            getattr(trace, "counter_int", None) if self.tracing else None
        )
        self._seq = count()
        self.queues = {n: _Queue(n, p) for n, p in device.processors.items()}
        for n, p in device.processors.items():
            for lane in range(p.lanes):
                track = n if p.lanes == 1 else f"{n}.{lane}"
                trace.track(track)
                env.process(self._serve(self.queues[n], track), name=f"lane {track}")

    def submit(self, t: Task) -> Task:
        """Queue ``t`` on its processor (waking an idle lane)."""
        q = self.queues[t.proc]
        heappush(q.heap, (t.key, next(self._seq), t))
        if self.tracing:
            now = int(self.env._now)
            if q.depth_ts != now:  # _depth, inlined: one call per task
                if q.depth_ts < 0:
                    pass
                elif self._counter is not None:
                    self._counter(f"queue {q.name}", q.depth_ts, "tasks", q.depth)
                else:
                    self.trace.counter(f"queue {q.name}", q.depth_ts, {"tasks": q.depth})
                q.depth_ts = now
            q.depth = len(q.heap)
        if q.idle:
            q.idle.pop(0).succeed()
        return t

    def _serve(self, q: _Queue, track: str) -> Generator[Event, Any, None]:
        """One lane: the hot loop of a run (one pass per task), so the queue-depth sample and
        the slice are written inline and the trace's task fast path is used when it has one
        (the bytes are those of :meth:`_depth` and ``trace.slice``)."""
        env, proc, heap, trace, tracing = self.env, q.proc, q.heap, self.trace, self.tracing
        name, idle, duration = q.name, q.idle, proc.duration_ns
        task_slice = getattr(trace, "task_slice", None) if tracing else None
        counter = getattr(trace, "counter_int", None) if tracing else None
        counter_name = f"queue {name}"
        while True:
            if not heap:
                ev = env.event()
                idle.append(ev)
                yield ev
                continue
            t: Task = heappop(heap)[2]
            start = int(env._now)
            if tracing:
                if q.depth_ts != start:
                    if q.depth_ts < 0:
                        pass
                    elif counter is not None:
                        counter(counter_name, q.depth_ts, "tasks", q.depth)
                    else:
                        trace.counter(counter_name, q.depth_ts, {"tasks": q.depth})
                    q.depth_ts = start
                q.depth = len(heap)
            dur = duration(t.model, t.feats, t.est_ms)
            t.start_ns = start
            yield env.timeout(dur)
            proc.busy_ns += dur
            t.end_ns = end = start + dur  # now
            t.track = track
            run = t.run
            act, est = run.act_ns, run.est_ns
            act[name] = act.get(name, 0) + dur
            est[name] = est.get(name, 0) + t.est_ns
            if task_slice is not None:
                task_slice(track, t.task, start, end, t.frame, t.obj, t.gaussians)
            elif tracing:
                trace.slice(
                    track,
                    t.task,
                    start,
                    end,
                    {"frame": t.frame, "object": t.obj, "gaussians": t.gaussians},
                )
            t.then(t)

    def _depth(self, q: _Queue, now: int, flush: bool = False) -> None:
        """Queue-depth counter: one sample per queue and instant (the last depth at it)."""
        if q.depth_ts != now or flush:
            if q.depth_ts >= 0:
                self.trace.counter(f"queue {q.name}", q.depth_ts, {"tasks": q.depth})
            q.depth_ts = -1 if flush else now
        q.depth = len(q.heap)

    def flush_counters(self) -> None:
        """Write the queue-depth samples still pending (at the end of the run)."""
        for q in self.queues.values():
            if q.depth_ts >= 0:
                self._depth(q, self.env.now, flush=True)
