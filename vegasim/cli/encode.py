"""Encode a scenario's scene into a Vega stream (paper §5) and print its summary.

``vegasim encode SCENARIO`` plans GOVs, trains the colour codec, filters objects by
dynamicity and writes the stream (to the cache, or to ``--out``); the summary table (sizes,
compression against per-frame 3DGS, GOVs, dynamic share, encoder-only PSNR/SSIM) is printed
and kept in the stream's manifest. A second run with the same inputs encodes nothing.
``--out`` only replaces an empty folder or a stream (``--force`` included).
``--codec 3dgs`` writes the per-frame 3DGS baseline, ``--codec base|big|tiny`` one rung of
the ablation; ``--ablation`` encodes the whole ladder (Fig. 11) and writes its table.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

HELP = "encode a scene into a Vega stream (or the 3DGS baseline, or the ablation ladder)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario file or shipped scenario name")
    p.add_argument(
        "--out",
        metavar="STREAM",
        help="where to put the stream (default: the cache); "
        "with --ablation, a folder for the rungs' streams and the table",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="encode again even if cached, and replace the stream "
        "in --out (only ever a stream: a folder holding anything else is refused)",
    )
    p.add_argument(
        "--codec",
        default="vega",
        choices=["vega", "3dgs", "base", "big", "tiny"],
        help="vega, the per-frame 3DGS baseline, or one ablation rung",
    )
    p.add_argument(
        "--ablation",
        action="store_true",
        help="encode Base, +big hash, +tiny hash and Vega with Vega's GOVs; write a table",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. encoder.rd_lambda=2 (repeatable)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON instead of a table"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")


def run(args: argparse.Namespace) -> int:
    from ..scenario import load_scenario, parse_override

    overrides = dict(parse_override(s) for s in args.set)
    scenario = load_scenario(args.scenario, overrides)
    from ..preflight import announce, preflight

    announce(preflight(scenario, render=False))  # refuses what cannot fit; says so when it is long
    progress = not args.no_progress
    if args.ablation:
        from ..codec.ablation import run_ablation

        res = run_ablation(scenario, out=args.out, force=args.force, progress=progress)
        if args.json:
            sys.stdout.write(json.dumps(res.table, indent=1) + "\n")
        else:
            sys.stdout.write(res.markdown)
            sys.stdout.write(f"\ntable: {res.markdown_path}\n       {res.json_path}\n")
        return 0
    from ..codec.encoder import encode_scenario

    r = encode_scenario(
        scenario, codec=args.codec, out=args.out, force=args.force, progress=progress
    )
    if args.json:
        sys.stdout.write(
            json.dumps({"path": str(r.path), "cached": r.cached, **r.summary}, indent=1) + "\n"
        )
        return 0
    sys.stdout.write(
        format_summary(r.summary, r.manifest, path=str(r.path), cached=r.cached, timings=r.timings)
    )
    return 0


def _mb(b: float) -> str:
    return f"{b / 1e6:,.3f} MB"


def format_summary(
    s: dict[str, Any],
    m: Any,
    *,
    path: str,
    cached: bool | None = None,
    timings: list[dict[str, Any]] | None = None,
) -> str:
    """The summary table of ``vegasim encode`` and ``vegasim stream info``."""
    keys = s.get("key_frames", [])
    lengths = s.get("gov_lengths", [])
    rows = [
        ("stream", path + (" (cached: nothing encoded)" if cached else "")),
        (
            "codec",
            f"{m.codec} (colour: {m.colour}; quantisation: {m.settings.get('encoder', {}).get('quantize', '?')})",
        ),
        (
            "scene",
            f"{m.scene.get('name')}: {m.n_frames} frames, {len(m.objects)} objects, "
            f"{m.n_gaussians:,} Gaussians",
        ),
        (
            "size/frame",
            f"mean {_mb(s['bytes_per_frame_mean'])} | key {_mb(s['bytes_per_key_frame'])} | "
            f"residual {_mb(s['bytes_per_residual_frame'])}  (per-frame 3DGS "
            f"{_mb(s['bytes_3dgs_per_frame'])})",
        ),
        (
            "compression",
            f"{100 * s['compression_rate']:.2f} % against per-frame 3DGS "
            f"(59 float32 per Gaussian per frame)",
        ),
        (
            "colour share",
            f"{100 * s['colour_share_3dgs']:.2f} % of per-frame 3DGS; "
            f"{100 * s['colour_share']:.2f} % of this stream",
        ),
        ("GOVs", f"{len(keys)}: key frames {_short(keys)}; lengths {_short(lengths)}"),
        (
            "dynamic",
            f"{100 * s['dynamic_share']:.1f} % of objects (mean over GOVs; "
            f"{s.get('dynamicity_method')}, threshold {m.settings.get('encoder', {}).get('dyn_threshold')})"
            if s.get("dynamic_share") == s.get("dynamic_share")
            else "n/a",
        ),
        (
            "quality",
            f"PSNR mean {s['encoder_psnr_mean']:.2f} dB, min {s['encoder_psnr_min']:.2f} dB | "
            f"SSIM mean {s['encoder_ssim_mean']:.4f}, min {s['encoder_ssim_min']:.4f}",
        ),
        (
            "",
            f"(encoder only: every object decoded, {s.get('quality_cameras')} cameras, against "
            "the uncompressed frame)",
        ),
    ]
    kq = s.get("key_quality") or []
    if kq:
        # Each key frame against the first (the encoder says why one falls 0.5 dB short).
        def col(name: str) -> str:
            return _short([f"{k[name]:.2f}" for k in kq if k.get(name) is not None])

        rows.append(
            (
                "key frames",
                f"PSNR {col('image_psnr_db')} dB; colour fit {col('colour_psnr_db')} dB per Gaussian",
            )
        )
        rows += [
            ("", f"frame {k['frame']}: {k['short_db']:.2f} dB below the first; {k['reason']}")
            for k in kq
            if k.get("reason")
        ]
    if timings:
        import numpy as np

        k = [t["seconds"] for t in timings if t["kind"] == "key"]
        r = [t["seconds"] for t in timings if t["kind"] == "residual"]
        tot = sum(t["seconds"] for t in timings)
        rows.append(
            (
                "time",
                f"{tot:.1f} s encoding ({tot / max(1, len(timings)):.2f} s/frame; key "
                f"{np.mean(k) if k else 0:.1f} s, residual {np.mean(r) if r else 0:.2f} s "
                "mean), quality pass not included",
            )
        )
    width = max(len(a) for a, _ in rows)
    return "".join(f"{a:<{width}}  {b}\n" for a, b in rows)


def _short(xs: list, n: int = 12) -> str:
    if len(xs) <= n:
        return ", ".join(map(str, xs))
    return ", ".join(map(str, xs[:n])) + f", ... ({len(xs)} in all)"
