"""What Dask costs and gives a sweep: a 40-cell timeline-only grid three ways.

    python benchmarks/sweep_bench.py [--out /tmp/sweep-bench] [--workers 1,2]

The grid is quickstart (30 frames, 0.1 scale, 160×90, a quick encoder) × 5 policies × 2
devices × 2 configurations × 2 target frame rates = 40 timeline-only cells on one stream. The
stream is encoded and one run played first (not timed: numba's cache then holds every
kernel). Then the same grid runs into a fresh folder

* in this process without Dask (``--in-process``): the baseline;
* on a local cluster of 1 worker, and of 2 workers (``--workers``).

For each it prints the wall time from the first task to the table (``exec``), the cluster's
start and storage check (``start``), and the total; the speed-up of N workers over 1 and over
the baseline, and Dask's overhead per cell: (1-worker exec - in-process exec) / cells, which
includes each worker's one-time imports and compiled-kernel loads. Finally, on paper, how a
450-run kitchen study would scale: cells × time per cell / workers + the stream builds, which
cannot be split (``--run-s`` and ``--stream-s``: the kitchen figures in docs/BENCHMARKS.md).
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

from vegasim.machine import machine_line

SCENE = {
    "scene.frames": 30,
    "scene.scale": 0.1,
    "render.width": 160,
    "render.height": 90,
    "encoder.key_iters": 40,
    "encoder.residual_iters": 8,
    "encoder.gov": "fixed",
    "encoder.gov_length": 10,
    "encoder.dyn_iters": 2,
    "encoder.rig_width": 96,
    "encoder.dyn_width": 96,
    "encoder.rd_views": 2,
    "encoder.quality_views": 1,
    "encoder.batch": 8192,
}
AXES = [
    "player.policy=vega,random,all,critical,optimal",
    "device.name=galaxy-s24,galaxy-s25",
    "device.config=cpu,cpu+gpu+npu",
    "player.target_fps=30,60",
]


def _timed(out: Path, **kw) -> dict[str, float]:
    from vegasim.sweep import parse_axis, sweep

    shutil.rmtree(out, ignore_errors=True)
    started: list[float] = []
    t0 = time.perf_counter()
    res = sweep(
        "quickstart",
        out,
        axes=[parse_axis(a) for a in AXES],
        overrides=SCENE,
        render=False,
        on_start=lambda _: started.append(time.perf_counter()),
        **kw,
    )
    t1 = time.perf_counter()
    assert res.failed == 0 and len(res.table) == 40, res.table[
        res.table.status != "ok"
    ].error.tolist()
    s = started[0] if started else t0
    return {
        "start": s - t0,
        "exec": t1 - s,
        "total": t1 - t0,
        "cells": len(res.table),
        "table": res.table,
        "workers": res.workers,
    }


def paper_model(
    run_s: float, stream_s: float, streams: int, cells: int, overhead_s: float
) -> list[str]:
    """A 450-run study's wall time by workers: the streams (each on one worker, in parallel
    up to the workers) then the runs shared out."""
    lines = [f"{'workers':>8} {'streams h':>10} {'runs h':>8} {'total h':>8} {'speed-up':>9}"]
    base = None
    for w in (1, 2, 4, 8, 16, 32, 64, 128):
        t_streams = math.ceil(streams / w) * stream_s
        t_runs = math.ceil(cells / w) * (run_s + overhead_s)
        total = t_streams + t_runs
        base = base or total
        lines.append(
            f"{w:>8} {t_streams / 3600:>10.2f} {t_runs / 3600:>8.2f} {total / 3600:>8.2f} "
            f"{base / total:>8.1f}x"
        )
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=os.path.join(tempfile.gettempdir(), "sweep-bench"))
    p.add_argument("--workers", default="1,2", help="local cluster sizes to time")
    p.add_argument(
        "--run-s", type=float, default=120.0, help="one kitchen run with quality, seconds"
    )
    p.add_argument(
        "--stream-s", type=float, default=2400.0, help="one kitchen stream encode, seconds"
    )
    args = p.parse_args()
    print(machine_line())
    from vegasim.player import open_stream
    from vegasim.scenario import load_scenario

    t = time.perf_counter()
    sc = load_scenario("quickstart", SCENE)
    open_stream(sc)
    print(f"stream ready in {time.perf_counter() - t:.1f} s (cached after the first time)")
    from vegasim.run import run_scenario

    t = time.perf_counter()  # compiled kernels into numba's cache, so that no variant pays for them
    run_scenario(sc, out=Path(args.out) / "warm-up", render=False)
    print(f"warm-up run {time.perf_counter() - t:.1f} s")
    out = Path(args.out)
    rows = {"in-process": _timed(out / "inproc", in_process=True)}
    for n in (int(x) for x in args.workers.split(",")):
        rows[f"{n} worker(s)"] = _timed(out / f"w{n}", workers=n)
    print(f"\n{'how':<12} {'start s':>8} {'exec s':>8} {'total s':>8} {'s/cell':>7}")
    for name, r in rows.items():
        print(
            f"{name:<12} {r['start']:>8.1f} {r['exec']:>8.1f} {r['total']:>8.1f} {r['exec'] / r['cells']:>7.2f}"
        )
    from vegasim.sweep.results import comparable

    ref = comparable(rows["in-process"]["table"])
    same = all(comparable(r["table"]).equals(ref) for r in rows.values())
    print(f"tables equal but the wall-clock columns: {same}")
    base = rows["in-process"]
    one = rows.get("1 worker(s)")
    if one:
        overhead = (one["exec"] - base["exec"]) / base["cells"]
        print(
            f"Dask overhead per cell (1 worker exec - in-process exec, / cells): {overhead:.3f} s"
        )
        for name, r in rows.items():
            if name.endswith("worker(s)") and name != "1 worker(s)":
                print(
                    f"{name}: exec speed-up {one['exec'] / r['exec']:.2f}x over 1 worker, "
                    f"{base['exec'] / r['exec']:.2f}x over in-process; total {base['total'] / r['total']:.2f}x"
                )
    else:
        overhead = 0.0
    print(
        f"\non paper: 450 kitchen runs (5 policies x 2 devices x 3 configurations x 3 traces x 5 run seeds), "
        f"{args.run_s:.0f} s per run, {args.stream_s / 60:.0f} min per stream, {max(overhead, 0):.2f} s Dask "
        "overhead per cell"
    )
    for title, streams in (
        ("one stream (run seeds only)", 1),
        ("five streams (a seed per stream)", 5),
    ):
        print(f"- {title}:")
        for line in paper_model(args.run_s, args.stream_s, streams, 450, max(overhead, 0.0)):
            print("  " + line)


if __name__ == "__main__":
    main()
