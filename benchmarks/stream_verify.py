"""What checking a stream costs: opening it (manifest digest and values), the chunk headers
alone (``stream info``), and full verification (sizes, sha256, headers: what a cache hit
costs, docs/reliability.md).

Usage::

    python benchmarks/stream_verify.py                     # quickstart-, court- and kitchen-sized
    python benchmarks/stream_verify.py --stream DIR ...    # real streams as well

The preset-sized streams are synthetic but laid out as the presets' are at the defaults
(docs/benchmarks/encode.md): quickstart 3 GOVs, 47 MB; court 5 GOVs, 485 MB; kitchen 14
GOVs, 759 MB. Each chunk is one key frame of explicit SH (the tensor data is what is hashed;
the header checks depend on the tensor count, not the bytes). The files are written first,
so they are read from the page cache: a cold disk adds its read time. Medians of 3.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from vegasim.codec import container as C
from vegasim.machine import machine_line

PRESETS = {"quickstart": (3, 47e6), "court": (5, 485e6), "kitchen": (14, 759e6)}
PER_GAUSSIAN = (3 + 4 + 3 + 1 + 16 * 3) * 4  # float32 geometry and degree-3 SH


def synthetic(path: Path, n_govs: int, total: float) -> Path:
    """A 3dgs-codec stream of ``n_govs`` one-frame GOVs of ``total`` bytes in all."""
    n = int(total / n_govs / PER_GAUSSIAN)
    rng = np.random.default_rng(0)
    objects = [C.ObjectEntry(0, "blob", n)]
    with C.StreamWriter(path) as w:
        for g in range(n_govs):
            t = {
                C.geom_key(g, 0, "means"): rng.normal(size=(n, 3)).astype(np.float32),
                C.geom_key(g, 0, "quats"): np.tile(np.float32([1, 0, 0, 0]), (n, 1)),
                C.geom_key(g, 0, "scales"): np.full((n, 3), 0.01, np.float32),
                C.geom_key(g, 0, "opacities"): np.full(n, 0.5, np.float32),
                C.sh_key(g, 0): rng.normal(size=(n, 16, 3)).astype(np.float32),
            }
            w.write_gov(g, key_frame=g, residual_frames=[], tensors=t, stored_objects={g: [0]})
        boxes = np.zeros((n_govs, 1, 2, 3), np.float32)
        boxes[:, :, 1] = 1.0
        w.write_manifest(
            C.build_manifest(
                codec="3dgs",
                colour="sh",
                settings={},
                scene={"name": "synthetic"},
                objects=objects,
                govs=w.govs,
                frames=w.frames,
                bboxes=boxes,
            )
        )
        w.commit()
    return path


def timed(fn, repeats: int = 3) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def measure(name: str, path: Path) -> None:
    r = C.StreamReader(path)
    size = sum(g.nbytes for g in r.manifest.govs)
    t_open = timed(lambda: C.StreamReader(path))
    t_head = timed(lambda: C.StreamReader(path).check_headers())
    t_full = timed(lambda: C.StreamReader(path).verify())
    rate = size / t_full / 1e9
    print(
        f"| {name} | {len(r.manifest.govs)} | {size / 1e6:,.1f} MB | {1e3 * t_open:.1f} ms | "
        f"{1e3 * t_head:.1f} ms | {1e3 * t_full:,.0f} ms | {rate:.2f} GB/s |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--stream", action="append", default=[], help="a real stream folder to measure too"
    )
    ap.add_argument("--presets", default=",".join(PRESETS), help="synthetic sizes to build")
    args = ap.parse_args()
    print(machine_line())
    print("| stream | GOVs | size | open | headers (info) | full verify (cache hit) | hash rate |")
    print("|---|---|---|---|---|---|---|")
    for s in args.stream:
        measure(Path(s).name, Path(s))
    with tempfile.TemporaryDirectory() as d:
        for name in filter(None, args.presets.split(",")):
            g, total = PRESETS[name]
            p = synthetic(Path(d) / name, g, total)
            measure(f"{name}-sized (synthetic)", p)
            shutil.rmtree(p)


if __name__ == "__main__":
    main()
