"""Quality metrics benchmark: the separate PSNR, SSIM (scikit-image) and float32 ΔE2000
functions the player called per frame before, against the fused pass
(:func:`vegasim.render.metrics.score`, ground-truth terms precomputed), beside rendering a
frame of the same size with the fast path, all in one process.

Usage::

    python benchmarks/metrics_bench.py             # 640x360 and 1352x1014, 7 repeats
    python benchmarks/metrics_bench.py --quick     # 3 repeats
    NUMBA_CPU_NAME=haswell NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/metrics_bench.py

The images are renders, not noise: the ground truth is a 250K-Gaussian
:func:`vegasim.testing.scenes.surface_scene` frame (quantised to uint16 as the ground-truth
cache stores it), the scored image the same scene with every third Gaussian dropped. The
render timed is the ground truth's own. Also timed: computing the ground truth's terms
(:func:`vegasim.render.metrics.reference`, into the last one's arrays as the player does,
and into fresh ones) and reading the same terms back from an uncompressed ``.npz`` in the
page cache, which is what storing them beside the ground-truth image would cost per frame.
Figures are medians over repeats, wall and CPU (all threads); the load average is printed
before and after each size, since the machine may be shared. The fused values are printed
in full, so that runs compiled for two targets can be compared digit for digit.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from vegasim.machine import machine_line

SIZES = {  # (width, height): median on-screen sigma in px, as benchmarks/render_bench.py
    (640, 360): 1.5,
    (1352, 1014): 3.0,
}
GAUSSIANS = 250_000


_CPU: dict[int, float] = {}


def _median_ms(fn, repeats: int) -> float:
    """Median wall ms over ``repeats`` calls; the median CPU ms (all threads) goes to _CPU."""
    ts, cs = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        ts.append((time.perf_counter() - t) * 1e3)
        cs.append((time.process_time() - c) * 1e3)
    _CPU[id(fn)] = float(np.median(cs))
    return float(np.median(ts))


def _timed(res: dict, key: str, fn, repeats: int) -> None:
    res[f"{key}_ms"] = _median_ms(fn, repeats)
    res[f"{key}_cpu_ms"] = _CPU[id(fn)]


def _images(w: int, h: int, sigma: float):
    from vegasim.camera import Camera
    from vegasim.render import render
    from vegasim.testing.scenes import surface_scene

    cam = Camera.look_at((0, 0, 0), (0, 0, 1), width=w, height=h, fov_x_deg=60, up=(0, -1, 0))
    g = surface_scene(GAUSSIANS, cam, seed=1, sigma_px=sigma)
    gt = render(g, cam).image
    gt = np.round(np.clip(gt, 0, 1) * 65535.0).astype(np.uint16).astype(np.float32) / 65535.0
    img = render(g.take(np.flatnonzero(np.arange(g.n) % 3 != 0)), cam).image
    return g, cam, gt, img


def _load_terms_ms(ref, repeats: int) -> tuple[float, float]:
    """(ms to read the float64 terms back from an .npz in the page cache, its MB)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "terms.npz"
        np.savez(path, mean=ref.mean, var=ref.var, lab=ref.lab)

        def load() -> None:
            with np.load(path) as z:
                for k in z.files:
                    z[k]

        load()
        return _median_ms(load, repeats), path.stat().st_size / 1e6


def bench(w: int, h: int, sigma: float, repeats: int) -> dict:
    from vegasim.render import metrics as M
    from vegasim.render import render

    g, cam, gt, img = _images(w, h, sigma)
    render(g, cam)  # warm
    ref = M.reference(gt)
    fused = M.score(img, ref)
    old = (M.psnr(img, gt), M.ssim(img, gt), M.delta_e2000_fast(img, gt))
    res = {"size": f"{w}x{h}", "gaussians": GAUSSIANS, "load_before": round(os.getloadavg()[0], 2)}
    _timed(res, "render", lambda: render(g, cam), repeats)
    _timed(res, "psnr", lambda: M.psnr(img, gt), repeats)
    _timed(res, "ssim", lambda: M.ssim(img, gt), repeats)
    _timed(res, "delta_e_fast", lambda: M.delta_e2000_fast(img, gt), repeats)
    res["separate_ms"] = res["psnr_ms"] + res["ssim_ms"] + res["delta_e_fast_ms"]
    res["separate_cpu_ms"] = res["psnr_cpu_ms"] + res["ssim_cpu_ms"] + res["delta_e_fast_cpu_ms"]
    _timed(res, "fused", lambda: M.score(img, ref), repeats)
    _timed(res, "fused_maps", lambda: M.score(img, ref, maps=True), repeats)
    spare = M.reference(gt)
    _timed(res, "reference", lambda: M.reference(gt, reuse=spare), repeats)  # the player's way
    _timed(res, "reference_alloc", lambda: M.reference(gt), repeats)
    res["reference_load_ms"], res["reference_mb"] = _load_terms_ms(ref, repeats)
    res["fused_over_render"] = res["fused_ms"] / res["render_ms"]
    res["fused_plus_reference_over_render"] = (res["fused_ms"] + res["reference_ms"]) / res[
        "render_ms"
    ]
    res["separate_over_fused"] = res["separate_ms"] / res["fused_ms"]
    res["cpu_fused_over_render"] = res["fused_cpu_ms"] / res["render_cpu_ms"]
    res["cpu_fused_plus_reference_over_render"] = (
        res["fused_cpu_ms"] + res["reference_cpu_ms"]
    ) / res["render_cpu_ms"]
    res["psnr_db"], res["ssim"], res["delta_e"] = fused[:3]
    res["diff_vs_separate"] = [abs(a - b) for a, b in zip(fused[:3], old)]
    res["load_after"] = round(os.getloadavg()[0], 2)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="3 repeats instead of 7")
    args = ap.parse_args()
    print(machine_line(), flush=True)
    from vegasim._jit import num_threads

    print(
        f"numba threads {num_threads()}, NUMBA_CACHE_DIR {os.environ.get('NUMBA_CACHE_DIR')}",
        flush=True,
    )
    repeats = 3 if args.quick else 7
    for (w, h), sigma in SIZES.items():
        r = bench(w, h, sigma, repeats)
        print(
            f"{r['size']} ({r['gaussians']} Gaussians), load {r['load_before']} -> {r['load_after']}"
        )
        print(
            f"  render {r['render_ms']:.1f} ms | separate {r['separate_ms']:.1f} ms (PSNR {r['psnr_ms']:.1f}, "
            f"SSIM {r['ssim_ms']:.1f}, ΔE fast {r['delta_e_fast_ms']:.1f}) | fused {r['fused_ms']:.1f} ms "
            f"({r['fused_maps_ms']:.1f} with maps) | reference {r['reference_ms']:.1f} ms "
            f"({r['reference_alloc_ms']:.1f} in fresh arrays; read back {r['reference_load_ms']:.1f} ms, "
            f"{r['reference_mb']:.1f} MB)"
        )
        print(
            f"  fused / render {r['fused_over_render']:.2f}, (fused + reference) / render "
            f"{r['fused_plus_reference_over_render']:.2f}, separate / fused {r['separate_over_fused']:.1f}x"
        )
        print(
            f"  CPU ms (all threads): render {r['render_cpu_ms']:.1f} | separate {r['separate_cpu_ms']:.1f} | "
            f"fused {r['fused_cpu_ms']:.1f} | reference {r['reference_cpu_ms']:.1f}; fused / render "
            f"{r['cpu_fused_over_render']:.2f}, (fused + reference) / render "
            f"{r['cpu_fused_plus_reference_over_render']:.2f}"
        )
        print(
            f"  PSNR {r['psnr_db']:.4f} dB, SSIM {r['ssim']:.6f}, ΔE {r['delta_e']:.5f}; |fused - separate| "
            + ", ".join(f"{d:.1e}" for d in r["diff_vs_separate"]),
            flush=True,
        )
        print(f"  exact: {r['psnr_db']!r} {r['ssim']!r} {r['delta_e']!r}", flush=True)


if __name__ == "__main__":
    main()
