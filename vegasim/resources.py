"""DES resources: slots that processes request, hold and release (SimPy's ``Resource`` basics).

Part of the DES kernel (:mod:`vegasim.core` re-exports everything here); like the kernel it
imports nothing of the rest of vegasim. A resource owns its queue discipline through class
attributes (``Queue``, ``RequestType``), as SimPy's ``resources/base.py`` does, so that
:class:`PriorityResource` differs from :class:`Resource` by two lines, not by branches.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from heapq import heapify, heappop, heappush
from itertools import count
from typing import Any, ClassVar, Protocol

from .core import PENDING, Environment, Event


class ResourceObserver(Protocol):
    """What ``Resource(..., observer=...)`` calls, for tracing (never to change state).

    ``on_release`` is also called when a request that was never granted is withdrawn (its
    ``usage_since`` is then ``None``).
    """

    def on_request(self, resource: Resource, request: Request, now: int) -> None: ...

    def on_grant(self, resource: Resource, request: Request, now: int) -> None: ...

    def on_release(self, resource: Resource, request: Request, now: int) -> None: ...


class Request(Event):
    """A request for one slot of *resource*; succeeds when the slot is granted.

    As a context manager, leaving the ``with`` block releases the slot, or withdraws the
    request if it was not granted (for instance when an interrupt came while waiting).
    ``tag`` is the caller's opaque label for observers; ``usage_since`` the grant time.
    """

    __slots__ = ("resource", "proc", "tag", "usage_since")

    def __init__(self, resource: Resource, tag: Any = None) -> None:
        env = resource.env
        self.env = env
        self._cbs = None
        self._value = PENDING
        self._proc = None
        self.resource = resource
        self.proc = env._active
        self.tag = tag
        self.usage_since: int | None = None

    def __enter__(self) -> Request:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *_: Any) -> None:
        # A generator being closed (GeneratorExit) must not hand the slot to anybody.
        if exc_type is not GeneratorExit:
            self.resource.release(self)


class PriorityRequest(Request):
    """A request with a *priority*: lower values are served first, ties in arrival order."""

    __slots__ = ("priority",)

    def __init__(self, resource: Resource, priority: Any = 0, tag: Any = None) -> None:
        self.priority = priority
        super().__init__(resource, tag)


class FifoQueue(deque[Request]):
    """Waiting requests, served first come, first served."""

    push = deque.append
    pop = deque.popleft


class PriorityQueue:
    """Waiting requests, served lowest ``priority`` first, then first come, first served."""

    __slots__ = ("_heap", "_seq")

    def __init__(self) -> None:
        self._heap: list[tuple[Any, int, PriorityRequest]] = []
        self._seq = count()

    def push(self, request: PriorityRequest) -> None:
        heappush(self._heap, (request.priority, next(self._seq), request))

    def pop(self) -> PriorityRequest:
        return heappop(self._heap)[2]

    def remove(self, request: PriorityRequest) -> None:
        heap = self._heap
        for i, entry in enumerate(heap):
            if entry[2] is request:
                heap[i] = heap[-1]
                heap.pop()
                heapify(heap)
                return
        raise ValueError(f"{request!r} is not waiting")

    def __len__(self) -> int:
        return len(self._heap)

    def __iter__(self) -> Iterator[PriorityRequest]:
        """The waiting requests in the order they will be served."""
        return (entry[2] for entry in sorted(self._heap))


class Resource:
    """*capacity* slots; a request is granted when a slot is free, else waits in ``queue``.

    The queue discipline is the class attribute ``Queue`` (a type with ``push``, ``pop``,
    ``remove``, ``__len__`` and ``__iter__``), as SimPy's ``PutQueue``: a subclass changes
    it (and :meth:`request`, to build its own request type) instead of branching in here.
    """

    Queue: ClassVar[type] = FifoQueue

    __slots__ = ("env", "capacity", "users", "queue", "observer")

    def __init__(
        self, env: Environment, capacity: int = 1, observer: ResourceObserver | None = None
    ) -> None:
        if type(capacity) is not int or capacity < 1:
            raise ValueError(f"capacity must be an int >= 1, got {capacity!r}")
        self.env = env
        self.capacity = capacity
        self.users: list[Request] = []  # granted and not yet released, in grant order
        self.queue = self.Queue()
        self.observer = observer

    @property
    def count(self) -> int:
        """Number of slots in use."""
        return len(self.users)

    def request(self, tag: Any = None) -> Request:
        """Ask for a slot; yield the returned event to wait until it is granted."""
        return self._put(Request(self, tag))

    def _put(self, req: Request) -> Request:
        if self.observer is not None:
            self.observer.on_request(self, req, int(self.env._now))
        if len(self.users) < self.capacity:
            self._grant(req)
        else:
            self.queue.push(req)
        return req

    def _grant(self, req: Request) -> None:
        env = self.env
        self.users.append(req)
        req.usage_since = int(env._now)
        req._ok = True
        req._value = None
        heappush(env._heap, (env._now, next(env._seq), req))
        if self.observer is not None:
            self.observer.on_grant(self, req, int(env._now))

    def release(self, request: Request) -> Event:
        """Give *request*'s slot back, or withdraw it if still waiting; takes effect now.

        Returns an already processed event, so ``yield res.release(req)`` goes straight on.
        Releasing a request twice, or one of another resource, does nothing.
        """
        users = self.users
        if request.usage_since is not None:
            try:
                users.remove(request)
            except ValueError:
                return self.env._done  # released before
            if self.observer is not None:
                self.observer.on_release(self, request, int(self.env._now))
            queue = self.queue
            while queue and len(users) < self.capacity:
                self._grant(queue.pop())
        elif request._value is PENDING and request.resource is self:
            try:
                self.queue.remove(request)
            except ValueError:
                return self.env._done  # withdrawn before
            if self.observer is not None:
                self.observer.on_release(self, request, int(self.env._now))
        return self.env._done


class PriorityResource(Resource):
    """A resource whose waiting requests are served by ``priority`` (lower first), then FIFO."""

    Queue = PriorityQueue

    __slots__ = ()

    def request(  # type: ignore[override]
        self, priority: Any = 0, tag: Any = None
    ) -> PriorityRequest:
        """Ask for a slot with *priority* (lower is served first)."""
        return self._put(PriorityRequest(self, priority, tag))  # type: ignore[return-value]
