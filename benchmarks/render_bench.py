"""Renderer benchmark: the fast CPU path, the torch twin and the metrics.

Usage::

    python benchmarks/render_bench.py            # everything (a few minutes on 2 cores)
    python benchmarks/render_bench.py --quick    # fewer repeats
    python benchmarks/render_bench.py --only fast-250k

Scenes come from :func:`vegasim.testing.scenes.surface_scene`: flat Gaussians on a bumpy
wall, a floor and six spheres filling the view, log-normal on-screen sizes (median sigma
given per case), 60% nearly opaque, 15% outside the view (behind the camera or beside the
frustum), SH degree 3. Each case runs in its own subprocess so that its peak RSS is its own
(the RSS includes the scene, ~236 bytes per Gaussian). Figures are medians over repeats;
the machine is shared and noisy, so the script also prints the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from vegasim.machine import machine_line

CASES = {
    # name: (Gaussians, width, height, median sigma in px)
    "fast-250k-640x360": (250_000, 640, 360, 1.5),
    "fast-500k-1352x1014": (500_000, 1352, 1014, 3.0),
}


def _camera(w: int, h: int):
    from vegasim.camera import Camera

    return Camera.look_at((0, 0, 0), (0, 0, 1), width=w, height=h, fov_x_deg=60, up=(0, -1, 0))


def _scene(n: int, w: int, h: int, sigma: float):
    from vegasim.testing.scenes import surface_scene

    return surface_scene(n, _camera(w, h), seed=1, sigma_px=sigma)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def case_fast(name: str, repeats: int) -> dict:
    """Fast path: median total and stage times, blends per second, peak RSS, and the torch
    twin's forward (float32, no gradients) on the same scene."""
    from vegasim.render import render

    n, w, h, sigma = CASES[name]
    g = _scene(n, w, h, sigma)
    cam = _camera(w, h)
    rss_scene = _rss_mb()
    render(g, cam)  # JIT load / warm-up
    totals, cpu, stages = [], [], {"preprocess": [], "binning": [], "blend": []}
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = render(g, cam)
        totals.append((time.perf_counter() - t) * 1e3)
        cpu.append((time.process_time() - c) * 1e3)
        for k, v in out.stats["timings_ms"].items():
            stages[k].append(v)
    res = {
        "case": name,
        "gaussians": n,
        "size": f"{w}x{h}",
        "sigma_px": sigma,
        "n_drawn": out.stats["n_drawn"],
        "tile_pairs": out.stats["tile_pairs"],
        "blends": out.stats["blends"],
        "blends_per_pixel": out.stats["blends"] / (w * h),
        "total_ms": float(np.median(totals)),
        "total_min_ms": float(np.min(totals)),
        "cpu_ms": float(np.median(cpu)),
        **{f"{k}_ms": float(np.median(v)) for k, v in stages.items()},
        "rss_scene_mb": rss_scene,
        "peak_rss_fast_mb": _peak_mb(),
    }
    res["blends_per_s"] = res["blends"] / (res["blend_ms"] / 1e3)
    if w * h <= 640 * 360:
        res["twin_forward_ms"] = _twin_forward_ms(g, cam, max(2, repeats // 3))
        res["peak_rss_with_twin_mb"] = _peak_mb()
    else:
        res["twin_forward_ms"] = None  # tens of millions of pixel pairs: GBs of tensors
    return res


def _twin_forward_ms(g, cam, repeats: int) -> float:
    import torch

    from vegasim.render.torch_twin import render_torch

    ts = [torch.from_numpy(np.array(a)) for a in (g.means, g.quats, g.scales, g.opacities, g.sh)]
    with torch.no_grad():
        render_torch(*ts, cam)
        out = []
        for _ in range(repeats):
            t = time.perf_counter()
            render_torch(*ts, cam)
            out.append((time.perf_counter() - t) * 1e3)
    return float(np.median(out))


def case_twin_grad(repeats: int) -> dict:
    """The encoder's use: forward + backward at 320x180 of scenes made for 1280x720
    (so splats are small there), 250K and 500K Gaussians, float32."""
    import torch

    from vegasim.render.torch_twin import rasterize_torch

    res = {"case": "twin-grad-320x180"}
    for n in (250_000, 500_000):
        g = _scene(n, 1280, 720, 1.5)
        cam = _camera(1280, 720).with_size(320, 180)
        fwd, bwd = [], []
        for _ in range(repeats + 1):
            ps = [
                torch.tensor(np.array(a), requires_grad=True)
                for a in (g.means, g.quats, g.scales, g.opacities, g.sh)
            ]
            t0 = time.perf_counter()
            out = rasterize_torch(*ps, cam)
            t1 = time.perf_counter()
            out["image"].square().sum().backward()
            t2 = time.perf_counter()
            fwd.append((t1 - t0) * 1e3)
            bwd.append((t2 - t1) * 1e3)
        res[f"{n // 1000}k"] = {
            "forward_ms": float(np.median(fwd[1:])),
            "backward_ms": float(np.median(bwd[1:])),
            "n_drawn": out["stats"]["n_drawn"],
            "blends": out["stats"]["blends"],
        }
    res["peak_rss_mb"] = _peak_mb()
    return res


def case_metrics(repeats: int) -> dict:
    from vegasim.render import metrics as M

    rng = np.random.default_rng(0)
    a = rng.random((360, 640, 3)).astype(np.float32)
    b = np.clip(a + rng.normal(0, 0.05, a.shape), 0, 1).astype(np.float32)
    res = {"case": "metrics-640x360"}
    for name in ("psnr", "ssim", "delta_e2000_fast", "delta_e2000"):
        fn = getattr(M, name)
        fn(a, b)
        ts = []
        for _ in range(repeats if name != "delta_e2000" else 2):
            t = time.perf_counter()
            fn(a, b)
            ts.append((time.perf_counter() - t) * 1e3)
        res[f"{name}_ms"] = float(np.median(ts))
    if M.flip_available():
        t = time.perf_counter()
        M.flip(a, b)
        res["flip_ms"] = (time.perf_counter() - t) * 1e3
    return res


def case_jit() -> dict:
    """First-call time of a tiny render in a fresh process: with an empty numba cache
    (cold compile) and then with the cache it wrote."""
    code = (
        "import time; t=time.perf_counter(); import numpy as np;"
        "from vegasim.render import render; from vegasim.render.fast import warm_up;"
        "t1=time.perf_counter(); warm_up(); t2=time.perf_counter();"
        "print((t1-t)*1e3, (t2-t1)*1e3)"
    )
    res = {"case": "jit-first-call"}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "VEGASIM_CACHE": tmp}
        env.pop("NUMBA_CACHE_DIR", None)
        for label in ("cold", "cached"):
            out = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            imp, first = (float(x) for x in out.stdout.split())
            res[f"{label}_first_render_ms"] = first
            res[f"{label}_import_ms"] = imp
    return res


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--only", help="run one case (substring of its name)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    print(machine_line(), flush=True)
    repeats = 3 if args.quick else 9
    if args.child:
        if args.child in CASES:
            res = case_fast(args.child, repeats)
        elif args.child == "twin":
            res = case_twin_grad(max(2, repeats // 3))
        else:
            res = case_metrics(repeats)
        print(json.dumps(res))
        return
    print(f"load average {os.getloadavg()}, cpus {os.cpu_count()}", flush=True)
    names = list(CASES) + ["twin", "metrics"]
    if not args.only or "jit" in args.only:
        print(json.dumps(case_jit()), flush=True)
    for name in names:
        if args.only and args.only not in name:
            continue
        cmd = [sys.executable, __file__, "--child", name] + (["--quick"] if args.quick else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        res = json.loads(out.stdout.strip().splitlines()[-1])
        res["load_after"] = round(os.getloadavg()[0], 2)
        print(json.dumps(res), flush=True)
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
