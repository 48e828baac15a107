"""Events, processes and conditions: what a model yields and what the kernel processes.

The half of the discrete-event kernel that knows nothing of the clock's loop: an
:class:`Event` and its states, :class:`Timeout`, :class:`Process` (a generator resumed as the
events it yields are processed), :class:`Condition` with :class:`AllOf` and :class:`AnyOf`,
and the kernel's exceptions. They touch the environment only through its heap, its two
sequence counters and its clock (``env._heap``, ``env._seq``, ``env._useq``, ``env._now``);
:class:`vegasim.core.Environment` owns those and the loop that pops the heap, and
:mod:`vegasim.core` re-exports every public name here (see its docstring for the time model
and the surface). Standard library only.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Generator, Iterable
from heapq import heappush
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .core import Environment

__all__ = [
    "PENDING",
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
]

PENDING: Any = object()
"""Value of an event that has not been triggered yet."""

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
    return int(value)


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
        return self._name or str(getattr(self._gen, "__name__", repr(self._gen)))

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


class ConditionValue(dict["Event", Any]):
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
                cbs.remove(self._check)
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
