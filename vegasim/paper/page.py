"""``DIR/paper.md``: every table as markdown, vegasim's number, the paper's, the difference and
the note side by side, under a header saying how the numbers were made (the command, the
date, the machine, what ``--quick`` reduced, the wall and CPU time)."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping, Sequence
from typing import Any

from .protocol import Settings

DIGITS = {
    "compression_pct": 2,
    "psnr_db": 2,
    "ssim": 3,
    "delta_e2000": 2,
    "mb_per_frame": 4,
    "size_change_pct": 1,
    "psnr_vs_base_db": 2,
    "gap_db": 2,
    "latency_ms": 3,
    "rank": 0,
    "ratio_20k_5k": 2,
}

PAPER_METRIC = {"delta_e2000": "ssim"}
"""The paper's column beside ΔE2000 is LPIPS, printed with three decimals like SSIM."""

TITLES = {
    "table1": (
        "Table 1: quantitative results (Vega rows)",
        "Vega (Base) is the `all` policy (every object computed every frame), Vega (S24/S25) "
        "the `vega` policy on that phone; CPU+GPU+NPU, 30 FPS target, the test camera. The "
        "paper prints LPIPS where vegasim measures ΔE2000.",
    ),
    "table2": (
        "Table 2: PSNR for each processor configuration",
        "The `vega` policy; `fps_min` is the lowest frame rate over the seeds (the paper: over "
        "30 FPS in every configuration).",
    ),
    "fig11": (
        "Fig. 11: encoder ablation",
        "The `all` policy on the S24 playing each rung (Base: explicit SH; +big hash; +tiny "
        "hash; Vega: +dynamicity filtering); PSNR from the test camera. The paper plots sizes "
        "and PSNRs and prints the changes: size against the previous rung, PSNR against Base.",
    ),
    "fig12": (
        "Fig. 12: Vega vs Random at 30 FPS",
        "The gap is the mean over pairs of runs with the same seed (one stream), with its 95% "
        "interval.",
    ),
    "fig17": (
        "Fig. 17: per-task latency of one object",
        "From the device profiles' latency models (MLP on the NPU, the others on the GPU); "
        "render is the object's share of the frame's raster. The paper gives only the order "
        "(rank 1: the slowest) and that latency is proportional to the Gaussians (20K/5K = 4).",
    ),
}


def fmt(v: Any, metric: str = "", signed: bool = False) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return ""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        d = DIGITS.get(metric, 2)
        return f"{v:+.{d}f}" if signed else f"{v:.{d}f}"
    return str(v)


def _key(v: Any) -> str:
    """A key cell: a count as an integer (5000, not 5000.00), anything else as it is."""
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return "" if v is None else str(v)


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a markdown table: their key columns, then vegasim (± interval), paper,
    difference and note."""
    if not rows:
        return "(no rows)\n"
    keys = [
        k
        for k in rows[0]
        if k not in ("metric", "vegasim", "ci95", "n", "paper", "difference", "note")
    ]
    head = keys + ["metric", "vegasim", "paper", "difference", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(keys) + "---|---:|---:|---:|---|"]
    for r in rows:
        m = r["metric"]
        v = fmt(r["vegasim"], m)
        if v and r.get("ci95") is not None:
            v += f" ± {fmt(r['ci95'], m)}"
        cells = [_key(r[k]) for k in keys] + [
            m,
            v or "n/a",
            fmt(r["paper"], PAPER_METRIC.get(m, m)) or "–",
            fmt(r["difference"], m, signed=True),
            str(r["note"] or ""),
        ]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def header(settings: Settings, timing: Mapping[str, Any], command: str) -> str:
    from ..machine import machine_line

    when = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        f"# vegasim paper ({settings.name})",
        "",
        "The Vega paper's experiments on vegasim's sweep engine, each number beside the "
        "paper's. vegasim measures quality against the uncompressed Gaussians, not "
        "photographs, on synthetic stand-ins of the paper's videos (kitchen for "
        "flame_steak, court for basketball), played from a fixed held-out test camera; "
        "frame times are simulated on calibrated latency models.",
        "",
        f"- command: `{command or 'vegasim paper'}`",
        f"- date: {when}",
        f"- {machine_line()}",
        f"- {timing.get('runs', 0)} run(s) now, {timing.get('reused', 0)} reused, "
        f"{timing.get('failed', 0)} failed; {timing.get('streams', 0)} stream task(s); "
        f"{timing.get('workers', 1)} worker(s)",
        f"- wall {timing.get('wall_s', 0):.0f} s, CPU {timing.get('cpu_s', 0):.0f} s "
        f"({timing.get('cpu_scope', 'this process and its workers')}); load average {timing.get('load_before', 0):.1f} at the "
        f"start, {timing.get('load_after', 0):.1f} at the end",
        f"- run seeds per cell: {settings.seeds}",
    ]
    if timing.get("set"):
        given = ", ".join(f"{k}={v}" for k, v in timing["set"].items())
        lines.append(f"- on every run, on top of the settings below (--set): {given}")
    if settings.reduced:
        lines += ["", "Reduced (`--quick`):", ""] + [f"- {r}" for r in settings.reduced]
    return "\n".join(lines) + "\n"


def page(
    tables: Mapping[str, Sequence[Mapping[str, Any]]],
    settings: Settings,
    timing: Mapping[str, Any],
    command: str = "",
) -> str:
    parts = [header(settings, timing, command)]
    for name, rows in tables.items():
        title, text = TITLES[name]
        parts.append(f"\n## {title}\n\n{text}\n\n{markdown_table(rows)}")
        if name in ("fig11", "fig12", "fig17"):
            parts.append(f"\n![{title}](figures/{name}.png)\n")
    return "".join(parts)
