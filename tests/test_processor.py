"""Processors: busy time, utilisation, energy, lanes, priority discipline and thermal
throttling, exercised through the player's lane servers (the one way a run holds them)."""

from types import SimpleNamespace

import pytest

from vegasim.core import Environment
from vegasim.playback.lanes import Lanes, Task
from vegasim.soc import build_device, get_config, load_profile
from vegasim.soc.latency import LatencyModel
from vegasim.soc.processor import Processor
from vegasim.soc.profile import ProcessorSpec, ThermalSpec
from vegasim.trace import NullTrace

SPEC = ProcessorSpec(kind="gpu", lanes=1, idle_w=1.0, active_w=3.0)
MODEL = LatencyModel(0.0, {"gaussians": 1e-3})  # 1 ms per 1000 Gaussians


def _run_tasks(proc, env, jobs):
    """Run ``jobs`` (submit time ns, priority, gaussians, tag) on ``proc``; returns the tasks
    in the order they ended, each with ``submitted_ns``."""
    lanes = Lanes(env, SimpleNamespace(processors={proc.name: proc}), NullTrace())
    run = SimpleNamespace(act_ns={}, est_ns={})
    done, submitted = [], {}

    def submit(at, prio, n, tag):
        yield env.timeout(at)
        submitted[tag] = env.now
        lanes.submit(
            Task("hash", proc.name, MODEL, {"gaussians": n}, (prio,), 0, tag, n, done.append, run)
        )

    for job in jobs:
        env.process(submit(*job))
    env.run()
    return [(t, t.start_ns - submitted[t.obj]) for t in done]


def test_busy_time_utilisation_and_energy():
    env = Environment()
    p = Processor(env, "gpu", SPEC)
    _run_tasks(p, env, [(0, 0, 2000, 0), (0, 0, 3000, 1)])
    assert env.now == 5_000_000 and p.busy_ns == 5_000_000
    assert p.utilisation(10_000_000) == pytest.approx(0.5)
    # 10 ms at 1 W idle plus 5 ms at 2 W extra: 0.01 + 0.01 J
    assert p.energy_j(10_000_000) == pytest.approx(0.02)


def test_priority_discipline_lower_first_then_fifo():
    env = Environment()
    p = Processor(env, "gpu", SPEC)
    # object 0 takes the free lane at once; the rest arrive while it runs and go by priority,
    # ties first come first served
    done = _run_tasks(
        p, env, [(0, 5, 1000, 0), (10, 3, 1000, 1), (20, 1, 1000, 2), (30, 3, 1000, 3)]
    )
    assert [t.obj for t, _ in done] == [0, 2, 1, 3]
    assert [q for _, q in done] == [0, 1_000_000 - 20, 2_000_000 - 10, 3_000_000 - 30]


def test_lanes_run_in_parallel_and_are_numbered():
    env = Environment()
    p = Processor(env, "cpu", ProcessorSpec(kind="cpu", lanes=2, idle_w=0, active_w=1))
    done = _run_tasks(p, env, [(0, 0, 1000, i) for i in range(4)])
    assert env.now == 2_000_000
    assert sorted((t.start_ns, t.track) for t, _ in done) == [
        (0, "cpu.0"),
        (0, "cpu.1"),
        (1_000_000, "cpu.0"),
        (1_000_000, "cpu.1"),
    ]
    assert p.utilisation(env.now) == pytest.approx(1.0)


def test_thermal_throttling_slows_sustained_work():
    th = ThermalSpec(tau_s=0.01, threshold=0.5, slope=1.0, min_speed=0.6)
    env = Environment()
    p = Processor(env, "gpu", SPEC, thermal=th)
    done = _run_tasks(p, env, [(0, 0, 10_000, i) for i in range(20)])  # 10 ms tasks back to back
    first, last = (t.end_ns - t.start_ns for t in (done[0][0], done[-1][0]))
    assert first == 10_000_000  # cold: full speed
    assert last == pytest.approx(10_000_000 / 0.6, rel=0.02)  # hot: at the DVFS floor
    assert p.heat > 0.9


def test_device_checks_models_for_its_configuration():
    env = Environment()
    dev = build_device(env, load_profile("galaxy-s24"), get_config("cpu"), seed=0)
    assert set(dev.processors) == {"cpu", "gpu", "npu"}
    assert dev.estimate_ms("hash", "cpu", gaussians=10_000) == pytest.approx(3.05)


def test_jittered_runs_are_seeded():
    def total(seed):
        env = Environment()
        dev = build_device(env, load_profile("galaxy-s24"), get_config("cpu+gpu+npu"), seed=seed)
        _run_tasks(dev["gpu"], env, [(0, 0, 5000, i) for i in range(10)])
        return env.now

    assert total(1) == total(1) != total(2)
