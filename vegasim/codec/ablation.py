"""The ablation ladder of the paper's Fig. 11 (§8.2): what each encoding technique buys.

Rungs, each a stream the player can play (all with Vega's GOVs, so that they differ only in
how frames are coded; :mod:`vegasim.codec.framecoder` has the table of what each stores):

- ``base``: explicit SH in every frame, GOV geometry (changed attributes of every object);
- ``big``: a big hash (+ MLP) on every frame instead of SH;
- ``tiny``: the key frame's big hash, a tiny hash on residual frames;
- ``vega``: + dynamicity filtering (only dynamic objects' attributes in residual frames).

The per-frame 3DGS baseline (``3dgs``) is added as the reference row. Quality is measured
against the uncompressed Gaussians, so explicit SH (``base``, ``3dgs``) is lossless here: the
paper's Base lost quality because it trained SH from photographs.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import outdir
from ..cache import cache_dir

RUNGS = (
    ("3dgs", "per-frame 3DGS (reference)"),
    ("base", "Base (explicit SH)"),
    ("big", "+big hash"),
    ("tiny", "+tiny hash"),
    ("vega", "+dynamicity filtering (Vega)"),
)


@dataclass(frozen=True)
class AblationResult:
    """The ladder's table (one row per rung) and where it was written."""

    table: list[dict[str, Any]]
    markdown: str
    markdown_path: Path
    json_path: Path
    streams: dict[str, Path]


def run_ablation(
    scenario: Any, *, out: str | Path | None = None, force: bool = False, progress: bool = True
) -> AblationResult:
    """Encode every rung (cached like any stream) and write the table (markdown + JSON) to
    ``out`` (with copies of the streams in ``out/<codec>``) or to the cache."""
    from .encoder import encode_scenario

    if out is not None:
        outdir.check(out, outdir.ABLATION)  # refused before anything is encoded
    results = {}
    vega = encode_scenario(scenario, codec="vega", force=force, progress=progress)
    for codec, _ in RUNGS:
        if codec == "vega":
            results[codec] = vega
            continue
        results[codec] = encode_scenario(scenario, codec=codec, force=force, progress=progress)
    if out is not None:
        folder = outdir.prepare(out, outdir.ABLATION)
        streams = {}
        for codec, _r in results.items():
            streams[codec] = encode_scenario(
                scenario, codec=codec, out=folder / codec, progress=False
            ).path
    else:
        blob = json.dumps({c: r.summary["cache_key"] for c, r in results.items()}, sort_keys=True)
        folder = (
            cache_dir("streams")
            / f"ablation-{vega.manifest.scene['name']}-{hashlib.sha256(blob.encode()).hexdigest()[:12]}"
        )
        folder.mkdir(parents=True, exist_ok=True)
        streams = {c: r.path for c, r in results.items()}
    table = _table(results)
    md = _markdown(table, vega.manifest)
    mdp, jp = folder / "ablation.md", folder / "ablation.json"
    outdir.write_file(mdp, md, what="ablation table")
    outdir.write_file(
        jp,
        json.dumps({"rows": table, "streams": {c: str(p) for c, p in streams.items()}}, indent=1)
        + "\n",
        what="ablation table",
    )
    return AblationResult(table, md, mdp, jp, streams)


def _table(results: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    prev = None
    base = results["base"].summary
    for codec, label in RUNGS:
        s = results[codec].summary
        row = {
            "rung": label,
            "codec": codec,
            "bytes_per_frame": s["bytes_per_frame_mean"],
            "bytes_per_key_frame": s["bytes_per_key_frame"],
            "bytes_per_residual_frame": s["bytes_per_residual_frame"],
            "compression_rate": s["compression_rate"],
            "psnr_mean_db": s["encoder_psnr_mean"],
            "psnr_min_db": s["encoder_psnr_min"],
            "ssim_mean": s["encoder_ssim_mean"],
            "size_change_vs_previous": None
            if prev is None or codec == "base"
            else s["bytes_per_frame_mean"] / prev - 1,
            "psnr_vs_base_db": s["encoder_psnr_mean"] - base["encoder_psnr_mean"],
        }
        rows.append(row)
        if codec != "3dgs":
            prev = s["bytes_per_frame_mean"]
    return rows


def _markdown(rows: list[dict[str, Any]], m: Any) -> str:
    head = (
        f"Ablation ladder (paper Fig. 11) on `{m.scene['name']}`: {m.n_frames} frames, "
        f"{len(m.objects)} objects, {m.n_gaussians:,} Gaussians; every rung with Vega's GOVs "
        f"(key frames {', '.join(str(g.key_frame) for g in m.govs)}). PSNR/SSIM: encoder only, "
        "against the uncompressed Gaussians.\n\n"
    )
    lines = [
        "| rung | MB/frame | key MB | residual MB | compression | size vs prev. | PSNR mean (min) dB | SSIM | dB vs Base |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ch = (
            ""
            if r["size_change_vs_previous"] is None
            else f"{100 * r['size_change_vs_previous']:+.1f} %"
        )
        lines.append(
            f"| {r['rung']} | {r['bytes_per_frame'] / 1e6:.3f} | {r['bytes_per_key_frame'] / 1e6:.3f} | "
            f"{r['bytes_per_residual_frame'] / 1e6:.3f} | {100 * r['compression_rate']:.2f} % | {ch} | "
            f"{r['psnr_mean_db']:.2f} ({r['psnr_min_db']:.2f}) | {r['ssim_mean']:.4f} | {r['psnr_vs_base_db']:+.2f} |"
        )
    return head + "\n".join(lines) + "\n"
