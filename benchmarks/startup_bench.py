"""What the first render in a fresh process costs, and where it goes.

Usage::

    python benchmarks/startup_bench.py              # 7 fresh processes per case, medians
    python benchmarks/startup_bench.py --runs 11 --n 250000

Every measurement is a new interpreter (the numba kernels come from the on-disk cache, which
the script fills first), so nothing is warm but the OS page cache. Cases, alternated run by
run so that the machine's load hits all of them alike:

- ``render``: ``from vegasim.render import render`` and two renders of the same scene; the
  first render's excess over the second is what a process pays once;
- ``steps``: the same excess taken apart: ``import numba``, numba's own first-call set-up
  (its target context: every lowering registry, and the ``scipy.linalg`` import its BLAS
  check makes), ``import vegasim.render.fast`` (the kernel dispatchers), the first render
  (loading and linking the cached kernels, starting the thread pool), the second;
- ``cli``: ``vegasim render`` on a PLY of the scene, the whole process, beside ``python -c
  pass`` (the interpreter alone).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENE = """
import numpy as np
from vegasim.camera import Camera
from vegasim.gaussians import Gaussians
from vegasim.testing.scenes import surface_scene
cam = Camera.look_at((0, 0, 0), (0, 0, 1), width={w}, height={h}, fov_x_deg=60, up=(0, -1, 0))
g = surface_scene({n}, cam, seed=1)
"""

RENDER = (
    """
import time, json
t0 = time.perf_counter()
from vegasim.render import render
t1 = time.perf_counter()
"""
    + SCENE
    + """
t2 = time.perf_counter(); render(g, cam); t3 = time.perf_counter(); render(g, cam); t4 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "first": t3 - t2, "second": t4 - t3}}))
"""
)

STEPS = (
    """
import time, json
t0 = time.perf_counter()
import numpy as np
import numba
t1 = time.perf_counter()
from numba.core.registry import cpu_target
cpu_target.typing_context.refresh()  # the typing and lowering registries, as the first
cpu_target.target_context.refresh()  # kernel call (compiled or cached) builds them
t2 = time.perf_counter()
import vegasim.render.fast
from vegasim.render import render
t3 = time.perf_counter()
"""
    + SCENE
    + """
t4 = time.perf_counter(); render(g, cam); t5 = time.perf_counter(); render(g, cam); t6 = time.perf_counter()
print(json.dumps({{"import numba": t1 - t0, "numba set-up": t2 - t1, "import kernels": t3 - t2,
                  "first": t5 - t4, "second": t6 - t5}}))
"""
)


def _child(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _timed(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=True)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=7, help="fresh processes per case")
    ap.add_argument("--n", type=int, default=20_000, help="Gaussians in the scene")
    ap.add_argument("--size", default="640x360", help="image size WxH")
    a = ap.parse_args()
    from vegasim.machine import machine_line

    print(machine_line(), flush=True)
    w, h = (int(v) for v in a.size.split("x"))
    fmt = dict(n=a.n, w=w, h=h)
    render_code, steps_code = RENDER.format(**fmt), STEPS.format(**fmt)
    with tempfile.TemporaryDirectory() as d:
        ply, cams, out = Path(d) / "scene.ply", Path(d) / "cameras.json", Path(d) / "view"
        subprocess.run(
            [
                sys.executable,
                "-c",
                SCENE.format(**fmt)
                + f"""
from vegasim.scene.ply import write_ply
from vegasim.camera import write_cameras_json
write_ply({str(ply)!r}, g)
write_cameras_json({str(cams)!r}, [cam])
""",
            ],
            check=True,
        )
        cli = [
            sys.executable,
            "-m",
            "vegasim",
            "render",
            str(ply),
            "--cameras",
            str(cams),
            "--out",
            str(out),
        ]
        _child(render_code)  # fills the kernel cache if it is cold
        _timed(cli)
        res: dict[str, list[dict]] = {"render": [], "steps": [], "cli": []}
        for _ in range(a.runs):
            res["render"].append(_child(render_code))
            res["steps"].append(_child(steps_code))
            res["cli"].append(
                {
                    "vegasim render": _timed(cli),
                    "python -c pass": _timed([sys.executable, "-c", "pass"]),
                }
            )
    print(f"{a.n:,} Gaussians at {w}x{h}; medians of {a.runs} fresh processes, ms:")
    for case, rows in res.items():
        med = {k: statistics.median(r[k] for r in rows) * 1e3 for k in rows[0]}
        line = "   ".join(f"{k} {v:.0f}" for k, v in med.items())
        if "first" in med:
            line += f"   first - second {med['first'] - med['second']:.0f}"
        print(f"{case:<7} {line}")
    print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
