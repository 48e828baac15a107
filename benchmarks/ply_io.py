"""Benchmark 3DGS PLY reading and writing, and the PLY scene sources' per-frame cost.

Usage: ``python benchmarks/ply_io.py [--n 250000] [--repeats 7]``. Prints the median (and
min) over repeats, and the full read's time over the raw one (both alternate, after one read
that loads the decode kernel); the machine is shared, so medians are what to quote.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from vegasim.gaussians import Gaussians
from vegasim.machine import machine_line
from vegasim.scenario_tables import MotionSpec
from vegasim.scene.ply import read_ply, write_ply
from vegasim.scene.ply_format import read_ply_raw
from vegasim.scene.sequence import PlyMotion, PlySequence


def _timeit(fn, repeats: int) -> tuple[float, float]:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts) * 1e3, min(ts) * 1e3


def _gaussians(n: int, seed: int = 0) -> Gaussians:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Gaussians(
        rng.normal(size=(n, 3)), q, np.exp(rng.normal(-4, 1, (n, 3))), rng.uniform(0, 1, n),
        rng.normal(size=(n, 16, 3)) * 0.1, rng.integers(0, 16, n).astype(np.int32),
    )  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=250_000)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    print(machine_line(), flush=True)
    g = _gaussians(a.n)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "frame_00000.ply"
        write_ply(path, g)
        size = path.stat().st_size
        print(f"{a.n:,} Gaussians, SH degree 3 + object_id: {size / 1e6:.1f} MB per file")
        med, best = _timeit(lambda: write_ply(path, g), a.repeats)
        print(
            f"{'write_ply':<28} median {med:8.1f} ms   min {best:8.1f} ms   {size / 1e6 / (med / 1e3):6.0f} MB/s"
        )
        read_ply(path)  # loads the decode kernel (numba) once, as any process does
        # Full and raw reads alternate, so that the machine's load hits both alike.
        times: dict[str, list[float]] = {"read_ply": [], "read_ply_raw": []}
        for _ in range(a.repeats):
            for label, fn in (("read_ply", read_ply), ("read_ply_raw", read_ply_raw)):
                t = time.perf_counter()
                fn(path)
                times[label].append(time.perf_counter() - t)
        for label, ts in times.items():
            med, best = statistics.median(ts) * 1e3, min(ts) * 1e3
            print(
                f"{label:<28} median {med:8.1f} ms   min {best:8.1f} ms   {size / 1e6 / (med / 1e3):6.0f} MB/s"
            )
        ratio = statistics.median(times["read_ply"]) / statistics.median(times["read_ply_raw"])
        print(f"{'read_ply / read_ply_raw':<28} {ratio:.2f}")
        for k in range(1, 4):
            write_ply(Path(d) / f"frame_{k:05d}.ply", g)
        seq = PlySequence(d)
        med, best = _timeit(lambda: _cycle(seq), a.repeats)
        print(f"{'PlySequence.frame (uncached)':<28} median {med:8.1f} ms   min {best:8.1f} ms")
        specs = [MotionSpec(object=j, kind="spin", params={"period_s": 2.0}) for j in range(8)]
        mot = PlyMotion(path, None, specs, fps=30, duration_s=10)
        counter = iter(range(10**9))
        med, best = _timeit(lambda: mot.frame(next(counter) % mot.n_frames), a.repeats)
        print(f"{'PlyMotion.frame (8/16 move)':<28} median {med:8.1f} ms   min {best:8.1f} ms")


_state = {"k": 0}


def _cycle(seq: PlySequence):
    """Frames 1, 2, 3, 1, ...: with a cache of two frames every call is a read from disk."""
    _state["k"] = _state["k"] % 3 + 1
    return seq.frame(_state["k"])


if __name__ == "__main__":
    main()
