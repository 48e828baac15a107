"""The player's lane servers (vegasim.playback.lanes) against an independent reference: one DES
process per task on the kernel's PriorityResource (itself checked against SimPy in
test_core.py). Same queue discipline, same jitter draws, so the same start and end time for
every task wherever no two tasks are submitted at one instant; at one instant, the lanes serve
the batch in key order (the difference lanes.py documents)."""

import random
from types import SimpleNamespace

import pytest

from vegasim.core import Environment
from vegasim.playback.lanes import Lanes, Task
from vegasim.resources import PriorityResource
from vegasim.soc.latency import Jitter, LatencyModel
from vegasim.soc.processor import Processor
from vegasim.soc.profile import ProcessorSpec, ThermalSpec
from vegasim.trace import NullTrace

MODEL = LatencyModel(0.05, {"gaussians": 1e-3})


def _jobs(seed: int, n: int = 60) -> list[tuple[int, int, int, int]]:
    """(submit time ns, priority, gaussians, id): distinct submit times, so that neither path
    sees two submissions at one instant."""
    rng = random.Random(seed)
    times = sorted(rng.sample(range(0, 40_000_000), n))
    return [(t, rng.randrange(4), rng.randrange(200, 3000), i) for i, t in enumerate(times)]


def _processor(env, lanes, thermal, seed):
    spec = ProcessorSpec(kind="cpu", lanes=lanes, idle_w=0.5, active_w=2.0)
    return Processor(env, "cpu", spec, jitter=Jitter({"cpu": 0.1}, seed), thermal=thermal)


def _reference(jobs, lanes, thermal, seed):
    """One process per task: request a lane by priority, hold it for the task's time."""
    env = Environment()
    proc = _processor(env, lanes, thermal, seed)
    res = PriorityResource(env, lanes)
    out = {}

    def job(at, prio, n, i):
        yield env.timeout(at)
        with res.request(priority=prio) as req:
            yield req
            start = env.now
            dur = proc.duration_ns(MODEL, {"gaussians": n})
            yield env.timeout(dur)
            proc.busy_ns += dur
        out[i] = (start, start + dur)

    for j in jobs:
        env.process(job(*j))
    env.run()
    return out, proc.busy_ns


def _lean(jobs, lanes, thermal, seed):
    env = Environment()
    proc = _processor(env, lanes, thermal, seed)
    device = SimpleNamespace(processors={"cpu": proc})
    lanes_ = Lanes(env, device, NullTrace())
    run = SimpleNamespace(act_ns={}, est_ns={})
    out = {}

    def done(t: Task) -> None:
        out[t.obj] = (t.start_ns, t.end_ns)

    def submit(at, prio, n, i):
        yield env.timeout(at)
        lanes_.submit(Task("hash", "cpu", MODEL, {"gaussians": n}, (prio,), 0, i, n, done, run))

    for j in jobs:
        env.process(submit(*j))
    env.run()
    return out, proc.busy_ns, run


@pytest.mark.parametrize("lanes", [1, 2, 3])
@pytest.mark.parametrize(
    "thermal", [None, ThermalSpec(tau_s=0.005, threshold=0.3, slope=1.0, min_speed=0.5)]
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lanes_match_one_process_per_task(lanes, thermal, seed):
    jobs = _jobs(seed)
    ref, ref_busy = _reference(jobs, lanes, thermal, seed)
    got, busy, run = _lean(jobs, lanes, thermal, seed)
    assert got == ref
    assert busy == ref_busy == run.act_ns["cpu"]
    # Queues did form (the comparison is not of an idle processor), and the estimates add up.
    assert sum(ref[i][0] > t for t, _, _, i in jobs) > len(jobs) // 4
    est = sum(int(round(MODEL.predict_ms(gaussians=n) * 1e6)) for _, _, n, _ in jobs)
    assert run.est_ns["cpu"] == est


def test_a_batch_submitted_at_one_instant_is_served_in_key_order():
    # Four tasks at t = 0, keys 5, 3, 1, 3: the lane takes key 1 first (PriorityResource would
    # grant the first request, key 5, at once), then 3 and 3 in submission order, then 5.
    env = Environment()
    proc = Processor(env, "gpu", ProcessorSpec(kind="gpu", lanes=1, idle_w=0, active_w=1))
    lanes = Lanes(env, SimpleNamespace(processors={"gpu": proc}), NullTrace())
    run = SimpleNamespace(act_ns={}, est_ns={})
    order = []
    for i, key in enumerate((5, 3, 1, 3)):
        lanes.submit(
            Task(
                "sort",
                "gpu",
                LatencyModel(1.0),
                {},
                (key,),
                0,
                i,
                0,
                lambda t: order.append(t.obj),
                run,
            )
        )
    env.run()
    assert order == [2, 1, 3, 0] and env.now == 4_000_000


def test_tracing_follows_the_flag_or_the_trace_type():
    env = Environment()
    dev = SimpleNamespace(processors={"cpu": _processor(env, 1, None, 0)})

    class Rec(NullTrace):  # a subclass of NullTrace is still "no trace"
        pass

    assert not Lanes(env, dev, NullTrace()).tracing and not Lanes(env, dev, Rec()).tracing
    assert Lanes(env, dev, NullTrace(), tracing=True).tracing
    assert Lanes(env, dev, SimpleNamespace(track=lambda n: 0)).tracing
