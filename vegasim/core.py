"""The discrete-event kernel: environment, events and processes.

Everything in vegasim that takes simulated time goes through this module, and this module
knows nothing of the rest of vegasim (standard library only). It holds the
:class:`Environment` (the clock, the heap and the loop that pops it); the events a model
yields (events, timeouts, processes, conditions) and the kernel's exceptions live in
:mod:`vegasim.events` and are re-exported here, so ``vegasim.core`` keeps its whole surface.
Resources live in :mod:`vegasim.resources`, which builds on this module; the package
re-exports both (``from vegasim import Environment, Resource``), as SimPy's ``__init__`` does.

Time is an integer number of **nanoseconds**, so runs are exact and repeatable. Delays and
``until`` must be ints; ``now`` is an int. Inside, the heap keys and the clock are float64
holding those integers *exactly* (every integer up to 2**53 ns, 104 days, is a float64, and
sums of such integers below that bound are exact): CPython compares and adds floats faster
than ints past 2**30 (a 1 s simulation already needs two-digit ints), which is worth ~10%
on the timeout benchmark. A run that would pass 2**53 ns raises OverflowError. The event
queue is a heap of ``(time, seq, event)`` entries; ``seq`` grows with every insertion, so
events due at the same time fire in the order they were scheduled, never by chance.
"Urgent" entries (process starts, interrupts, the stop marker of ``run(until=t)``) draw their
``seq`` from a second counter that starts far below zero: at equal times they go before every
ordinary entry and keep their own order. That is SimPy's ``(time, priority, seq)`` order with
one integer less.

The surface copies SimPy's basics (``Environment.process/timeout/event/run/step/peek``,
``Event.succeed/fail``, ``AllOf``/``AnyOf``, ``Process.interrupt``, ``Resource`` and
``PriorityResource`` with ``with res.request() as req: yield req``), so models port over and
the two can be benchmarked on the same model. Deliberate differences:

* delays and ``until`` are non-negative ints (numpy integers are accepted), never floats;
* an uncaught error in a process surfaces from :meth:`Environment.run` as a
  :class:`SimulationError` naming the process, chained to the original exception;
* ``Resource.release`` takes effect at once and returns an already processed event (SimPy
  schedules a ``Release`` event), so a hand-over costs one heap entry, not two. Same-time
  events around a hand-over may therefore run in another order than in SimPy; everything
  else runs in SimPy's order exactly (the tests compare traces).

Speed comes from doing little per event: slotted objects, a callback list made only when a
callback is added, one tuple per heap entry, and a fast path for the common case of one
process waiting on an event (a process yielding a timeout or a request): the waiter sits in
``Event._proc`` and is resumed straight from the loop in :meth:`Environment.run`.

Tracing hook: a resource may carry an ``observer`` (:class:`ResourceObserver`) whose
``on_request``, ``on_grant`` and ``on_release`` are called with ``(resource, request, now)``;
``request.tag`` is an opaque label the caller may set (say, the task it serves) and
``request.proc`` the process that asked. Without an observer the cost is one ``is None`` test.
"""

from __future__ import annotations

from collections.abc import Generator, Iterable
from heapq import heappop, heappush
from itertools import count
from typing import Any

from .events import (
    _MAX_NS,
    _PROCESSED,
    _URGENT_BASE,
    PENDING,
    AllOf,
    AnyOf,
    Callback,
    Condition,
    ConditionValue,
    EmptySchedule,
    Event,
    Interrupt,
    Process,
    SimulationError,
    Timeout,
    _as_ns,
    _new,
    _StopSimulation,
)

__all__ = [
    "PENDING",
    "Infinity",
    "Interrupt",
    "SimulationError",
    "EmptySchedule",
    "Event",
    "Timeout",
    "Process",
    "Condition",
    "ConditionValue",
    "AllOf",
    "AnyOf",
    "Environment",
]

Infinity: float = float("inf")
"""What :meth:`Environment.peek` returns when nothing is scheduled."""


def _stop(ev: Event) -> None:
    """Callback that ends :meth:`Environment.run` when its ``until`` event is processed."""
    if ev._ok:
        raise _StopSimulation(ev._value)
    ev._defused = True
    raise _failure(ev)


def _failure(ev: Event) -> SimulationError:
    exc = ev._value
    who = f"process {ev.name!r}" if isinstance(ev, Process) else repr(ev)
    err = SimulationError(f"{who} failed at t={int(ev.env._now)} ns: {type(exc).__name__}: {exc}")
    err.__cause__ = exc
    return err


def _call(env: Environment, ev: Event, callbacks: list[Callback]) -> None:
    """Run *ev*'s callbacks; if one stops the run, keep the rest for when it goes on."""
    for i, callback in enumerate(callbacks):
        try:
            callback(ev)
        except _StopSimulation:
            if i + 1 < len(callbacks):
                ev._cbs = callbacks[i + 1 :]
                heappush(env._heap, (env._now, next(env._useq), ev))
            raise


class Environment:
    """Simulated time (int ns) and the heap of events due; processes them in order."""

    __slots__ = ("_now", "_heap", "_seq", "_useq", "_active", "_done")

    def __init__(self, initial_time: int = 0) -> None:
        self._now = float(_as_ns(initial_time, "initial_time"))  # exact: see "Time" above
        self._heap: list[tuple[float, int, Event]] = []
        self._seq = count()
        self._useq = count(_URGENT_BASE)
        self._active: Process | None = None
        done = Event(self)  # what Resource.release returns: already processed, value None
        done._ok, done._value, done._cbs = True, None, _PROCESSED
        self._done = done

    @property
    def now(self) -> int:
        """Current simulated time in nanoseconds."""
        return int(self._now)

    @property
    def active_process(self) -> Process | None:
        """The process whose generator is running, if any."""
        return self._active

    def process(self, generator: Generator[Event, Any, Any], name: str | None = None) -> Process:
        """Start *generator* as a process (now, before the ordinary events due now)."""
        return Process(self, generator, name)

    def timeout(self, delay: int, value: Any = None) -> Timeout:
        """An event that succeeds with *value* after *delay* ns."""
        # Timeout.__init__, inlined: this is the hottest call of most models.
        if type(delay) is not int or delay < 0 or delay > _MAX_NS:
            delay = _as_ns(delay, "timeout delay")
        ev = _new(Timeout)
        ev.env = self
        ev._cbs = None
        ev._value = value
        ev._ok = True
        ev._proc = None
        heappush(self._heap, (self._now + delay, next(self._seq), ev))
        return ev

    def event(self) -> Event:
        """A plain event, to be triggered by hand."""
        return Event(self)

    def all_of(self, events: Iterable[Event]) -> AllOf:
        """A condition that succeeds when all *events* have."""
        return AllOf(self, events)

    def any_of(self, events: Iterable[Event]) -> AnyOf:
        """A condition that succeeds when any of *events* has."""
        return AnyOf(self, events)

    def schedule(self, event: Event, delay: int = 0) -> None:
        """Put an already triggered *event* on the heap, *delay* ns from now."""
        heappush(self._heap, (self._now + _as_ns(delay, "delay"), next(self._seq), event))

    def peek(self) -> int | float:
        """Time of the next event, or :data:`Infinity` when nothing is scheduled."""
        return int(self._heap[0][0]) if self._heap else Infinity

    def step(self) -> None:
        """Process the next event; :class:`EmptySchedule` if there is none.

        :meth:`run` inlines this body (with a fast path); the two must agree.
        """
        try:
            self._now, _, ev = heappop(self._heap)
        except IndexError:
            raise EmptySchedule() from None
        callbacks = ev._cbs
        ev._cbs = _PROCESSED
        if ev._proc is not None:
            ev._proc._resume(ev)
        if callbacks:
            _call(self, ev, callbacks)
        if not ev._ok and not ev._defused:
            raise _failure(ev)

    def run(self, until: int | Event | None = None) -> Any:
        """Process events until *until*; return its value.

        * ``None``: until no event is left;
        * an int time: the events due before it (not at it: those stay on the heap, as in
          SimPy); ``now`` is *until* afterwards;
        * an event: until it has been processed; returns its value, and raises RuntimeError
          if the heap runs dry first (a deadlock: nothing can trigger it any more).
        """
        if until is not None:
            if not isinstance(until, Event):
                at = _as_ns(until, "until")
                if at <= self._now:
                    raise ValueError(
                        f"until ({at} ns) must be later than now ({int(self._now)} ns)"
                    )
                until = Event(self)
                until._ok, until._value = True, None
                heappush(self._heap, (at, next(self._useq), until))
            elif until._cbs is _PROCESSED:
                return until.value
            until.callbacks.append(_stop)  # type: ignore[union-attr]
        heap = self._heap
        pop = heappop
        try:
            while heap:
                self._now, _, ev = pop(heap)
                callbacks = ev._cbs
                ev._cbs = _PROCESSED
                proc = ev._proc
                if proc is not None and ev._ok:
                    # Process._resume and _wait inlined for the common case: the generator
                    # yields an event that nobody waits on yet (a new timeout, a request).
                    self._active = proc
                    try:
                        nxt = proc._gen.send(ev._value)
                    except Exception as exc:
                        proc._ended(exc)
                    else:
                        try:
                            fast = nxt._cbs is None and nxt._proc is None
                        except AttributeError:
                            fast = False
                        if fast:
                            nxt._proc = proc
                            proc._target = nxt
                        else:
                            proc._resume(proc._wait(nxt))
                    self._active = None
                    if callbacks is None:
                        continue  # it succeeded and has no callbacks: done with it
                elif proc is not None:
                    proc._resume(ev)
                if callbacks:
                    _call(self, ev, callbacks)
                if not ev._ok and not ev._defused:
                    raise _failure(ev)
        except _StopSimulation as stop:
            return stop.args[0]
        if self._now > _MAX_NS:
            raise OverflowError(
                f"simulated time passed 2**53 ns ({int(self._now)} ns): no longer exact"
            )
        if until is not None:
            raise RuntimeError(
                f"no events left, but the until event {until!r} never happened "
                f"(now={int(self._now)} ns): a deadlock?"
            )
        return None


def _prime() -> None:
    # CPython 3.11 specialises a function's bytecode when it is entered for the eighth time;
    # a loop that starts before then runs on slower generic bytecode for its whole life. A
    # model calls run() once, so enter it eight times here, on empty environments (a few
    # microseconds): worth about 25% on the timeout benchmark (docs/benchmarks/des.md).
    for _ in range(8):
        Environment().run()


_prime()
