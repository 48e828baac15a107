"""vegasim.core against SimPy on the models of the shared anchor (``anchors/simpy_bench.py``).

Models (the anchor's, same sizes and seeds):

(a) throughput: 1000 processes, each ``yield env.timeout(random)`` in a loop, 1M timeouts;
(b) contention: Poisson arrivals (rate 2.4) to one of 3 capacity-1 resources, Exp(1) service,
    100k jobs (rho = 0.8 per resource);
(c) M/M/1: rate 0.8, Exp(1) service, 200k jobs (analytic Wq = 4.0);
plus the anchor's floor, a bare heapq loop of callbacks on workload (a), and the same floor
on int nanoseconds.

Both kernels draw the same floats from ``random.Random(seed)``; SimPy uses them as time
directly, vegasim converts them to integer nanoseconds with ``int(x * 1e9)`` at the call (that
conversion is counted in vegasim's time). Waiting times are reported in seconds for both; in
(b) and (c) one source draws every number, so the two kernels see the same jobs and their
mean waits agree to the ns rounding.
The two kernels alternate within one process, rep after rep (the first one to run flips each
rep), and the table gives medians over ``--reps`` and the ratio vegasim / SimPy of the medians.

    python benchmarks/des_vs_simpy.py [--reps 3] [--scale 1.0] [--json out.json]
    python benchmarks/des_vs_simpy.py --profile a     # cProfile of vegasim on model (a)
    python benchmarks/des_vs_simpy.py --analysis      # what limits (a); see docs/benchmarks/des.md
"""

from __future__ import annotations

import argparse
import heapq
import json
import platform
import random
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import simpy

from vegasim import core, resources
from vegasim.machine import machine_line

NS = 1e9  # vegasim time unit per SimPy time unit (SimPy's floats read as seconds)


def ci95(waits: list[float]) -> float:
    """95% half-width from 20 batch means, as the anchor computes it."""
    b = len(waits) // 20
    bm = [statistics.fmean(waits[i * b : (i + 1) * b]) for i in range(20)]
    return 2.093 * statistics.stdev(bm) / 20**0.5


# ------------------------------------------------------------------- (a) timeout throughput


def throughput_simpy(seed: int, n_procs: int = 1000, total: int = 1_000_000) -> dict[str, Any]:
    rng, env, per = random.Random(seed), simpy.Environment(), total // n_procs

    def proc(env):
        for _ in range(per):
            yield env.timeout(rng.random())

    for _ in range(n_procs):
        env.process(proc(env))
    t0 = time.perf_counter()
    env.run()
    dt = time.perf_counter() - t0
    return {"wall_s": dt, "rate": n_procs * per / dt, "sim_end_s": env.now}


def throughput_vegasim(seed: int, n_procs: int = 1000, total: int = 1_000_000) -> dict[str, Any]:
    rng, env, per = random.Random(seed), core.Environment(), total // n_procs

    def proc(env):
        for _ in range(per):
            yield env.timeout(int(rng.random() * 1e9))

    for _ in range(n_procs):
        env.process(proc(env))
    t0 = time.perf_counter()
    env.run()
    dt = time.perf_counter() - t0
    return {"wall_s": dt, "rate": n_procs * per / dt, "sim_end_s": env.now / NS}


# ------------------------------------------------------------------ (b), (c) queueing models


def queue_simpy(
    seed: int, n_jobs: int, n_res: int, lam: float, mu: float, warmup: int = 0
) -> dict[str, Any]:
    rng, env = random.Random(seed), simpy.Environment()
    res = [simpy.Resource(env, capacity=1) for _ in range(n_res)]
    waits: list[float] = []

    def job(env, r, s):
        t = env.now
        with r.request() as req:
            yield req
            waits.append(env.now - t)
            yield env.timeout(s)

    def source(env):
        for _ in range(n_jobs):
            yield env.timeout(rng.expovariate(lam))
            env.process(job(env, res[rng.randrange(n_res)], rng.expovariate(mu)))

    env.process(source(env))
    t0 = time.perf_counter()
    env.run()
    dt = time.perf_counter() - t0
    return _queue_stats(dt, n_jobs, waits, warmup)


def queue_vegasim(
    seed: int, n_jobs: int, n_res: int, lam: float, mu: float, warmup: int = 0
) -> dict[str, Any]:
    rng, env = random.Random(seed), core.Environment()
    res = [resources.Resource(env, capacity=1) for _ in range(n_res)]
    waits: list[int] = []

    def job(env, r, s):
        t = env.now
        with r.request() as req:
            yield req
            waits.append(env.now - t)
            yield env.timeout(s)

    def source(env):
        for _ in range(n_jobs):
            yield env.timeout(int(rng.expovariate(lam) * 1e9))
            env.process(job(env, res[rng.randrange(n_res)], int(rng.expovariate(mu) * 1e9)))

    env.process(source(env))
    t0 = time.perf_counter()
    env.run()
    dt = time.perf_counter() - t0
    return _queue_stats(dt, n_jobs, [w / NS for w in waits], warmup)


def _queue_stats(dt: float, n_jobs: int, waits: list[float], warmup: int) -> dict[str, Any]:
    w = waits[warmup:]
    return {
        "wall_s": dt,
        "rate": n_jobs / dt,
        "mean_wait": statistics.fmean(w),
        "ci95": ci95(w),
        "n_waits": len(w),
    }


# ------------------------------------------------------------------------- heapq floor


def heapq_floor(
    seed: int, n_streams: int = 1000, total: int = 1_000_000, int_ns: bool = False
) -> dict[str, Any]:
    """The anchor's floor: heap of (time, seq, callback), workload (a); float times, or with
    *int_ns* the same draws as int nanoseconds, to show what integer time costs by itself."""
    rng, heap, seq, left = random.Random(seed), [], 0, [total]

    def cb(now):
        nonlocal seq
        left[0] -= 1
        if left[0] >= n_streams:
            seq += 1
            heapq.heappush(heap, (now + rng.random(), seq, cb))

    def cb_ns(now):
        nonlocal seq
        left[0] -= 1
        if left[0] >= n_streams:
            seq += 1
            heapq.heappush(heap, (now + int(rng.random() * 1e9), seq, cb_ns))

    for _ in range(n_streams):
        seq += 1
        heap.append((int(rng.random() * 1e9), seq, cb_ns) if int_ns else (rng.random(), seq, cb))
    heapq.heapify(heap)
    t0 = time.perf_counter()
    while heap:
        now, _, f = heapq.heappop(heap)
        f(now)
    dt = time.perf_counter() - t0
    return {"wall_s": dt, "rate": total / dt}


# ------------------------------------------------------------------------------- driver


def models(scale: float) -> dict[str, tuple[str, Callable[[int], dict], Callable[[int], dict]]]:
    """name -> (unit, simpy run, vegasim run); sizes scaled by *scale* (1.0: the anchor's)."""
    n = lambda k: max(1000, int(k * scale))  # noqa: E731
    return {
        "a_throughput": (
            "events/s",
            lambda s: throughput_simpy(s, total=n(1_000_000)),
            lambda s: throughput_vegasim(s, total=n(1_000_000)),
        ),
        "b_contention_3res": (
            "jobs/s",
            lambda s: queue_simpy(s, n(100_000), 3, 2.4, 1.0, n(10_000)),
            lambda s: queue_vegasim(s, n(100_000), 3, 2.4, 1.0, n(10_000)),
        ),
        "c_mm1": (
            "jobs/s",
            lambda s: queue_simpy(s, n(200_000), 1, 0.8, 1.0, n(10_000)),
            lambda s: queue_vegasim(s, n(200_000), 1, 0.8, 1.0, n(10_000)),
        ),
    }


def run_all(reps: int, scale: float) -> dict[str, Any]:
    out: dict[str, Any] = {
        "python": sys.version.split()[0],
        "simpy": simpy.__version__,
        "platform": platform.platform(),
        "reps": reps,
        "scale": scale,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "models": {},
    }
    seeds = [12345 + r for r in range(reps)]
    for name, (unit, run_simpy, run_vega) in models(scale).items():
        runs: dict[str, list[dict]] = {"simpy": [], "vegasim": []}
        for r, seed in enumerate(seeds):
            order = [("simpy", run_simpy), ("vegasim", run_vega)]
            for kernel, fn in order if r % 2 == 0 else order[::-1]:
                runs[kernel].append(fn(seed))
        med = {k: statistics.median(x["rate"] for x in v) for k, v in runs.items()}
        entry: dict[str, Any] = {
            "unit": unit,
            "runs": runs,
            "median_rate": med,
            "ratio": med["vegasim"] / med["simpy"],
            "ratio_per_rep": [
                v["rate"] / s["rate"] for s, v in zip(runs["simpy"], runs["vegasim"])
            ],
        }
        if "mean_wait" in runs["simpy"][0]:
            entry["mean_wait"] = {
                k: statistics.median(x["mean_wait"] for x in v) for k, v in runs.items()
            }
            entry["ci95"] = {k: statistics.median(x["ci95"] for x in v) for k, v in runs.items()}
        out["models"][name] = entry
    total = max(1000, int(1_000_000 * scale))
    for key, int_ns in (("floor_heapq_callbacks", False), ("floor_heapq_int_ns", True)):
        floor = [heapq_floor(s, total=total, int_ns=int_ns) for s in seeds]
        out[key] = {"runs": floor, "median_rate": statistics.median(f["rate"] for f in floor)}
    return out


def table(out: dict[str, Any]) -> str:
    lines = [
        f"python {out['python']}, simpy {out['simpy']}, reps {out['reps']}, "
        f"scale {out['scale']}, {out['platform']}",
        f"{'model':<20} {'unit':<9} {'SimPy':>12} {'vegasim':>12} {'ratio':>6}  "
        f"{'per-rep ratios':<20} mean wait s (SimPy | vegasim, 95% CI)",
    ]
    for name, e in out["models"].items():
        per = " ".join(f"{x:.2f}" for x in e["ratio_per_rep"])
        wait = ""
        if "mean_wait" in e:
            m, h = e["mean_wait"], e["ci95"]
            wait = f"{m['simpy']:.4f} ± {h['simpy']:.3f} | {m['vegasim']:.4f} ± {h['vegasim']:.3f}"
        lines.append(
            f"{name:<20} {e['unit']:<9} {e['median_rate']['simpy']:>12,.0f} "
            f"{e['median_rate']['vegasim']:>12,.0f} {e['ratio']:>5.2f}x  {per:<20} "
            f"{wait}"
        )
    a = out["models"]["a_throughput"]["median_rate"]
    for key, label in (
        ("floor_heapq_callbacks", "floor (heapq)"),
        ("floor_heapq_int_ns", "floor (heapq, int ns)"),
    ):
        f = out[key]["median_rate"]
        lines.append(
            f"{label:<21} {'events/s':<8} {f:>12,.0f}   = {f / a['simpy']:.2f}x SimPy, "
            f"{f / a['vegasim']:.2f}x vegasim on (a)"
        )
    return "\n".join(lines)


class _FloatDelays(core.Environment):
    """Experiment only (``--analysis``): vegasim's kernel with the int check of ``timeout``
    left out, so that model (a) runs on SimPy's float delays: what integer time costs."""

    __slots__ = ()

    def timeout(self, delay, value=None):  # Environment.timeout minus the check
        ev = core._new(core.Timeout)
        ev.env, ev._cbs, ev._value, ev._ok, ev._proc = self, None, value, True, None
        heapq.heappush(self._heap, (self._now + delay, next(self._seq), ev))
        return ev


def throughput_vegasim_floats(
    seed: int, n_procs: int = 1000, total: int = 1_000_000
) -> dict[str, Any]:
    rng, env, per = random.Random(seed), _FloatDelays(), total // n_procs

    def proc(env):
        for _ in range(per):
            yield env.timeout(rng.random())

    for _ in range(n_procs):
        env.process(proc(env))
    t0 = time.perf_counter()
    env.run()
    dt = time.perf_counter() - t0
    return {"wall_s": dt, "rate": n_procs * per / dt, "sim_end_s": env.now}


def analysis(reps: int, scale: float) -> dict[str, float]:
    """Model (a) five ways, alternating within each rep; median events/s of each."""
    total = max(1000, int(1_000_000 * scale))
    runs: dict[str, Callable[[int], dict]] = {
        "simpy": lambda s: throughput_simpy(s, total=total),
        "vegasim (int ns)": lambda s: throughput_vegasim(s, total=total),
        "vegasim, float delays": lambda s: throughput_vegasim_floats(s, total=total),
        "floor (heapq)": lambda s: heapq_floor(s, total=total),
        "floor (heapq, int ns)": lambda s: heapq_floor(s, total=total, int_ns=True),
    }
    rates: dict[str, list[float]] = {k: [] for k in runs}
    for r in range(reps):
        for k in list(runs) if r % 2 == 0 else list(runs)[::-1]:
            rates[k].append(runs[k](12345 + r)["rate"])
    return {k: statistics.median(v) for k, v in rates.items()}


def profile(model: str, scale: float) -> None:
    import cProfile
    import pstats

    run_vega = models(scale)[{"a": "a_throughput", "b": "b_contention_3res", "c": "c_mm1"}[model]][
        2
    ]
    prof = cProfile.Profile()
    prof.runcall(run_vega, 12345)
    pstats.Stats(prof).sort_stats("tottime").print_stats(12)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3, help="repetitions per model (default 3)")
    ap.add_argument("--scale", type=float, default=1.0, help="model size factor (1: anchor's)")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON ('-': stdout)")
    ap.add_argument("--profile", choices=["a", "b", "c"], help="cProfile vegasim on one model")
    ap.add_argument(
        "--analysis",
        action="store_true",
        help="model (a) also with float delays and against both heapq floors",
    )
    args = ap.parse_args(argv)
    print(machine_line(), flush=True)
    if args.profile:
        profile(args.profile, args.scale)
        return 0
    if args.analysis:
        med = analysis(args.reps, args.scale)
        for k, v in med.items():
            print(f"{k:<24} {v:>12,.0f} events/s  {v / med['simpy']:.2f}x SimPy")
        return 0
    out = run_all(args.reps, args.scale)
    print(table(out))
    if args.json == "-":
        print(json.dumps(out, indent=1))
    elif args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
