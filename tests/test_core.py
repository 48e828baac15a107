"""Tests of the DES kernel (vegasim.core) against queueing theory, SimPy and its own contract."""

from __future__ import annotations

import math
import random
import statistics

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim import core
from vegasim.core import AllOf, AnyOf, EmptySchedule, Environment, Interrupt, SimulationError
from vegasim.resources import PriorityResource, Resource

MS = 1_000_000  # ns per simulated millisecond: the queueing tests use 1 time unit = 1 ms


def exp_ns(rng: random.Random, rate_per_ms: float) -> int:
    """An exponential draw in whole ns (the rounding is < 1e-6 of a mean of ~1 ms)."""
    return int(rng.expovariate(rate_per_ms) * MS)


def batch_means_ci(samples: list[float], n_batches: int = 20) -> tuple[float, float]:
    """Mean and 99% half-width from *n_batches* batch means (t quantile, 19 d.o.f.)."""
    b = len(samples) // n_batches
    means = [statistics.fmean(samples[i * b : (i + 1) * b]) for i in range(n_batches)]
    return statistics.fmean(means), 2.861 * statistics.stdev(means) / math.sqrt(n_batches)


def queue_waits(seed: int, n_jobs: int, lam: float, mu: float, servers: int) -> list[float]:
    """Waiting times in queue (ms) of an M/M/c queue with *servers* slots on one Resource."""
    rng = random.Random(seed)
    env = Environment()
    res = Resource(env, capacity=servers)
    waits: list[float] = []

    def job(service_ns: int):
        arrived = env.now
        with res.request() as req:
            yield req
            waits.append((env.now - arrived) / MS)
            yield env.timeout(service_ns)

    def source():
        for _ in range(n_jobs):
            yield env.timeout(exp_ns(rng, lam))
            env.process(job(exp_ns(rng, mu)))

    env.process(source())
    env.run()
    assert len(waits) == n_jobs
    return waits


def erlang_c_wq(c: int, lam: float, mu: float) -> float:
    """Mean wait in queue of M/M/c (Erlang C)."""
    a = lam / mu
    rho = a / c
    head = sum(a**k / math.factorial(k) for k in range(c))
    tail = a**c / (math.factorial(c) * (1 - rho))
    p_wait = tail / (head + tail)
    return p_wait / (c * mu - lam)


# ----------------------------------------------------------------------- queueing oracles


def test_mm1_mean_wait_matches_analytic():
    lam, mu = 0.7, 1.0
    waits = queue_waits(seed=7, n_jobs=60_000, lam=lam, mu=mu, servers=1)[5_000:]
    mean, half = batch_means_ci(waits)
    wq = (lam / mu) / (mu - lam)  # rho / (mu - lambda) = 2.333 ms
    assert half < 0.15 * wq  # the interval is tight enough to mean something
    assert abs(mean - wq) <= half, (mean, wq, half)


def test_golden_mm1_run_is_repeatable():
    """Same seed, same run, to the nanosecond (a pinned regression number)."""
    first = queue_waits(seed=7, n_jobs=60_000, lam=0.7, mu=1.0, servers=1)
    assert round(sum(first) * MS) == 145_170_683_126  # total wait, ns
    assert queue_waits(seed=7, n_jobs=60_000, lam=0.7, mu=1.0, servers=1) == first


def test_mmc_mean_wait_matches_erlang_c():
    c, lam, mu = 3, 2.1, 1.0
    waits = queue_waits(seed=11, n_jobs=60_000, lam=lam, mu=mu, servers=c)[5_000:]
    mean, half = batch_means_ci(waits)
    wq = erlang_c_wq(c, lam, mu)  # 0.547 ms
    b = 1.0  # cross-check through the Erlang B recursion: C = B / (1 - rho (1 - B))
    for k in range(1, c + 1):
        b = (lam / mu) * b / (k + (lam / mu) * b)
    assert wq == pytest.approx(b / (1 - lam / (c * mu) * (1 - b)) / (c * mu - lam), rel=1e-12)
    assert half < 0.2 * wq
    assert abs(mean - wq) <= half, (mean, wq, half)


class CountingObserver:
    """Integrates the number of jobs present at a resource over time, exactly, in int ns."""

    def __init__(self) -> None:
        self.present = 0
        self.last = 0
        self.area_ns = 0  # integral of jobs present (waiting or served) over time, job*ns

    def _advance(self, now: int) -> None:
        self.area_ns += self.present * (now - self.last)
        self.last = now

    def on_request(self, resource, request, now):
        self._advance(now)
        self.present += 1

    def on_grant(self, resource, request, now):
        pass

    def on_release(self, resource, request, now):
        self._advance(now)
        self.present -= 1


def test_littles_law_on_tandem_queue():
    """L = lambda W at each station and overall; W against Jackson's 1/(mu1-l) + 1/(mu2-l)."""
    lam, mu1, mu2, n_jobs = 0.5, 1.0, 0.8, 40_000
    rng = np.random.default_rng(3)
    inter = (rng.exponential(1 / lam, n_jobs) * MS).astype(np.int64)
    s1 = (rng.exponential(1 / mu1, n_jobs) * MS).astype(np.int64)
    s2 = (rng.exponential(1 / mu2, n_jobs) * MS).astype(np.int64)
    env = Environment()
    obs1, obs2 = CountingObserver(), CountingObserver()
    st1, st2 = Resource(env, 1, observer=obs1), Resource(env, 1, observer=obs2)
    sojourn_ns: list[int] = []

    def job(i: int):
        t0 = env.now
        with st1.request() as req:
            yield req
            yield env.timeout(s1[i])  # numpy int64 delays are accepted
        with st2.request() as req:
            yield req
            yield env.timeout(s2[i])
        sojourn_ns.append(env.now - t0)

    def source():
        for i in range(n_jobs):
            yield env.timeout(inter[i])
            env.process(job(i))

    env.process(source())
    env.run()
    end = env.now
    # Every job arrives and leaves within [0, end]: the area under N(t) equals the sum of
    # the sojourn times exactly (integer ns), i.e. L * T = lambda * T * W.
    assert obs1.present == obs2.present == 0
    assert obs1.area_ns + obs2.area_ns == sum(sojourn_ns)
    big_l = (obs1.area_ns + obs2.area_ns) / end
    lam_hat = n_jobs / end
    w = statistics.fmean(sojourn_ns)
    assert big_l == pytest.approx(lam_hat * w, rel=1e-12)
    mean, half = batch_means_ci([x / MS for x in sojourn_ns[2_000:]])
    jackson = 1 / (mu1 - lam) + 1 / (mu2 - lam)  # 5.333 ms
    assert half < 0.1 * jackson
    assert abs(mean - jackson) <= half, (mean, jackson, half)


# ------------------------------------------------------------------- ordering and time


def test_same_time_events_fire_in_insertion_order():
    env = Environment()
    log = []

    def proc(name, delay):
        yield env.timeout(delay)
        log.append((env.now, name))

    for name in "abcde":  # all due at t=5, created in this order
        env.process(proc(name, 5))
    env.process(proc("early", 4))
    ev1, ev2 = env.event(), env.event()
    ev2.callbacks.append(lambda e: log.append((env.now, "ev2")))
    ev1.callbacks.append(lambda e: log.append((env.now, "ev1")))
    ev2.succeed()
    ev1.succeed()
    env.run()
    assert log == [(0, "ev2"), (0, "ev1"), (4, "early")] + [(5, n) for n in "abcde"]


def test_process_start_is_urgent_and_ordered():
    """A process starts before ordinary events due at the same time, in creation order."""
    env = Environment()
    log = []

    def child(name):
        log.append(("start", name, env.now))
        yield env.timeout(0)
        log.append(("after0", name, env.now))

    def parent():
        yield env.timeout(3)
        env.timeout(0).callbacks.append(lambda e: log.append(("plain", env.now)))
        env.process(child("x"))
        env.process(child("y"))

    env.process(parent())
    env.run()
    assert log == [
        ("start", "x", 3),
        ("start", "y", 3),
        ("plain", 3),
        ("after0", "x", 3),
        ("after0", "y", 3),
    ]


def test_resource_grants_in_request_order_at_equal_times():
    env = Environment()
    res = Resource(env, capacity=1)
    order = []

    def user(name):
        with res.request() as req:
            yield req
            order.append((env.now, name))
            yield env.timeout(10)

    for name in ["p0", "p1", "p2", "p3"]:
        env.process(user(name))
    env.run()
    assert order == [(0, "p0"), (10, "p1"), (20, "p2"), (30, "p3")]


def test_waiters_of_one_event_resume_in_the_order_they_started_waiting():
    env = Environment()
    gate = env.event()
    log = []

    def waiter(name):
        value = yield gate
        log.append((name, value))

    env.process(waiter("w1"))  # becomes the fast-path waiter
    env.run(until=1)
    gate.callbacks.append(lambda e: log.append(("cb", e.value)))
    env.process(waiter("w2"))
    env.run(until=2)
    gate.succeed("open")
    env.run()
    assert log == [("w1", "open"), ("cb", "open"), ("w2", "open")]

    def late():  # an event already processed gives its value back at once
        value = yield gate
        log.append(("late", value, env.now))

    env.process(late())
    env.run()
    assert log[-1] == ("late", "open", 2)


def test_interrupt_while_waiting_on_a_condition():
    env = Environment()
    log = []

    def waiter():
        try:
            yield env.timeout(10) & env.timeout(20)
        except Interrupt as irq:
            log.append((env.now, irq.cause))

    w = env.process(waiter())
    env.run(until=5)
    w.interrupt("stop")
    env.run()
    assert log == [(5, "stop")] and not w.is_alive


def test_step_and_run_give_the_same_trace():
    def model(env, log):
        res = Resource(env, 2)

        def worker(i):
            for k in range(3):
                with res.request() as req:
                    yield req
                    log.append((env.now, i, k))
                    yield env.timeout((i * 7 + k * 3) % 5)

        for i in range(6):
            env.process(worker(i))

    a, b = Environment(), Environment()
    log_a, log_b = [], []
    model(a, log_a)
    model(b, log_b)
    a.run()
    while True:
        try:
            b.step()
        except EmptySchedule:
            break
    assert log_a == log_b and len(log_a) == 18 and a.now == b.now


def test_timeout_delays_are_validated():
    env = Environment()
    for bad in (-1, 1.5, 2.0, "3", True, np.float64(2.0)):
        with pytest.raises(ValueError, match="timeout delay"):
            env.timeout(bad)
    with pytest.raises(ValueError, match="until"):
        env.run(until=2.5)
    t = env.timeout(np.int64(7), value="v")
    assert env.peek() == 7 and type(env.peek()) is int
    assert env.run(until=t) == "v" and env.now == 7 and type(env.now) is int


# -------------------------------------------------------------------------- run(until)


def test_run_until_time_stops_before_events_at_that_time():
    env = Environment()
    fired = []
    for t in (5, 10, 10, 15):
        env.timeout(t).callbacks.append(lambda e: fired.append(env.now))
    env.run(until=10)
    assert fired == [5] and env.now == 10 and env.peek() == 10
    env.run(until=11)
    assert fired == [5, 10, 10] and env.now == 11
    with pytest.raises(ValueError, match="later than now"):
        env.run(until=11)
    env.run()
    assert fired == [5, 10, 10, 15] and env.now == 15
    assert env.peek() == core.Infinity


def test_run_until_event_returns_its_value():
    env = Environment()

    def worker():
        yield env.timeout(42)
        return "done"

    p = env.process(worker())
    env.timeout(100)  # later events stay unprocessed
    assert env.run(until=p) == "done" and env.now == 42
    assert env.run(until=p) == "done"  # already processed: returns at once
    assert env.peek() == 100


def test_run_until_event_that_never_happens_is_a_deadlock_error():
    env = Environment()
    never = env.event()

    def waiter():
        yield never

    env.process(waiter())
    with pytest.raises(RuntimeError, match="never happened"):
        env.run(until=never)


# -------------------------------------------------------------------- errors and failures


def test_process_error_names_the_process_and_chains_the_original():
    env = Environment()

    def healthy():
        yield env.timeout(1)

    def broken():
        yield env.timeout(3)
        raise KeyError("boom")

    env.process(healthy())
    env.process(broken(), name="frame-7/hash")
    with pytest.raises(SimulationError, match=r"process 'frame-7/hash' failed at t=3 ns") as info:
        env.run()
    assert isinstance(info.value.__cause__, KeyError)
    assert any("frame-7/hash" in n for n in info.value.__cause__.__notes__)


def test_error_propagates_to_a_waiting_process_which_may_handle_it():
    env = Environment()
    seen = []

    def child():
        yield env.timeout(2)
        raise ValueError("bad input")

    def parent():
        try:
            yield env.process(child())
        except ValueError as exc:
            seen.append((env.now, str(exc)))
        return "recovered"

    p = env.process(parent())
    assert env.run(until=p) == "recovered"
    assert seen == [(2, "bad input")]


def test_unhandled_failed_event_surfaces():
    env = Environment()
    env.event().fail(OSError("disk"))
    with pytest.raises(SimulationError, match="OSError: disk") as info:
        env.run()
    assert isinstance(info.value.__cause__, OSError)


def test_yielding_a_non_event_raises_inside_the_process():
    env = Environment()

    def bad():
        yield 5

    env.process(bad())
    with pytest.raises(SimulationError, match="yielded 5, which is not an Event"):
        env.run()


# ---------------------------------------------------------------------------- interrupts


def test_interrupt_while_waiting_on_a_timeout_delivers_the_cause():
    env = Environment()
    log = []

    def sleeper():
        try:
            yield env.timeout(100)
            log.append("woke normally")
        except Interrupt as irq:
            log.append((env.now, irq.cause))
        yield env.timeout(5)
        log.append(("done", env.now))

    def alarm(target):
        yield env.timeout(30)
        target.interrupt("thermal throttle")

    s = env.process(sleeper())
    env.process(alarm(s))
    env.run()
    assert log == [(30, "thermal throttle"), ("done", 35)]
    assert env.now == 100  # the abandoned timeout still fires, and resumes nobody


def test_interrupt_while_waiting_on_a_request_withdraws_it():
    env = Environment()
    res = Resource(env, 1)
    log = []

    def holder():
        with res.request() as req:
            yield req
            yield env.timeout(50)

    def impatient():
        with res.request() as req:
            try:
                yield req
                log.append("granted?!")
            except Interrupt as irq:
                log.append((env.now, irq.cause, len(res.queue)))
        log.append(("after", len(res.queue)))

    def patient():
        yield env.timeout(1)
        with res.request() as req:
            yield req
            log.append(("patient granted", env.now))

    env.process(holder())
    imp = env.process(impatient())
    env.process(patient())
    env.run(until=10)
    imp.interrupt("give up")
    env.run()
    assert log == [(10, "give up", 2), ("after", 1), ("patient granted", 50)]
    assert res.count == 0 and len(res.queue) == 0


def test_interrupt_rules():
    env = Environment()

    def selfish():
        with pytest.raises(RuntimeError, match="itself"):
            env.active_process.interrupt()
        yield env.timeout(1)

    p = env.process(selfish())
    env.run()
    with pytest.raises(RuntimeError, match="ended"):
        p.interrupt()


# ---------------------------------------------------------------------------- conditions


def test_all_of_and_any_of_values():
    env = Environment()
    out = {}

    def proc():
        a, b, c = env.timeout(3, "A"), env.timeout(1, "B"), env.timeout(7, "C")
        first = yield env.any_of([a, b, c])
        out["any"] = (env.now, dict(first))
        both = yield a & b
        out["and"] = (env.now, both.todict())
        everything = yield AllOf(env, [a, b, c])
        out["all"] = (env.now, list(everything.values()), everything.events == [a, b, c])
        nested = yield (a | env.timeout(50)) & c
        out["nested"] = (env.now, list(nested.values()))
        out["empty"] = dict((yield AnyOf(env, [])))

    env.process(proc())
    env.run()
    assert out["any"][0] == 1 and list(out["any"][1].values()) == ["B"]
    assert out["and"] == (3, {k: v for k, v in out["and"][1].items()})
    assert list(out["and"][1].values()) == ["A", "B"]
    assert out["all"] == (7, ["A", "B", "C"], True)
    assert out["nested"] == (7, ["A", "C"])
    assert out["empty"] == {}


def test_condition_fails_when_a_member_fails():
    env = Environment()
    caught = []

    def proc():
        bad = env.event()
        env.timeout(2).callbacks.append(lambda e: bad.fail(ValueError("nope")))
        try:
            yield env.all_of([env.timeout(10), bad])
        except ValueError as exc:
            caught.append((env.now, str(exc)))

    env.process(proc())
    env.run()
    assert caught == [(2, "nope")]


# ----------------------------------------------------------------------------- resources


def test_priority_resource_serves_lowest_priority_first_ties_fifo():
    env = Environment()
    res = PriorityResource(env, capacity=1)
    order = []

    def user(name, prio, arrive):
        yield env.timeout(arrive)
        with res.request(priority=prio) as req:
            yield req
            order.append(name)
            yield env.timeout(10)

    env.process(user("first", 5, 0))  # takes the idle slot at once
    for name, prio in [("c1", 2), ("a1", 0), ("c2", 2), ("b", 1), ("a2", 0)]:
        env.process(user(name, prio, 1))
    env.run()
    assert order == ["first", "a1", "a2", "b", "c1", "c2"]


def test_resource_capacity_above_one():
    env = Environment()
    res = Resource(env, capacity=3)
    starts = []

    def user(i):
        with res.request() as req:
            yield req
            starts.append((i, env.now))
            assert res.count <= 3
            yield env.timeout(10)

    for i in range(7):
        env.process(user(i))
    env.run()
    assert starts == [(0, 0), (1, 0), (2, 0), (3, 10), (4, 10), (5, 10), (6, 20)]
    with pytest.raises(ValueError, match="capacity"):
        Resource(env, capacity=0)


def test_release_of_a_never_granted_request_withdraws_it():
    env = Environment()
    res = Resource(env, 1)
    held = res.request()
    waiting = [res.request() for _ in range(3)]
    assert res.users == [held] and list(res.queue) == waiting
    done = res.release(waiting[1])  # never granted: leaves the queue, nobody else moves
    assert done.processed and done.value is None
    assert res.users == [held] and list(res.queue) == [waiting[0], waiting[2]]
    res.release(waiting[1])  # twice: nothing
    res.release(held)
    assert res.users == [waiting[0]] and not waiting[1].triggered
    res.release(held)  # a second release of a granted request does nothing either
    assert res.users == [waiting[0]]


def test_release_on_generator_close_does_not_hand_the_slot_over():
    env = Environment()
    res = Resource(env, 1)

    def user():
        with res.request() as req:
            yield req
            yield env.timeout(100)

    p = env.process(user())
    env.run(until=5)
    assert res.count == 1
    p._gen.close()  # GeneratorExit inside the with block
    assert res.count == 1


class RecordingObserver:
    def __init__(self) -> None:
        self.calls: list[tuple[str, int, int]] = []
        self.ids: dict[int, int] = {}

    def _id(self, req) -> int:
        return self.ids.setdefault(id(req), len(self.ids))

    def on_request(self, resource, request, now):
        self.calls.append(("request", self._id(request), now))

    def on_grant(self, resource, request, now):
        assert request.usage_since == now
        self.calls.append(("grant", self._id(request), now))

    def on_release(self, resource, request, now):
        self.calls.append(("release", self._id(request), now))


def test_observer_sees_request_grant_release():
    env = Environment()
    obs = RecordingObserver()
    res = Resource(env, 1, observer=obs)

    def user(delay, hold):
        yield env.timeout(delay)
        with res.request() as req:
            yield req
            yield env.timeout(hold)

    def quitter():
        yield env.timeout(2)
        with res.request() as req:
            yield req | env.timeout(1)  # gives up after 1 ns if not granted

    env.process(user(0, 5))
    env.process(user(1, 5))
    env.process(quitter())
    env.run()
    assert obs.calls == [
        ("request", 0, 0),
        ("grant", 0, 0),
        ("request", 1, 1),
        ("request", 2, 2),
        ("release", 2, 3),  # withdrawn without a grant
        ("release", 0, 5),
        ("grant", 1, 5),
        ("release", 1, 10),
    ]


# -------------------------------------------------------------------- hypothesis properties


@settings(max_examples=40, deadline=None)
@given(
    capacity=st.integers(1, 4),
    jobs=st.lists(
        st.tuples(st.integers(0, 20), st.integers(0, 15), st.integers(0, 3)),
        min_size=1,
        max_size=30,
    ),
)
def test_resource_never_exceeds_capacity_and_time_never_decreases(capacity, jobs):
    env = Environment()
    res = PriorityResource(env, capacity)
    seen_times = []
    served = []

    def job(i, arrive, hold, prio):
        yield env.timeout(arrive)
        seen_times.append(env.now)
        with res.request(priority=prio) as req:
            yield req
            seen_times.append(env.now)
            assert res.count <= capacity
            yield env.timeout(hold)
            seen_times.append(env.now)
        served.append(i)

    for i, (arrive, hold, prio) in enumerate(jobs):
        env.process(job(i, arrive, hold, prio))
    while env.peek() != core.Infinity:
        before = env.now
        env.step()
        assert env.now >= before
        assert res.count <= capacity
        # work conserving: nobody waits while a slot is free
        assert not (res.count < capacity and len(res.queue) > 0)
    assert sorted(served) == list(range(len(jobs)))
    assert seen_times == sorted(seen_times)


# A small language of processes, run by both kernels: the traces must agree event for event
# (SimPy accepts int times, so the two see exactly the same numbers). No resources: there the
# hand-over is deliberately immediate in vegasim (see the module docstring).
step = st.one_of(
    st.tuples(st.just("sleep"), st.integers(0, 3)),
    st.tuples(st.just("spawn"), st.integers(0, 3)),
    st.tuples(st.just("join"), st.just(0)),
    st.tuples(st.just("any"), st.integers(0, 3)),
    st.tuples(st.just("all"), st.integers(0, 3)),
    st.tuples(st.just("wait"), st.integers(0, 2)),
    st.tuples(st.just("open"), st.integers(0, 2)),
    st.tuples(st.just("kick"), st.integers(0, 5)),
)


def run_program(mod, programs):
    env = mod.Environment()
    trace = []
    gates = [env.event() for _ in range(3)]
    procs = []

    def proc(pid, prog, depth):
        children = []
        for k, (op, arg) in enumerate(prog):
            got = None
            try:
                if op == "sleep":
                    got = yield env.timeout(arg, value=arg)
                elif op == "spawn" and depth < 2:
                    child = env.process(
                        proc(f"{pid}.{k}", programs[arg % len(programs)], depth + 1)
                    )
                    children.append(child)
                    procs.append(child)
                elif op == "join" and children:
                    got = yield children.pop(0)
                elif op == "any":
                    yield env.any_of([env.timeout(arg), env.timeout(arg + 1)])
                elif op == "all":
                    yield env.all_of([env.timeout(arg), env.timeout(1)])
                elif op == "wait":
                    got = yield gates[arg]
                elif op == "open" and not gates[arg].triggered:
                    gates[arg].succeed(pid)
                elif op == "kick":
                    target = procs[arg % len(procs)]
                    if target.is_alive and target is not env.active_process:
                        target.interrupt(pid)
            except mod.Interrupt as irq:
                got = ("irq", irq.cause)
            trace.append((env.now, pid, k, got))
        return pid

    for i, prog in enumerate(programs):
        procs.append(env.process(proc(str(i), prog, 0)))
    env.run()
    return trace


@settings(max_examples=80, deadline=None)
@given(programs=st.lists(st.lists(step, max_size=6), min_size=1, max_size=4))
def test_same_trace_as_simpy(programs):
    simpy = pytest.importorskip("simpy")
    assert run_program(core, programs) == run_program(simpy, programs)


@pytest.mark.slow
def test_benchmark_models_give_simpys_mean_waits():
    """benchmarks/des_vs_simpy.py, scaled down: both kernels see the same waits."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "des_vs_simpy.py"
    spec = importlib.util.spec_from_file_location("des_vs_simpy", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = bench.run_all(reps=1, scale=0.2)
    for name in ("b_contention_3res", "c_mm1"):
        waits = out["models"][name]["mean_wait"]
        assert waits["vegasim"] == pytest.approx(waits["simpy"], rel=1e-6), name
    # In (a) a thousand processes share one generator, so the draw order follows the event
    # order, which sub-ns rounding changes at near-ties: the end times agree statistically.
    a = out["models"]["a_throughput"]["runs"]
    assert a["vegasim"][0]["sim_end_s"] == pytest.approx(a["simpy"][0]["sim_end_s"], rel=0.02)
    assert "ratio" in bench.table(out)


def test_time_stays_exact_integer_ns_and_refuses_past_2_53():
    """The clock is float64 inside (docs in vegasim.core); users only ever see exact ints."""
    env = Environment()
    big = (1 << 53) - 3

    def p(env):
        yield env.timeout(big)
        assert env.now == big and type(env.now) is int
        yield env.timeout(1)

    env.process(p(env))
    env.run()
    assert env.now == big + 1
    with pytest.raises(OverflowError, match="2\\*\\*53"):
        Environment().timeout((1 << 53) + 1)
