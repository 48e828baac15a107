"""Synthetic scene generation speed and memory.

    python benchmarks/scene_bench.py [--presets kitchen,court,quickstart] [--frames 40] [--repeats 3]

For each preset: the one-time build (canonical Gaussians: sampling, textures, SH), the median
time of ``frame(i)`` over frames after the build (target: <= 50 ms for ``kitchen`` on 2
cores), the canonical arrays' size, and the peak memory one ``frame(i)`` call allocates on
top of them (traced with ``tracemalloc``, which numpy reports its buffers to).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import tracemalloc

from vegasim.machine import machine_line
from vegasim.scene.synth import build_preset


def bench(name: str, frames: int, repeats: int) -> dict:
    builds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        scene = build_preset(name)
        assert scene.objects  # builds the canonical Gaussians (done on first use)
        builds.append(time.perf_counter() - t0)
    n = min(frames, scene.n_frames)
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        scene.frame(i)
        times.append(time.perf_counter() - t0)
    canon = scene.canonical_nbytes
    tracemalloc.start()
    scene.frame(n // 2)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "preset": name,
        "objects": len(scene.objects),
        "gaussians": scene.n_gaussians,
        "build_s": statistics.median(builds),
        "frame_ms_median": 1000 * statistics.median(times),
        "frame_ms_p90": 1000 * sorted(times)[int(0.9 * (len(times) - 1))],
        "canonical_mb": canon / 2**20,
        "frame_peak_mb": peak / 2**20,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="kitchen,court,quickstart")
    ap.add_argument("--frames", type=int, default=40, help="frames timed per preset")
    ap.add_argument("--repeats", type=int, default=3, help="builds timed per preset")
    args = ap.parse_args(argv)
    print(machine_line(), flush=True)
    cols = (
        "preset",
        "objects",
        "gaussians",
        "build_s",
        "frame_ms_median",
        "frame_ms_p90",
        "canonical_mb",
        "frame_peak_mb",
    )
    sys.stdout.write(" | ".join(cols) + "\n")
    for name in args.presets.split(","):
        r = bench(name, args.frames, args.repeats)
        sys.stdout.write(
            " | ".join(f"{r[c]:.2f}" if isinstance(r[c], float) else str(r[c]) for c in cols) + "\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
