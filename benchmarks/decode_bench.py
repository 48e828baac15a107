"""Colour codec benchmark: decode (numba hash + onnxruntime MLP) and training, on the
``court`` preset's first frame (about 250K Gaussians) at the paper's table sizes.

    python benchmarks/decode_bench.py                 # decode timings, fp32 and int8
    python benchmarks/decode_bench.py --train         # key + residual training time and PSNR
    python benchmarks/decode_bench.py --threads 1     # single-threaded

Timings are medians over ``--repeats`` runs (the machine is shared and noisy). The decode
part trains a key first (``--key-iters``, default the config's 400) so that the int8
calibration and the int8-vs-fp32 PSNR come from a real network. Figures go to
docs/benchmarks/colour.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from vegasim.machine import machine_line


class Timing:
    """Median wall and CPU (process, all threads) milliseconds of repeated calls."""

    def __init__(self, fn, repeats: int) -> None:
        fn()  # warm-up (numba load, onnxruntime first run)
        wall, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        self.wall = statistics.median(wall) * 1e3
        self.cpu = statistics.median(cpu) * 1e3

    def __str__(self) -> str:
        return f"{self.wall:.1f} ms (cpu {self.cpu:.1f})"


def court_frame(scale: float, frame: int = 0):
    from vegasim.scene.synth import build_preset

    scene = build_preset("court", seed=0, scale=scale, frames=0)
    return scene, scene.frame(frame)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2))
    return float("inf") if mse == 0 else -10 * np.log10(mse)


def bench_decode(args, spec, g) -> None:
    import numba

    from vegasim.codec.colour import padded_aabb, train_key, train_residual
    from vegasim.codec.decode import ColourDecoder

    pos, sh = g.means, g.sh
    t0 = time.perf_counter()
    key = train_key(
        spec, pos, sh, aabb=padded_aabb(pos), iters=args.key_iters, lr=args.lr,
        batch=args.batch, seed=0, threads=args.threads,
    )  # fmt: skip
    res = train_residual(
        spec, key, pos, sh, iters=5, lr=args.lr, batch=args.batch, seed=0, threads=args.threads
    )
    print(
        f"trained key ({args.key_iters} iters) in {time.perf_counter() - t0:.1f} s, "
        f"colour PSNR {key.stats.psnr_db:.2f} dB"
    )
    numba.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    cam = np.array([0.0, 1.7, 9.0], np.float32)
    dirs = pos - cam
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    n = len(pos)
    for kind in ("fp32", "int8"):
        t0 = time.perf_counter()
        dec = ColourDecoder(spec, key, mlp=kind, threads=args.threads)
        build_ms = (time.perf_counter() - t0) * 1e3
        emb = dec.embed(pos)
        t_hash = Timing(lambda: dec.embed(pos), args.repeats)
        t_hash_res = Timing(lambda: dec.embed(pos, res), args.repeats)
        t_mlp = Timing(lambda: dec.mlp(emb, dirs), args.repeats)
        print(
            f"[{kind}] N={n}: decoder build {build_ms:.0f} ms; hash {t_hash}; "
            f"hash big+tiny {t_hash_res}; mlp {t_mlp}; "
            f"hash+mlp {t_hash.wall + t_mlp.wall:.1f} ms (cpu {t_hash.cpu + t_mlp.cpu:.1f})"
        )
    f32 = ColourDecoder(spec, key, "fp32").colours(pos, dirs)
    i8 = ColourDecoder(spec, key, "int8").colours(pos, dirs)
    sel = rng.choice(n, min(n, 50000), replace=False)
    import torch

    from vegasim.codec import mlp as mlpmod
    from vegasim.codec.colour import predict

    basis = mlpmod.sh_basis_torch(torch.from_numpy(dirs[sel]))
    target = mlpmod.sh_colour_torch(torch.from_numpy(np.ascontiguousarray(sh[sel])), basis).numpy()
    ref = predict(spec, key, pos[sel], dirs[sel], backend="torch")
    print(f"decoder fp32 vs torch max |diff| {np.abs(f32[sel] - ref).max():.2e}")
    print(f"int8 vs fp32: PSNR {psnr(i8, f32):.2f} dB, max |diff| {np.abs(i8 - f32).max():.4f}")
    print(
        f"vs SH target (one view, 50K Gaussians): fp32 {psnr(f32[sel], target):.2f} dB, "
        f"int8 {psnr(i8[sel], target):.2f} dB"
    )


def bench_train(args, spec, scene, g) -> None:
    from vegasim.codec.colour import colour_psnr, padded_aabb, train_key, train_residual

    pos, sh = g.means, g.sh
    rig = [c.position for c in scene.rig(64, 36)] if args.rig else None
    # a residual target with changed colour: one object recoloured, the rest 5% darker
    changed = sh.copy()
    ids = g.object_ids
    obj = np.unique(ids)[len(np.unique(ids)) // 2]
    changed[ids == obj, 0, 0] += 0.3 / 0.28209479
    changed[:, 0] *= 0.95
    keys = []
    for rep in range(args.train_repeats):
        t0 = time.perf_counter()
        key = train_key(
            spec, pos, sh, aabb=padded_aabb(pos), iters=args.key_iters, lr=args.lr,
            batch=args.batch, seed=rep, threads=args.threads, view_origins=rig,
        )  # fmt: skip
        keys.append((time.perf_counter() - t0, key))
    for sec, key in keys:
        st = key.stats
        print(
            f"key: {st.iters} iters x {st.gaussians_per_step} Gaussians in {st.seconds:.1f} s "
            f"(cpu {st.cpu_seconds:.1f} s; call {sec:.1f} s), "
            f"loss {st.loss_first:.4f} -> {st.loss_last:.5f}, "
            f"colour PSNR {st.psnr_db:.2f} dB"
        )
    key = keys[0][1]
    before = colour_psnr(spec, key, pos, changed)
    for name, target in (("changed colour", changed), ("unchanged colour", sh)):
        times = []
        for rep in range(args.train_repeats):
            t0 = time.perf_counter()
            res = train_residual(
                spec, key, pos, target, iters=args.res_iters, lr=args.lr, batch=args.batch,
                seed=rep, threads=args.threads, view_origins=rig,
            )  # fmt: skip
            times.append((time.perf_counter() - t0, res.stats.seconds, res.stats.cpu_seconds))
        call = statistics.median(t for t, _, _ in times)
        loop = statistics.median(s for _, s, _ in times)
        cpu = statistics.median(c for _, _, c in times)
        ref = before if target is changed else key.stats.psnr_db
        print(
            f"residual ({name}): {args.res_iters} iters in {loop:.2f} s (cpu {cpu:.2f} s; "
            f"call {call:.2f} s), "
            f"PSNR key alone {ref:.2f} dB -> key+tiny {res.stats.psnr_db:.2f} dB"
        )


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--train", action="store_true", help="benchmark training instead of decode")
    ap.add_argument("--threads", type=int, default=len(os.sched_getaffinity(0)))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--train-repeats", type=int, default=1)
    ap.add_argument("--scale", type=float, default=1.0, help="court preset scale")
    ap.add_argument("--key-iters", type=int, default=None)
    ap.add_argument("--res-iters", type=int, default=None)
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--lr", type=float, default=None)
    ap.add_argument("--rig", action="store_true", help="bias directions to the preset's rig")
    args = ap.parse_args()
    print(machine_line(), flush=True)

    import torch

    from vegasim.codec.colour import ColourSpec
    from vegasim.scenario_tables import EncoderConfig

    cfg = EncoderConfig()
    args.key_iters = args.key_iters or cfg.key_iters
    args.res_iters = args.res_iters or cfg.residual_iters
    args.batch = args.batch or cfg.batch
    args.lr = args.lr or cfg.lr
    torch.set_num_threads(args.threads)
    spec = ColourSpec.from_config(cfg)
    scene, g = court_frame(args.scale)
    print(
        f"court frame 0: {g.n} Gaussians, SH degree {g.sh_degree}; threads {args.threads}; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    if args.train:
        bench_train(args, spec, scene, g)
    else:
        bench_decode(args, spec, g)


if __name__ == "__main__":
    main()
