"""What the NPU's int8 colour MLP costs against fp32, per preset (docs/benchmarks/colour.md).

For each scenario, frame 0's key colour is trained as the encoder trains it (the scenario's
encoder settings, the rig's camera centres as training directions, the scene box grown by 2 %)
and every Gaussian is decoded along the direction from the first quality camera. Printed:
colour PSNR of int8 against fp32 and of both against the Gaussians' own SH colours, for the
int8 graph onnxruntime runs (7-bit weights) and, from the exact integer reference, for
full-range 8-bit weights (what an NPU with all weight bits would give); and how far
onnxruntime's int8 output lies from the reference (largest difference in output steps, share
of outputs off, and whether within :func:`vegasim.codec.onnx_mlp.reference_tolerance`).

    python benchmarks/int8_colour.py                          # quickstart, court, kitchen
    python benchmarks/int8_colour.py kitchen --set scene.scale=0.5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vegasim.machine import machine_line


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR of colours clipped to [0, 1] (inf when equal)."""
    mse = float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2))
    return float("inf") if mse == 0 else float(-10 * np.log10(mse))


def measure(name: str, overrides: dict, threads: int | None) -> dict:
    import torch

    from vegasim.codec import colour_kernels as ck
    from vegasim.codec import mlp as mlpmod
    from vegasim.codec import onnx_mlp
    from vegasim.codec.colour import ColourSpec, padded_aabb, train_key
    from vegasim.codec.decode import ColourDecoder
    from vegasim.codec.encoder import build_rig
    from vegasim.scenario import load_scenario
    from vegasim.scene import build_scene

    sc = load_scenario(name, overrides)
    scene = build_scene(sc)
    g = scene.frame(0)
    rig = build_rig(scene, sc)
    cfg = sc.encoder
    spec = ColourSpec.from_config(cfg)
    lo, hi = scene.bounds()
    t0 = time.perf_counter()
    key = train_key(
        spec, g.means, g.sh, aabb=padded_aabb(np.stack([lo, hi])), iters=cfg.key_iters,
        lr=cfg.lr, batch=cfg.batch, seed=sc.seed, view_origins=rig.origins, threads=threads,
    )  # fmt: skip
    train_s = time.perf_counter() - t0
    cam = np.asarray(rig.quality[0].position, np.float32)
    dirs = g.means - cam
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    fp32 = ColourDecoder(spec, key, "fp32", threads=threads).colours(g.means, dirs)
    dec = ColourDecoder(spec, key, "int8", threads=threads)
    emb = dec.embed(g.means)
    int8 = dec.mlp(emb, dirs)
    dsh = np.empty((len(dirs), 16), np.float32)
    ck.sh_basis(dirs, dsh)
    q7 = onnx_mlp.quantise(spec.mlp, key.mlp, key.act_range)
    ref7 = onnx_mlp.int8_reference(q7, emb, dsh)
    q8 = onnx_mlp.quantise(spec.mlp, key.mlp, key.act_range, weight_qmax=127)
    ref8 = onnx_mlp.int8_reference(q8, emb, dsh)
    basis = mlpmod.sh_basis_torch(torch.from_numpy(dirs))
    coef = torch.from_numpy(np.array(g.sh, np.float32))  # a writable copy
    target = mlpmod.sh_colour_torch(coef, basis).numpy()
    return {
        "preset": name, "gaussians": g.n, "key_iters": cfg.key_iters,
        "big_log2_table": cfg.big_log2_table, "train_s": round(train_s, 1),
        "key_psnr_db": key.stats.psnr_db if key.stats else None,
        "int8_vs_fp32_db": psnr(int8, fp32), "int8_max_abs": float(np.abs(int8 - fp32).max()),
        "int8_8bit_vs_fp32_db": psnr(ref8, fp32),
        "int8_8bit_max_abs": float(np.abs(ref8 - fp32).max()),
        "fp32_vs_sh_db": psnr(fp32, target), "int8_vs_sh_db": psnr(int8, target),
        "int8_8bit_vs_sh_db": psnr(ref8, target),
        "ort_vs_reference_steps": float(np.abs(int8 - ref7).max() / q7.out_step),
        "ort_vs_reference_frac_off": float(np.mean(np.abs(int8 - ref7) > q7.out_step / 2)),
        "ort_within_reference_tolerance": bool(
            np.abs(int8 - ref7).max() <= onnx_mlp.reference_tolerance(q7) * (1 + 1e-6)
        ),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("scenarios", nargs="*", default=["quickstart", "court", "kitchen"])
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override for every scenario (e.g. scene.scale=0.5)",
    )
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    print(machine_line(), flush=True)
    from vegasim.scenario import parse_override

    overrides = dict(parse_override(s) for s in args.set)
    rows = []
    for name in args.scenarios:
        r = measure(name, overrides, args.threads)
        print(r, flush=True)
        rows.append(r)
    print(
        "| preset | Gaussians | int8 vs fp32 (7-bit w) | max abs | 8-bit w | max abs | "
        "fp32 vs SH | int8 vs SH (7-bit) | (8-bit) | ORT vs ref |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['preset']} | {r['gaussians']:,} | {r['int8_vs_fp32_db']:.2f} dB | "
            f"{r['int8_max_abs']:.3f} | {r['int8_8bit_vs_fp32_db']:.2f} dB | "
            f"{r['int8_8bit_max_abs']:.3f} | {r['fp32_vs_sh_db']:.2f} dB | "
            f"{r['int8_vs_sh_db']:.2f} dB | {r['int8_8bit_vs_sh_db']:.2f} dB | "
            f"{r['ort_vs_reference_steps']:.0f} steps |"
        )


if __name__ == "__main__":
    main()
