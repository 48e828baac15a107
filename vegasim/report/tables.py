"""The report's tables: the headline (shaped like the paper's Table 1) and the details.

A :class:`Table` is plain data (a header of column groups, a header row, body rows of
strings) that renders to Markdown and to HTML, so report.md and report.html show the same
numbers. Every number is a mean over replicates with its 95% interval where there are two
or more (``31.20 ± 0.41``).

Compression is against per-frame 3DGS (59 float32 per Gaussian per frame, the paper's count):
``1 − stream bytes per frame / (Gaussians × 236 B)``.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .runs import Group, cell_label, cells_of, policies_of
from .stats import Estimate, estimate, ratio_estimate

BYTES_3DGS_PER_GAUSSIAN = 59 * 4


@dataclass(frozen=True)
class Table:
    """``groups``: (label, span) column groups over ``header`` (may be empty)."""

    header: list[str]
    rows: list[list[str]]
    groups: list[tuple[str, int]] | None = None
    caption: str = ""

    def markdown(self) -> str:
        head = self.header
        if self.groups:  # Markdown has no column groups: prefix the group to each column name
            names: list[str] = []
            for label, span in self.groups:
                names += [
                    f"{label} {h}".strip() if label else h
                    for h in head[len(names) : len(names) + span]
                ]
            head = names
        lines = [
            "| " + " | ".join(head) + " |",
            "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|",
        ]
        lines += ["| " + " | ".join(r) + " |" for r in self.rows]
        return ("\n".join(lines) + "\n") + (f"\n{self.caption}\n" if self.caption else "")

    def html(self) -> str:
        e = html.escape
        out = ["<table>"]
        if self.caption:
            out.append(f"<caption>{e(self.caption)}</caption>")
        out.append("<thead>")
        if self.groups:
            out.append(
                "<tr>"
                + "".join(
                    f'<th colspan="{span}" class="grp">{e(label)}</th>'
                    for label, span in self.groups
                )
                + "</tr>"
            )
        out.append(
            "<tr>" + "".join(f"<th>{e(h)}</th>" for h in self.header) + "</tr></thead><tbody>"
        )
        for r in self.rows:
            out.append(
                "<tr>"
                + "".join(f"<td>{e(c)}</td>" if i else f"<th>{e(c)}</th>" for i, c in enumerate(r))
                + "</tr>"
            )
        out.append("</tbody></table>")
        return "\n".join(out)


def compression(g: Group) -> list[float | None]:
    """Compression rate against per-frame 3DGS of each distinct stream the replicates played
    (see the module docstring); one value per stream, so that replaying a stream on another
    device or seed does not fake a tight interval."""
    out: list[float | None] = []
    seen: set[Any] = set()
    for r in g.runs:
        h = r.summary.get("stream_hash")
        if h is not None and h in seen:
            continue
        seen.add(h)
        s = r.summary
        rate, n = s.get("stream_bitrate_mbps"), s.get("gaussians")
        if not rate or not n:
            out.append(None)
            continue
        per_frame = rate * 1e6 / 8 / r.fps_video
        out.append(1.0 - per_frame / (n * BYTES_3DGS_PER_GAUSSIAN))
    return out


def headline(groups: Sequence[Group]) -> Table:
    """The paper's Table 1 shape: one row per policy and device (like "Vega (S24)", "Vega
    (S25)"), columns compression, PSNR, SSIM, ΔE2000 (in place of LPIPS, which needs network
    weights) and one FPS column per device, filled in the row's own device."""
    cells = cells_of(groups)
    devices = list(dict.fromkeys(d for d, _ in cells))
    configs = {c for _, c in cells}
    header = [
        "policy (device)",
        "compression (%)",
        "PSNR (dB)",
        "displayed PSNR (dB)",
        "SSIM",
        "displayed SSIM",
        "ΔE2000",
    ] + [f"FPS {d}" for d in devices]
    rows = []
    for g in groups:
        label = (
            f"{g.policy} ({g.device})"
            if len(configs) == 1
            else f"{g.policy} ({g.device}, {g.config})"
        )
        row = [
            label,
            estimate(compression(g)).fmt(1, 100.0),
            estimate(g.values("psnr_mean")).fmt(2),
            estimate(g.values("psnr_display_mean")).fmt(2),
            estimate(g.values("ssim_mean")).fmt(4),
            estimate(g.values("ssim_display_mean")).fmt(4),
            estimate(g.values("delta_e2000_mean")).fmt(2),
        ]
        row += [estimate(g.values("fps")).fmt(1) if d == g.device else "–" for d in devices]
        rows.append(row)
    reps = max((len(g.runs) for g in groups), default=1)
    cap = (
        "Quality is measured against the uncompressed Gaussians rendered from the same viewpoint "
        "(the paper's Table 1 measured against captured photographs). Compression is against per-frame 3DGS. "
        "PSNR and SSIM score each rendered frame at its own start time and pose; displayed PSNR and SSIM "
        "score what is on the panel at each refresh (player.display_hz): the last finished frame, held "
        "through stalls, against the truth of that instant."
    )
    if reps > 1:
        cap += (
            f" Mean ± 95% interval (Student t) over {reps} replicates (seeds × viewpoint traces)."
        )
    return Table(header, rows, None, cap)


def details(groups: Sequence[Group]) -> Table:
    """One row per (policy, device, configuration): timing, work, energy and the split of
    quality loss between the encoder and the schedule."""
    cells = cells_of(groups)
    header = [
        "policy",
        "device",
        "runs",
        "FPS",
        "deadlines met (%)",
        "latency p50 (ms)",
        "latency p95 (ms)",
        "motion-to-photon p95 (ms)",
        "objects computed / frame",
        "energy (mJ/frame)",
        "PSNR (dB)",
        "all-computed PSNR (dB)",
        "scheduling loss (dB)",
        "stalls",
    ]
    rows = []
    for g in groups:
        e = lambda k, d=1, s=1.0, g=g: estimate(g.values(k)).fmt(d, s)  # noqa: E731
        rows.append(
            [
                g.policy,
                cell_label(g.cell, cells),
                str(len(g.runs)),
                e("fps"),
                e("deadline_met_ratio", 1, 100.0),
                e("latency_p50_ms"),
                e("latency_p95_ms"),
                e("motion_to_photon_p95_ms"),
                e("objects_computed_mean") + f" of {g.runs[0].summary.get('objects', '?')}",
                e("energy_per_frame_mj"),
                e("psnr_mean", 2),
                e("psnr_fresh_mean", 2),
                e("scheduling_loss_psnr_db", 2),
                e("stall_count", 1),
            ]
        )
    cap = (
        "All-computed PSNR: every visible object decoded fresh (the encoder's own loss), measured every "
        "output.fresh_every frames; scheduling loss: its mean gap to the shown image on those frames."
    )
    return Table(header, rows, None, cap)


def policy_gaps(groups: Sequence[Group], reference: str = "vega") -> list[str]:
    """Sentences like "vega − random on galaxy-s24: +0.62 ± 0.30 dB PSNR per frame
    (significant), −0.35 ± 0.10 dB displayed (significant)" (95% intervals over replicates
    paired by seed), and, where the cell has ``random`` and ``oracle``, the reference's share
    of the headroom between them: the differences a report's reader usually asks about."""
    out: list[str] = []
    if reference not in policies_of(groups):
        return out
    by = {(g.policy, g.cell): g for g in groups}
    cells = cells_of(groups)
    for cell in cells:
        ref = by.get((reference, cell))
        if ref is None:
            continue
        where = cell_label(cell, cells)
        for pol in policies_of(groups):
            other = by.get((pol, cell))
            if pol == reference or other is None:
                continue
            parts = [
                _gap(ref, other, key, what)
                for key, what in (
                    ("psnr_mean", "PSNR per frame"),
                    ("psnr_display_mean", "displayed"),
                )
            ]
            parts = [t for t in parts if t]
            if parts:
                out.append(f"{reference} − {pol} on {where}: " + ", ".join(parts))
        if (
            ("random", cell) in by
            and ("oracle", cell) in by
            and reference not in ("random", "oracle")
        ):
            shares = []
            for key, what in (("psnr_mean", "per frame"), ("psnr_display_mean", "displayed")):
                e = headroom_share(ref, by[("random", cell)], by[("oracle", cell)], key)
                if e.n:
                    shares.append(
                        f"{e.fmt(2) if e.mean is not None else 'n/a (oracle not above random)'} {what}"
                    )
            if shares:
                out.append(
                    f"{reference}'s share of the headroom on {where}, (policy − random) / "
                    f"(oracle − random) in PSNR: " + ", ".join(shares)
                )
    return out


def _gap(a: Group, b: Group, key: str, what: str) -> str:
    """``+0.62 ± 0.30 dB PSNR per frame (significant)``: the mean of ``a − b`` over replicates
    paired by seed, or '' where no pair has both values."""
    x, y = _by_seed(a, key), _by_seed(b, key)
    d = estimate([x[k] - y[k] for k in x if x[k] is not None and y.get(k) is not None])
    if d.mean is None:
        return ""
    sign = "+" if d.mean >= 0 else "−"
    ci = f" ± {d.half:.2f}" if d.half is not None else ""
    verdict = ""
    if d.half is not None:
        if d.half == 0.0 and d.mean == 0.0:
            verdict = " (identical in every replicate)"
        else:
            verdict = " (significant)" if abs(d.mean) > d.half else " (within noise)"
    return f"{sign}{abs(d.mean):.2f}{ci} dB {what}{verdict}"


def _by_seed(g: Group, key: str) -> dict[tuple[Any, int], Any]:
    """``summary[key]`` of a group's replicates keyed by (seed, n): the n-th run of that seed
    (seeds × viewpoint traces in the grid's order), so that two policies' replicates pair up."""
    seen: dict[Any, int] = {}
    out: dict[tuple[Any, int], Any] = {}
    for r, v in zip(g.runs, g.values(key), strict=True):
        s = r.summary.get("seed")
        seen[s] = seen.get(s, -1) + 1
        out[(s, seen[s])] = v
    return out


def headroom_share(policy: Group, random: Group, oracle: Group, key: str = "psnr_mean") -> Estimate:
    """A policy's share of the headroom, ``(policy − random) / (oracle − random)`` on ``key``
    (PSNR by default): the ratio of the paired replicates' mean gains, with its delta-method
    95% interval (:func:`~.stats.ratio_estimate`). 0 is random's image quality, 1 the
    oracle's; ``mean`` None when the oracle is on average no better than random."""
    p, r, o = _by_seed(policy, key), _by_seed(random, key), _by_seed(oracle, key)
    num, den = [], []
    for k, x in p.items():
        y, z = r.get(k), o.get(k)
        if x is not None and y is not None and z is not None:
            num.append(x - y)
            den.append(z - y)
    return ratio_estimate(num, den)


def objective(groups: Sequence[Group]) -> Table:
    """One row per (policy, device, configuration): PSNR beside Eq. 8's objective (Σ prio of
    the computed objects per shown frame) and, in cells that have both ``random`` and
    ``oracle``, the policy's share of the headroom between them."""
    cells = cells_of(groups)
    by = {(g.policy, g.cell): g for g in groups}
    has = {c for c in cells if ("random", c) in by and ("oracle", c) in by}
    header = ["policy", "device", "PSNR (dB)", "Σ prio / frame"]
    if has:
        header.append("share of headroom")
    rows = []
    for g in groups:
        row = [
            g.policy,
            cell_label(g.cell, cells),
            estimate(g.values("psnr_mean")).fmt(2),
            estimate(g.values("prio_sum_mean")).fmt(2),
        ]
        if has:
            share = "–"
            if g.cell in has and g.policy in ("random", "oracle"):
                share = "0 (the scale's zero)" if g.policy == "random" else "1 (the scale's top)"
            elif g.cell in has:
                e = headroom_share(g, by[("random", g.cell)], by[("oracle", g.cell)])
                share = e.fmt(2) if e.mean is not None else "n/a (oracle not above random)"
            row.append(share)
        rows.append(row)
    cap = (
        "Σ prio / frame: the total Eq. 8 priority of the objects computed per shown frame, the "
        "objective the paper's greedy (and optimal, exactly) maximises; it need not follow PSNR."
    )
    if has:
        cap += (
            " Share of headroom: (policy − random) / (oracle − random) on PSNR, the ratio of the "
            "mean paired gains (replicates paired by seed) with its 95% interval (delta method); "
            "0 is random's quality, 1 the oracle's (a greedy on the true image error under the "
            "same budgets: an upper reference, not a proven optimum). A policy that ignores the "
            "budgets or sets its own (all, critical) can exceed 1."
        )
    return Table(header, rows, None, cap)
