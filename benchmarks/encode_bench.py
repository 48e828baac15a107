"""Encoder benchmark: time, peak memory, size and quality of ``vegasim encode`` on presets.

Each configuration runs ``vegasim encode`` in a fresh subprocess (``--force``, no progress
bars), so that its peak resident memory can be read with ``wait4`` and nothing is shared
with an earlier run; the figures come from the stream's manifest and ``timings.json``.
Prints one JSON line per run and a table; ``--repeats`` takes the median of the timings.

    python benchmarks/encode_bench.py court kitchen
    python benchmarks/encode_bench.py court --set encoder.dyn_threshold=0.1 --set scene.frames=60
    python benchmarks/encode_bench.py --replan STREAM --lambdas 0.01,0.1,1   # GOV lengths per λ
    python benchmarks/encode_bench.py --quant-sizes STREAM                   # none/fp16/int16 sizes

``--replan`` re-runs the GOV planner on the per-frame costs a stream recorded (rate and
distortion of each frame as encoded) for other values of λ: residual costs are taken as a
function of the distance to the key frame, as measured in the stream's first GOV, so the
figures are an estimate of the GOV lengths each λ gives, without encoding again.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from vegasim.machine import machine_line


def run_once(preset: str, sets: list[str], codec: str) -> dict:
    out = Path(tempfile.mkdtemp(prefix="encbench-")) / "s.vega"
    cmd = [
        sys.executable,
        "-m",
        "vegasim",
        "encode",
        preset,  # the preset's shipped scenario
        "--out",
        str(out),
        "--force",
        "--no-progress",
        "--json",
        "--codec",
        codec,
    ]
    for s in sets:
        cmd += ["--set", s]
    # Output to files, not pipes: a child whose output outgrows the pipe buffer would block
    # on its last write while we wait for it to end.
    with tempfile.TemporaryFile("w+") as fo, tempfile.TemporaryFile("w+") as fe:
        proc = subprocess.Popen(cmd, stdout=fo, stderr=fe, text=True)
        _, status, ru = os.wait4(proc.pid, 0)
        fo.seek(0), fe.seek(0)
        stdout, stderr = fo.read(), fe.read()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"encode failed: {' '.join(cmd)}\n{stderr[-2000:]}")
    s = json.loads(stdout)
    t = json.loads((out / "timings.json").read_text())
    frames = t["frames"]
    key = [f["seconds"] for f in frames if f["kind"] == "key"]
    res = [f["seconds"] for f in frames if f["kind"] == "residual"]
    enc = sum(f["seconds"] for f in frames)
    return {
        "preset": preset,
        "codec": codec,
        "set": sets,
        "frames": s["frames"],
        "gaussians": s["gaussians"],
        "total_s": t["total_s"],
        "encode_s": round(enc, 1),
        "s_per_frame": round(t["total_s"] / s["frames"], 2),
        "s_per_frame_encode": round(enc / s["frames"], 2),
        "key_s_mean": round(statistics.mean(key), 1) if key else None,
        "residual_s_mean": round(statistics.mean(res), 2) if res else None,
        "dyn_s_total": round(sum(f.get("dyn_s", 0) for f in frames), 1),
        "cpu_s_per_frame": round(sum(f.get("cpu_s", 0) for f in frames) / s["frames"], 2),
        "cpu_key_s_mean": round(
            statistics.mean([f["cpu_s"] for f in frames if f["kind"] == "key"]), 1
        )
        if key
        else None,
        "cpu_residual_s_mean": round(
            statistics.mean([f["cpu_s"] for f in frames if f["kind"] == "residual"]), 2
        )
        if res
        else None,
        "user_sys_s": round(ru.ru_utime + ru.ru_stime, 1),
        "peak_rss_mb": round(ru.ru_maxrss / 1024, 0),
        "mb_per_frame": round(s["bytes_per_frame_mean"] / 1e6, 3),
        "mb_key": round(s["bytes_per_key_frame"] / 1e6, 3),
        "mb_residual": round(s["bytes_per_residual_frame"] / 1e6, 3),
        "compression_rate": round(s["compression_rate"], 4),
        "psnr_mean": round(s["encoder_psnr_mean"], 2),
        "psnr_min": round(s["encoder_psnr_min"], 2),
        "ssim_mean": round(s["encoder_ssim_mean"], 4),
        "key_frames": s["key_frames"],
        "gov_lengths": s["gov_lengths"],
        "dynamic_share": s["dynamic_share"],
        "dynamicity_report": s["dynamicity_report"],
        "bytes_by_part": s["bytes_by_part"],
        "stream": str(out),
    }


def replan(stream: Path, lambdas: list[float], window: int, max_len: int) -> None:
    from vegasim.codec.container import StreamReader
    from vegasim.codec.gov import FrameCost, plan_rd

    m = StreamReader(stream).manifest
    t = json.loads((stream / "timings.json").read_text())["frames"]
    cost = {f["frame"]: (f["rate_bytes"], f["distortion_sse"]) for f in t}
    g0 = m.govs[0]
    key = cost[g0.key_frame]
    by_dist = {f - g0.key_frame: cost[f] for f in g0.residual_frames}
    far = max(by_dist) if by_dist else 1

    class Replay:
        def key(self, i):
            return FrameCost(*key)

        def residual(self, i, k):
            return FrameCost(*by_dist.get(i - k, by_dist.get(far, key)))

    for lam in lambdas:
        p = plan_rd(m.n_frames, Replay(), lam=lam, window=window, max_len=max_len)
        print(
            json.dumps(
                {"lambda": lam, "gov_lengths": list(p.lengths), "key_frames": list(p.key_frames)}
            )
        )


def quant_sizes(stream: Path) -> None:
    """Mean bytes per frame of ``stream`` had its residual geometry been stored as float32,
    float16 or int16 (the same tensors: sizes recomputed from their shapes; chunk headers as
    in the stream), and the compression rate each gives."""
    from safetensors import safe_open

    from vegasim.codec.container import StreamReader

    r = StreamReader(stream)
    m = r.manifest
    header = sum(g.nbytes for g in m.govs) - sum(f.nbytes for f in m.frames)
    other = 0  # everything but residual geometry
    geom_elems = 0  # residual geometry values
    ranges = 0  # int16 .range companions (2 x D float32 each)
    for g in m.govs:
        with safe_open(str(r.chunk_path(g.index)), "numpy") as f:
            for name in f.keys():
                sl = f.get_slice(name)
                shape = sl.get_shape()
                n = 1
                for d in shape:
                    n *= d
                bits = name.split("/")
                if bits[0] == "geom" and int(bits[1]) != g.key_frame:
                    if name.endswith(".range"):
                        continue
                    geom_elems += n
                    ranges += 2 * (shape[1] if len(shape) > 1 else 1) * 4
                else:
                    itemsize = {"F32": 4, "F16": 2, "I16": 2, "U8": 1}[sl.get_dtype()]
                    other += n * itemsize
    ref = m.n_gaussians * 59 * 4
    for mode, per, extra in (("none", 4, 0), ("fp16", 2, 0), ("int16", 2, ranges)):
        total = header + other + geom_elems * per + extra
        mean = total / m.n_frames
        print(
            json.dumps(
                {
                    "quantize": mode,
                    "mb_per_frame": round(mean / 1e6, 3),
                    "residual_geometry_mb_per_frame": round(
                        (geom_elems * per + extra) / 1e6 / m.n_frames, 3
                    ),
                    "compression_rate": round(1 - mean / ref, 4),
                }
            )
        )


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("presets", nargs="*", default=["court"])
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--codec", default="vega")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--replan", type=Path)
    ap.add_argument("--quant-sizes", type=Path, help="sizes of STREAM under each quantisation")
    ap.add_argument("--lambdas", default="0.003,0.03,0.1,0.3,1,3")
    ap.add_argument("--window", type=int, default=5)
    ap.add_argument("--max-len", type=int, default=30)
    a = ap.parse_args()
    print(machine_line(), flush=True)
    if a.quant_sizes:
        quant_sizes(a.quant_sizes)
        return
    if a.replan:
        replan(a.replan, [float(x) for x in a.lambdas.split(",")], a.window, a.max_len)
        return
    for preset in a.presets:
        runs = [run_once(preset, a.set, a.codec) for _ in range(a.repeats)]
        r = runs[-1]
        for k in (
            "total_s",
            "s_per_frame",
            "s_per_frame_encode",
            "key_s_mean",
            "residual_s_mean",
            "peak_rss_mb",
        ):
            vals = [x[k] for x in runs if x[k] is not None]
            r[k] = statistics.median(vals) if vals else None
        r["repeats"] = a.repeats
        print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()
