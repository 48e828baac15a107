"""vegasim's fast renderer against the plain numba baseline rasterizer, in one process.

Usage::

    python benchmarks/raster_vs_baseline.py                 # 250K @ 640x360 and 500K @ 1352x1014
    python benchmarks/raster_vs_baseline.py --repeats 15 --only 250k
    NUMBA_CPU_NAME=haswell NUMBA_CACHE_DIR=/tmp/nb-haswell python benchmarks/raster_vs_baseline.py

The baseline is the anchor rasterizer kept beside the repository (``shared/anchors/
raster_baseline.py`` next to the checkout); without it the script says so and exits. Both
renderers see the same scene (:func:`vegasim.testing.scenes.surface_scene`, written as a 3DGS
PLY for the baseline, whose PLY load is done once, outside the timings) and the same camera,
and both are compiled in this process for the same numba target (the host's, or
``NUMBA_CPU_NAME``; give that target its own ``NUMBA_CACHE_DIR``). The two are timed
alternately, one render each per round, so that the machine's load hits both alike; the
script prints the medians, their ratio (ours / baseline: below 1 is faster) and how far
the two images differ.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ANCHOR = Path(__file__).resolve().parents[2] / "shared" / "anchors" / "raster_baseline.py"
CASES = {
    # name: (Gaussians, width, height, median sigma in px)
    "250k-640x360": (250_000, 640, 360, 1.5),
    "500k-1352x1014": (500_000, 1352, 1014, 3.0),
}


def _load_baseline():
    """The anchor as a module. It widens vectors to 512 bits on AVX-512 hosts unless told not
    to; with a forced target (``NUMBA_CPU_NAME``) that would put the host's features back on,
    so it is told not to."""
    if os.environ.get("NUMBA_CPU_NAME"):
        os.environ["RASTER_AVX512"] = "0"
    spec = importlib.util.spec_from_file_location("raster_baseline", ANCHOR)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["raster_baseline"] = mod
    spec.loader.exec_module(mod)
    return mod


def _camera(w: int, h: int):
    from vegasim.camera import Camera

    return Camera.look_at((0, 0, 0), (0, 0, 1), width=w, height=h, fov_x_deg=60, up=(0, -1, 0))


def _camera_dict(cam) -> dict:
    return {
        "rotation": cam.rotation.tolist(), "position": list(map(float, cam.position)),
        "fx": float(cam.fx), "fy": float(cam.fy), "width": int(cam.width), "height": int(cam.height),
    }  # fmt: skip


def _baseline_arrays(base, ply: Path):
    """The baseline's inputs from the PLY: its own loader when ``plyfile`` is installed, else
    the same three arrays built from :func:`vegasim.scene.ply_format.read_ply_raw` (the float32
    property matrix in file order, the columns of x y z opacity scale_0..2 rot_0..3, and
    per channel the columns of f_dc and its f_rest run)."""
    try:
        return base.load_ply_raw(str(ply))
    except ImportError:
        pass
    import numpy as np

    from vegasim.scene.ply_format import read_ply_raw

    props, n = read_ply_raw(ply)
    names = list(props)
    raw = np.empty((n, len(names)), np.float32)
    for j, k in enumerate(names):
        raw[:, j] = props[k]
    col = {k: j for j, k in enumerate(names)}
    keys = [
        "x",
        "y",
        "z",
        "opacity",
        "scale_0",
        "scale_1",
        "scale_2",
        "rot_0",
        "rot_1",
        "rot_2",
        "rot_3",
    ]
    k1 = sum(k.startswith("f_rest_") for k in names) // 3
    sh = [[col[f"f_dc_{c}"]] + [col[f"f_rest_{c * k1 + j}"] for j in range(k1)] for c in range(3)]
    return raw, np.array([col[k] for k in keys], np.int64), np.array(sh, np.int64)


def run_case(base, name: str, repeats: int, tmp: Path) -> dict:
    import numpy as np

    from vegasim.render import render
    from vegasim.scene.ply import read_ply, write_ply
    from vegasim.testing.scenes import surface_scene

    n, w, h, sigma = CASES[name]
    cam = _camera(w, h)
    ply = tmp / f"{name}.ply"
    write_ply(ply, surface_scene(n, cam, seed=1, sigma_px=sigma), object_ids=False)
    g = read_ply(ply)  # what the baseline sees (activations rounded through the file)
    raw, bc, shc = _baseline_arrays(base, ply)
    camd = _camera_dict(cam)
    ours = render(g, cam).image  # compile / load both
    theirs = base.render_raw(raw, bc, shc, camd)
    t_ours, t_base, c_ours, c_base = [], [], [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        render(g, cam)
        t_ours.append(time.perf_counter() - t)
        c_ours.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        base.render_raw(raw, bc, shc, camd)
        t_base.append(time.perf_counter() - t)
        c_base.append(time.process_time() - c)
    mo, mb = statistics.median(t_ours) * 1e3, statistics.median(t_base) * 1e3
    co, cb = statistics.median(c_ours) * 1e3, statistics.median(c_base) * 1e3
    diff = np.abs(ours.astype(np.float64) - theirs)
    return {
        "case": name, "ours_ms": mo, "baseline_ms": mb, "ratio": mo / mb,
        "ours_cpu_ms": co, "baseline_cpu_ms": cb, "cpu_ratio": co / cb,
        "ours_min_ms": min(t_ours) * 1e3, "baseline_min_ms": min(t_base) * 1e3,
        "max_abs_diff": float(diff.max()), "share_over_1e-3": float((diff > 1e-3).any(-1).mean()),
    }  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--only", help="run the cases whose name contains this")
    a = ap.parse_args()
    if not ANCHOR.exists():
        print(f"skipped: the baseline rasterizer is not at {ANCHOR}")
        return 0
    base = _load_baseline()
    from vegasim.machine import machine_line

    print(machine_line(), flush=True)
    with tempfile.TemporaryDirectory() as d:
        for name in CASES:
            if a.only and a.only not in name:
                continue
            r = run_case(base, name, a.repeats, Path(d))
            print(
                f"{r['case']:<16} ours {r['ours_ms']:7.1f} ms (min {r['ours_min_ms']:.1f})   "
                f"baseline {r['baseline_ms']:7.1f} ms (min {r['baseline_min_ms']:.1f})   "
                f"ratio {r['ratio']:.2f}   CPU ms {r['ours_cpu_ms']:.0f} / {r['baseline_cpu_ms']:.0f} "
                f"= {r['cpu_ratio']:.2f}   image |diff| max {r['max_abs_diff']:.1e}, "
                f"{100 * r['share_over_1e-3']:.3f}% px > 1e-3   load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
