"""The discrete-event kernel: environment, events and processes.

Everything in vegasim that takes simulated time goes through this module, and this module
knows nothing of the rest of vegasim (standard library only). Resources live in
:mod:`vegasim.resources`, which builds on this module; the package re-exports both
(``from vegasim import Environment, Resource``), as SimPy's ``__init__`` does.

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

import operator
from collections.abc import Callable, Generator, Iterable
from heapq import heappop, heappush
from itertools import count
from typing import Any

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

PENDING: Any = object()
"""Value of an event that has not been triggered yet."""

Infinity: float = float("inf")
"""What :meth:`Environment.peek` returns when nothing is scheduled."""

_MAX_NS = 1 << 53  # the largest time float64 holds exactly with all integers below it
_URGENT_BASE = -(1 << 62)  # urgent seqs sort before all ordinary ones (which start at 0)
_PROCESSED: tuple[()] = ()  # Event._cbs once processed: falsy and iterable, like no callbacks
_new = object.__new__  # builds an event without running __init__ (hot paths set the slots)

Callback = Callable[["Event"], None]


class Interrupt(Exception):
    """Thrown into a process by :meth:`Process.interrupt`; ``cause`` is what the caller gave."""

    @property
    def cause(self) -> Any:
        """The cause passed to :meth:`Process.interrupt`."""
        return self.args[0]


class SimulationError(RuntimeError):
    """An event failed and nothing handled it; ``__cause__`` is the original exception."""


class EmptySchedule(Exception):
    """Raised by :meth:`Environment.step` when no event is left."""


class _StopSimulation(Exception):
    """Raised by the callback that ends :meth:`Environment.run`; carries its return value."""


def _as_ns(value: Any, what: str) -> int:
    """*value* as a non-negative Python int, or a ValueError that says why not."""
    if type(value) is not int:
        if isinstance(value, bool) or not hasattr(value, "__index__"):
            raise ValueError(
                f"{what} must be an int number of nanoseconds, "
                f"got {value!r} ({type(value).__name__})"
            )
        value = operator.index(value)  # numpy integers: keep time arithmetic in Python ints
    if value < 0:
        raise ValueError(f"{what} must be >= 0 ns, got {value}")
    if value > _MAX_NS:
        raise OverflowError(f"{what} of {value} ns is past 2**53 ns, where time stops being exact")
    return value


class Event:
    """Something that may happen at a point in simulated time.

    An event is *pending*, then *triggered* by :meth:`succeed` or :meth:`fail` (which put it
    on the heap), then *processed*: its callbacks have run, in the order they were added, and
    ``callbacks`` is ``None``. A failed event that nobody handles (a waiting process or a
    condition "defuses" it) makes :meth:`Environment.run` raise :class:`SimulationError`.
    """

    # _cbs: None while no callback was added (most events never get one), then a list, and
    # _PROCESSED once processed. _proc: the process waiting, when it was the first waiter.
    __slots__ = ("env", "_cbs", "_value", "_ok", "_defused", "_proc")

    def __init__(self, env: Environment) -> None:
        self.env = env
        self._cbs: list[Callback] | tuple[()] | None = None
        self._value: Any = PENDING
        self._proc: Process | None = None

    def __repr__(self) -> str:
        return f"<{type(self).__name__} at {id(self):#x}>"

    @property
    def callbacks(self) -> list[Callback] | None:
        """Functions called with this event when it is processed; None once it has been."""
        cbs = self._cbs
        if cbs is None:
            cbs = self._cbs = []
        return None if cbs is _PROCESSED else cbs  # type: ignore[return-value]

    @callbacks.setter
    def callbacks(self, value: list[Callback] | None) -> None:
        self._cbs = _PROCESSED if value is None else value

    @property
    def triggered(self) -> bool:
        """True once the event has a value (it may still wait on the heap)."""
        return self._value is not PENDING

    @property
    def processed(self) -> bool:
        """True once the event's callbacks have run."""
        return self._cbs is _PROCESSED

    @property
    def ok(self) -> bool:
        """True if the event succeeded; AttributeError before it is triggered."""
        return self._ok

    @property
    def defused(self) -> bool:
        """True once a failure has been handled (so it will not crash the run)."""
        return getattr(self, "_defused", False)

    @defused.setter
    def defused(self, value: bool) -> None:
        self._defused = value

    @property
    def value(self) -> Any:
        """The value (an exception for a failed event); AttributeError while pending."""
        if self._value is PENDING:
            raise AttributeError(f"value of {self!r} is not yet available")
        return self._value

    def succeed(self, value: Any = None) -> Event:
        """Trigger the event with *value*; it is processed at the current time."""
        if self._value is not PENDING:
            raise RuntimeError(f"{self!r} has already been triggered")
        self._ok = True
        self._value = value
        env = self.env
        heappush(env._heap, (env._now, next(env._seq), self))
        return self

    def fail(self, exception: BaseException) -> Event:
        """Trigger the event as failed: its waiters get *exception* thrown into them."""
        if self._value is not PENDING:
            raise RuntimeError(f"{self!r} has already been triggered")
        if not isinstance(exception, BaseException):
            raise TypeError(f"{exception!r} is not an exception")
        self._ok = False
        self._defused = False
        self._value = exception
        env = self.env
        heappush(env._heap, (env._now, next(env._seq), self))
        return self

    def __and__(self, other: Event) -> Condition:
        return AllOf(self.env, (self, other))

    def __or__(self, other: Event) -> Condition:
        return AnyOf(self.env, (self, other))


class Timeout(Event):
    """An event that succeeds with *value* *delay* nanoseconds after it is created."""

    __slots__ = ()

    def __init__(self, env: Environment, delay: int, value: Any = None) -> None:
        if type(delay) is not int or delay < 0 or delay > _MAX_NS:
            delay = _as_ns(delay, "timeout delay")
        self.env = env
        self._cbs = None
        self._value = value
        self._ok = True
        self._proc = None
        heappush(env._heap, (env._now + delay, next(env._seq), self))


class Process(Event):
    """Runs a generator that yields events, resuming it as each one is processed.

    A yielded event's value is sent back into the generator (a failed event's exception is
    thrown in). The process is an event too: it succeeds with the generator's return value,
    or fails with the exception that escaped it.
    """

    __slots__ = ("_gen", "_target", "_name")

    def __init__(
        self, env: Environment, generator: Generator[Event, Any, Any], name: str | None = None
    ) -> None:
        if not hasattr(generator, "throw"):
            raise ValueError(f"{generator!r} is not a generator")
        self.env = env
        self._cbs = None
        self._value = PENDING
        self._proc = None
        self._gen = generator
        self._name = name
        start = _new(Event)  # processed before ordinary events due now, as SimPy's Initialize
        start.env = env
        start._cbs = None
        start._ok = True
        start._value = None
        start._proc = self
        self._target: Event | None = start
        heappush(env._heap, (env._now, next(env._useq), start))

    def __repr__(self) -> str:
        return f"<Process {self.name!r} at {id(self):#x}>"

    @property
    def name(self) -> str:
        """The name given to :meth:`Environment.process`, else the generator function's."""
        return self._name or getattr(self._gen, "__name__", repr(self._gen))

    @property
    def target(self) -> Event | None:
        """The event the process waits for; None once it has ended."""
        return self._target

    @property
    def is_alive(self) -> bool:
        """True until the generator returns or raises."""
        return self._value is PENDING

    def interrupt(self, cause: Any = None) -> None:
        """Throw :class:`Interrupt` (*cause*) into the process, urgently, at the current time."""
        env = self.env
        if self._value is not PENDING:
            raise RuntimeError(f"{self!r} has ended and cannot be interrupted")
        if self is env._active:
            raise RuntimeError(f"{self!r} cannot interrupt itself")
        ev = Event(env)
        ev._ok = False
        ev._defused = True  # meant for this process only: never crashes the run
        ev._value = Interrupt(cause)
        ev._cbs = [self._interrupted]
        heappush(env._heap, (env._now, next(env._useq), ev))

    def _interrupted(self, ev: Event) -> None:
        if self._value is not PENDING:
            return  # it ended before this (second) interrupt came due
        target = self._target
        if target is not None and target._cbs is not _PROCESSED:  # stop waiting for it
            if target._proc is self:
                target._proc = None
            else:
                target._cbs.remove(self._resume)  # type: ignore[union-attr]
        self._resume(ev)

    def _resume(self, ev: Event | None) -> None:
        """Feed *ev*'s outcome to the generator until it waits on an unprocessed event."""
        env = self.env
        env._active = self
        gen = self._gen
        while ev is not None:
            try:
                if ev._ok:
                    nxt = gen.send(ev._value)
                else:
                    ev._defused = True  # this process takes the failure over
                    nxt = gen.throw(ev._value)
            except Exception as exc:
                self._ended(exc)
                break
            ev = self._wait(nxt)
        env._active = None

    def _wait(self, ev: Event) -> Event | None:
        """Wait for *ev*; return the event to go on with at once when there is no waiting."""
        try:
            cbs = ev._cbs
        except AttributeError:  # not an event: raise at the offending yield
            return _bad_yield(self, ev)
        if cbs is _PROCESSED:
            return ev  # already processed: its value goes straight back in
        if cbs is None and ev._proc is None:
            ev._proc = self  # the fast path: resumed straight from the loop
        else:
            ev.callbacks.append(self._resume)  # type: ignore[union-attr]
        self._target = ev
        return None

    def _ended(self, exc: Exception) -> None:
        """The generator returned (StopIteration) or raised *exc*: trigger this process."""
        env = self.env
        self._target = None
        if type(exc) is StopIteration:
            self._ok = True
            self._value = exc.value
        else:
            exc.add_note(f"(in vegasim process {self.name!r} at t={int(env._now)} ns)")
            self._ok = False
            self._defused = False
            self._value = exc
        heappush(env._heap, (env._now, next(env._seq), self))


def _bad_yield(proc: Process, obj: Any) -> Event:
    ev = Event(proc.env)
    ev._ok = False
    ev._value = TypeError(f"process {proc.name!r} yielded {obj!r}, which is not an Event")
    return ev


class ConditionValue(dict):
    """Value of a condition: ``{event: value}`` for its events processed by then, in order."""

    @property
    def events(self) -> list[Event]:
        """The events that had happened, in the condition's order."""
        return list(self)

    def todict(self) -> dict[Event, Any]:
        """A plain dict copy."""
        return dict(self)


class Condition(Event):
    """Succeeds once ``evaluate(events, n_done)`` holds; fails as soon as one event fails.

    Its value, built when it is processed, maps each event already processed (nested
    conditions are flattened) to that event's value.
    """

    __slots__ = ("_evaluate", "_events", "_count")

    def __init__(
        self,
        env: Environment,
        evaluate: Callable[[tuple[Event, ...], int], bool],
        events: Iterable[Event],
    ) -> None:
        Event.__init__(self, env)
        self._evaluate = evaluate
        self._events = tuple(events)
        self._count = 0
        if not self._events:
            self.succeed(ConditionValue())
            return
        if any(ev.env is not env for ev in self._events):
            raise ValueError("a condition cannot mix events of different environments")
        self._cbs = [self._build_value]
        for ev in self._events:
            if ev._cbs is _PROCESSED:
                self._check(ev)
            else:
                ev.callbacks.append(self._check)  # type: ignore[union-attr]

    def _check(self, ev: Event) -> None:
        if self._value is not PENDING:
            return
        self._count += 1
        if not ev._ok:
            ev._defused = True
            self.fail(ev._value)
        elif self._evaluate(self._events, self._count):
            self.succeed()

    def _build_value(self, _: Event) -> None:
        self._drop_checks()
        if self._ok:
            self._value = value = ConditionValue()
            self._populate(value)

    def _populate(self, value: ConditionValue) -> None:
        for ev in self._events:
            if isinstance(ev, Condition):
                ev._populate(value)
            elif ev._cbs is _PROCESSED:
                value[ev] = ev._value

    def _drop_checks(self) -> None:
        # Events still pending must neither call this condition nor keep it alive.
        for ev in self._events:
            cbs = ev._cbs
            if cbs and self._check in cbs:
                cbs.remove(self._check)  # type: ignore[union-attr]
            if isinstance(ev, Condition):
                ev._drop_checks()

    @staticmethod
    def all_events(events: tuple[Event, ...], n_done: int) -> bool:
        return len(events) == n_done

    @staticmethod
    def any_events(events: tuple[Event, ...], n_done: int) -> bool:
        return n_done > 0 or not events


class AllOf(Condition):
    """Succeeds when all *events* have succeeded."""

    __slots__ = ()

    def __init__(self, env: Environment, events: Iterable[Event]) -> None:
        super().__init__(env, Condition.all_events, events)


class AnyOf(Condition):
    """Succeeds when any of *events* has succeeded."""

    __slots__ = ()

    def __init__(self, env: Environment, events: Iterable[Event]) -> None:
        super().__init__(env, Condition.any_events, events)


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
        self._heap: list[tuple[int, int, Event]] = []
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
