"""The report's summary and per-frame figures (matplotlib, Agg).

Every function takes the run groups (:class:`~.runs.Group`: the replicates of one policy on
one device and configuration) and returns a matplotlib Figure. Colours come from
:mod:`.style`; bars carry 95% Student-t intervals over replicates and per-frame lines a
shaded band, wherever there are two or more replicates (:mod:`.stats`).

Per-frame series are put on a common axis of *video time* (``video_frame / fps``): a slow
policy skips video frames, and each replicate shows different ones, so every replicate's
series is interpolated linearly onto the video frames between its first and last shown
frame before the band is taken.

Intervals stay inside their metric's range (:func:`~.stats.space_of`): per-frame SSIM,
ΔE and latency bands are computed in a log space and mapped back, bars of shares and frame
rates are clipped to their range. Figures are checked with 2 and with 8 policies (the
built-ins and the oracle): titles wrap to the figure's width, legends take as many columns as
fit, crowded bar labels turn upright.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .runs import Group, Run, cell_label, cells_of, policies_of
from .stats import band_in, estimate_in, space_of
from .style import (
    PROCESSOR_COLOURS,
    STATE_COLOURS,
    STATE_LABELS,
    STATE_ORDER,
    policy_colour,
    setup_matplotlib,
)


def _grid(
    n_cells: int, rows: int = 1, width: float = 5.2, height: float = 3.2, sharey: bool | str = "row"
):
    plt = setup_matplotlib()
    fig, axes = plt.subplots(
        rows,
        n_cells,
        figsize=(max(6.0, width * n_cells), height * rows),
        squeeze=False,
        sharey=sharey,
    )
    return fig, axes


def _legend_below(fig: Any, handles: list, labels: list, ncol: int | None = None) -> None:
    """One legend for the whole figure, under the plots (never over the data), in as many
    columns as fit the figure's width (a legend wider than the figure is cut at both ends)."""
    if ncol is None:
        width_in = float(fig.get_size_inches()[0])
        # An entry is its handle (about 0.55 in with padding) and its text (about 0.065 in a character).
        entry_in = 0.55 + 0.065 * max((len(str(x)) for x in labels), default=1)
        ncol = max(1, min(len(labels), 6, int(0.95 * width_in / entry_in)))
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, frameon=False)


def _suptitle(fig: Any, text: str, fontsize: float = 10.5, **kw: Any) -> Any:
    """A figure title wrapped to the figure's width (a long one is cut at both edges)."""
    chars = max(20, int(float(fig.get_size_inches()[0]) * 72 / (0.56 * fontsize)))
    return fig.suptitle(textwrap.fill(text, chars), fontsize=fontsize, **kw)


def _tick_labels(
    ax: Any, positions: Sequence[float], labels: Sequence[str], room_in: float
) -> None:
    """x tick labels, turned 30° when they would run into each other (``room_in``: inches
    of axis per label)."""
    longest = max((len(x) for x in labels), default=0)
    turn = (
        longest * 0.075 + 0.15 > room_in * 0.8
    )  # the axis is about 80% of its share of the figure
    ax.set_xticks(
        list(positions),
        list(labels),
        rotation=30 if turn else 0,
        ha="right" if turn else "center",
        rotation_mode="anchor" if turn else "default",
    )


# -- bars ------------------------------------------------------------------------------------
def _error_kw() -> dict:
    """Error bars with a white halo: readable on a dark bar (the oracle's is black) too."""
    from matplotlib import patheffects

    return {
        "elinewidth": 0.9,
        "path_effects": [patheffects.withStroke(linewidth=2.4, foreground="white")],
    }


def _bars(
    ax: Any,
    groups: Sequence[Group],
    cells: Sequence[tuple[str, str]],
    key: str,
    scale: float = 1.0,
    fmt: str = "{:.1f}",
) -> list:
    """Grouped bars: x = cells, one bar per policy; error bars = 95% intervals. Returns handles."""
    policies = policies_of(groups)
    by = {(g.policy, g.cell): g for g in groups}
    width = 0.8 / max(1, len(policies))
    crowded = len(policies) * len(cells)  # bars on the axis
    handles = []
    for i, pol in enumerate(policies):
        xs, ms, lo, hi = [], [], [], []
        for j, cell in enumerate(cells):
            g = by.get((pol, cell))
            if g is None:
                continue
            vals = g.values(key)
            e = estimate_in(vals, space_of(key))
            if e.centre is None:
                continue
            mean = float(
                np.mean([float(v) for v in vals if v is not None and np.isfinite(float(v))])
            )
            xs.append(j + (i - (len(policies) - 1) / 2) * width)
            ms.append(mean * scale)
            # Asymmetric where the range clips it (a share of 100% has no room above).
            lo.append((mean - e.lo) * scale if e.lo is not None else 0.0)
            hi.append((e.hi - mean) * scale if e.hi is not None else 0.0)
        if not xs:
            continue
        err = np.array([lo, hi]) if any(lo) or any(hi) else None
        b = ax.bar(
            xs,
            ms,
            width * 0.92,
            yerr=err,
            capsize=3 if crowded < 8 else 1.5,
            color=policy_colour(pol),
            edgecolor="black",
            linewidth=0.4,
            label=pol,
            error_kw=_error_kw(),
        )
        for x, m, h in zip(xs, ms, hi):
            # Upright when bars are too narrow for the number: side by side they run together.
            ax.annotate(
                fmt.format(m),
                (x, m + h),
                xytext=(0, 2),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7.5 if crowded < 8 else 7,
                rotation=0 if crowded < 8 else 90,
                bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85},
            )
        handles.append(b)
    ax.set_xticks(range(len(cells)), [cell_label(c, cells) for c in cells])
    ax.grid(axis="x", visible=False)
    ax.margins(y=0.12)
    return handles


def fig_fps_deadlines(groups: Sequence[Group]) -> Any:
    """Frame rate and share of deadlines met, per policy and device."""
    plt = setup_matplotlib()
    cells = cells_of(groups)
    fig, (a, b) = plt.subplots(1, 2, figsize=(max(8.0, 2.6 * len(cells) + 5), 3.6))
    handles = _bars(a, groups, cells, "fps")
    target = groups[0].runs[0].summary.get("target_fps") if groups else None
    if target:  # named in the legend: a label on the plot would sit on some bar
        handles.append(
            a.axhline(
                target, color="black", linestyle="--", linewidth=1, label=f"target {target:g} FPS"
            )
        )
    a.set_ylabel("frame rate (frames/s)")
    a.set_title("Frames shown per second")
    _bars(b, groups, cells, "deadline_met_ratio", scale=100.0, fmt="{:.0f}")
    b.set_ylabel("deadlines met (% of shown frames)")
    b.set_ylim(
        0, 112 if len(policies_of(groups)) * len(cells) < 8 else 122
    )  # room for upright labels
    b.set_title(
        f"Frames finished within 1/{target:g} s"
        if target
        else "Frames finished within the deadline"
    )
    _legend_below(fig, handles, [h.get_label() for h in handles])
    return fig


def fig_utilisation(groups: Sequence[Group]) -> Any:
    """Busy share of each processor over the run, per policy (one panel per device)."""
    cells = cells_of(groups)
    fig, axes = _grid(len(cells), width=4.2, height=3.4, sharey=True)
    procs = [
        p
        for p in ("cpu", "gpu", "npu")
        if any(p in (r.summary.get("utilisation") or {}) for g in groups for r in g.runs)
    ]
    width = 0.8 / max(1, len(procs))
    handles: dict[str, Any] = {}
    for ax, cell in zip(axes[0], cells):
        gs = [g for g in groups if g.cell == cell]
        for i, p in enumerate(procs):
            for j, g in enumerate(gs):
                key = f"utilisation.{p}"
                e = estimate_in(g.values(key), space_of(key))
                if e.centre is None:
                    continue
                x = j + (i - (len(procs) - 1) / 2) * width
                err = (
                    None
                    if e.lo is None or e.hi is None
                    else [[(e.centre - e.lo) * 100], [(e.hi - e.centre) * 100]]
                )
                h = ax.bar(
                    x,
                    e.centre * 100,
                    width * 0.92,
                    yerr=err,
                    capsize=2,
                    color=PROCESSOR_COLOURS[p],
                    edgecolor="black",
                    linewidth=0.4,
                    error_kw=_error_kw(),
                )
                handles[p] = h
        _tick_labels(
            ax,
            range(len(gs)),
            [g.policy for g in gs],
            float(fig.get_size_inches()[0]) / max(1, len(cells)) / max(1, len(gs)),
        )
        ax.grid(axis="x", visible=False)
        ax.set_ylim(0, 105)
        ax.set_title(cell_label(cell, cells))
        ax.set_xlabel("policy")
    axes[0][0].set_ylabel("busy (% of simulated time)")
    _legend_below(fig, list(handles.values()), [p.upper() for p in handles])
    return fig


# -- per-frame series ------------------------------------------------------------------------
def _series(run: Run, column: str, n_video: int, table: str = "frames") -> np.ndarray:
    """One replicate's ``column`` of ``table`` (``frames``, or ``displays``: the refreshes
    that showed a frame, by the video frame playing then; the start-up's background, tens of
    dB below, would set the axis) interpolated onto video frames 0..n_video-1 (NaN outside
    the shown range and where the column is empty)."""
    f = getattr(run, table)
    if f is not None and table == "displays":
        f = f[f["shown_frame"].notna()]
    out = np.full(n_video, np.nan)
    if f is None or column not in f or f[column].isna().all():
        return out
    d = f[["video_frame", column]].dropna().groupby("video_frame")[column].mean()
    x, y = d.index.to_numpy(float), d.to_numpy(float)
    grid = np.arange(n_video, dtype=float)
    inside = (grid >= x.min()) & (grid <= x.max())
    out[inside] = np.interp(grid[inside], x, y)
    return out


def _n_video(groups: Sequence[Group]) -> int:
    return (
        int(
            max(
                (r.frames["video_frame"].max() for g in groups for r in g.runs if len(r.frames)),
                default=0,
            )
        )
        + 1
    )


# Policies that make the same decisions draw the same curve: a line style per policy keeps the
# lower ones visible under the upper ones.
LINESTYLES = (
    "-",
    (0, (5, 2)),
    (0, (1.5, 1.5)),
    (0, (6, 2, 1.5, 2)),
    (0, (3, 1)),
    (0, (1, 3)),
    (0, (8, 2, 1.5, 2, 1.5, 2)),
    (0, (2, 2, 6, 2)),
)


def _band_alpha(n_policies: int) -> float:
    """Bands of many policies stack into one grey: lighter each, the more there are."""
    return 0.2 if n_policies <= 3 else 0.12


def _line(
    ax: Any,
    g: Group,
    column: str,
    n_video: int,
    scale: float = 1.0,
    label: str | None = None,
    index: int = 0,
    alpha: float = 0.2,
    table: str = "frames",
) -> Any:
    """The replicates' centre line and its band, computed in the column's space (SSIM in
    log(1 − SSIM), latency in log latency: :func:`~.stats.space_of`)."""
    series = [_series(r, column, n_video, table) for r in g.runs]
    centre, lo, hi = band_in(series, space_of(column))
    fps = g.runs[0].fps_video
    t = np.arange(n_video) / fps
    c = policy_colour(g.policy)
    (line,) = ax.plot(
        t,
        centre * scale,
        color=c,
        linewidth=1.6 if index == 0 else 1.4,
        linestyle=LINESTYLES[index % len(LINESTYLES)],
        label=label or g.policy,
    )
    if lo is not None and hi is not None:
        ax.fill_between(t, lo * scale, hi * scale, color=c, alpha=alpha, linewidth=0)
    return line


def _has(groups: Sequence[Group], column: str) -> bool:
    return any(
        column in r.frames and r.frames[column].notna().any() for g in groups for r in g.runs
    )


def fig_quality_over_time(groups: Sequence[Group]) -> Any | None:
    """PSNR and SSIM of each shown frame against ground truth, over video time, and where
    the runs scored the display (displays.csv) the same as displayed, each refresh at the
    video frame playing then, in a row of its own under the per-frame one (None when the
    runs were timeline-only)."""
    if not _has(groups, "psnr_db"):
        return None
    shown = any(r.displays is not None and len(r.displays) for g in groups for r in g.runs)
    rows = [("psnr_db", "frames", "PSNR (dB)", None), ("ssim", "frames", "SSIM", 1.0)]
    if shown:
        rows = [rows[0], ("psnr_db", "displays", "displayed PSNR (dB)", None)] + [
            rows[1],
            ("ssim", "displays", "displayed SSIM", 1.0),
        ]
    cells = cells_of(groups)
    fig, axes = _grid(len(cells), rows=len(rows), width=5.0, height=2.9)
    n = _n_video(groups)
    pols = policies_of(groups)
    alpha = _band_alpha(len(pols))
    handles: dict[str, Any] = {}
    for j, cell in enumerate(cells):
        for g in (g for g in groups if g.cell == cell):
            i = pols.index(g.policy)
            for r, (col, table, _, _) in enumerate(rows):
                h = _line(axes[r][j], g, col, n, index=i, alpha=alpha, table=table)
                handles.setdefault(g.policy, h)
        axes[0][j].set_title(cell_label(cell, cells))
        axes[-1][j].set_xlabel("video time (s)")
        for r, (_, _, _, hi) in enumerate(rows):
            _limit_to_lines(axes[r][j], hi=hi)
    for r, (_, _, label, _) in enumerate(rows):
        axes[r][0].set_ylabel(label)
    reps = max(len(g.runs) for g in groups)
    note = f" (bands: 95% interval over {reps} replicates)" if reps > 1 else ""
    what = "per frame and as displayed" if shown else "per frame"
    _suptitle(fig, f"Image quality {what} against the uncompressed Gaussians" + note)
    _legend_below(fig, list(handles.values()), list(handles))
    return fig


def _limit_to_lines(ax: Any, hi: float | None = None, pad: float = 0.6) -> None:
    """y limits around the lines, with ``pad`` of their spread to spare for the bands: with two
    replicates (t = 12.7) a band can be many times wider than every line, and scaling the axis
    to it would flatten the lines that the figure is for. Bands then run off the axis, which
    reads as what it is (an interval too wide to tell anything by). ``hi``: the metric's bound."""
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()]
    ys = [y[np.isfinite(y)] for y in ys]
    ys = [y for y in ys if y.size]
    if not ys:
        return
    a, b = min(float(y.min()) for y in ys), max(float(y.max()) for y in ys)
    lo0, hi0 = ax.get_ylim()
    span = max(b - a, 1e-6 * max(1.0, abs(b)))
    lo, up = max(lo0, a - pad * span), min(hi0, b + pad * span)
    if hi is not None:
        up = min(up, hi + 0.02 * span) if b < hi else up
    if up > lo:
        ax.set_ylim(lo, up)


def fig_latency(groups: Sequence[Group]) -> Any:
    """Frame latency (start to raster end) over video time, and its distribution, against
    the frame deadline."""
    cells = cells_of(groups)
    fig, axes = _grid(len(cells), rows=2, width=5.0, height=2.9, sharey=False)
    n = _n_video(groups)
    alpha = _band_alpha(len(policies_of(groups)))
    handles: dict[str, Any] = {}
    for j, cell in enumerate(cells):
        gs = [g for g in groups if g.cell == cell]
        top, bottom = axes[0][j], axes[1][j]
        deadline = gs[0].runs[0].period_ms
        lowest = deadline
        for g in gs:
            i = policies_of(groups).index(g.policy)
            handles[g.policy] = _line(top, g, "latency_ms", n, index=i, alpha=alpha)
            lat = np.sort(np.concatenate([r.frames["latency_ms"].to_numpy(float) for r in g.runs]))
            lat = lat[np.isfinite(lat)]
            if lat.size:
                lowest = min(lowest, float(lat[0]))
                bottom.step(
                    lat,
                    np.arange(1, lat.size + 1) / lat.size * 100,
                    where="post",
                    color=policy_colour(g.policy),
                    linewidth=1.4,
                    linestyle=LINESTYLES[i % len(LINESTYLES)],
                )
        for ax in (top,):
            ax.axhline(deadline, color="black", linestyle="--", linewidth=1)
            ax.annotate(
                f"deadline {deadline:.1f} ms",
                (0.0, deadline),
                xycoords=("axes fraction", "data"),
                xytext=(2, 3),
                textcoords="offset points",
                fontsize=8,
            )
            _limit_to_lines(ax)  # the deadline is one of the lines: it stays in view
            ax.set_ylim(bottom=0)
        bottom.axvline(deadline, color="black", linestyle="--", linewidth=1)
        bottom.set_ylim(0, 101)
        # From 0 unless every frame took more than half the deadline: latencies bunched near the
        # deadline would otherwise draw as one vertical line at the right edge.
        bottom.set_xlim(left=0.0 if lowest < 0.5 * deadline else 0.9 * lowest)
        top.set_title(cell_label(cell, cells))
        top.set_xlabel("video time (s)")
        bottom.set_xlabel("frame latency (ms)")
    axes[0][0].set_ylabel("frame latency (ms)")
    axes[1][0].set_ylabel("frames at or below (%)")
    _legend_below(fig, list(handles.values()), list(handles))
    return fig


# -- object states ---------------------------------------------------------------------------
def fig_object_states(groups: Sequence[Group]) -> Any:
    """Objects × shown frames, coloured by what the player did with each object (first
    replicate of each cell): computed on CPU / GPU, reused, not drawn yet, culled."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    cells = cells_of(groups)
    policies = policies_of(groups)
    plt = setup_matplotlib()
    n_obj = max(int(g.runs[0].objects["object"].nunique()) for g in groups)
    h = max(1.6, min(4.0, 0.9 + 0.08 * n_obj))
    fig, axes = plt.subplots(
        len(policies),
        len(cells),
        figsize=(max(7.5, 5.4 * len(cells)), h * len(policies)),
        squeeze=False,
        sharey=True,
    )
    cmap = ListedColormap([STATE_COLOURS[s] for s in STATE_ORDER])
    norm = BoundaryNorm(np.arange(len(STATE_ORDER) + 1) - 0.5, len(STATE_ORDER))
    code = {s: i for i, s in enumerate(STATE_ORDER)}
    by = {(g.policy, g.cell): g for g in groups}
    for i, pol in enumerate(policies):
        for j, cell in enumerate(cells):
            ax = axes[i][j]
            ax.grid(False)
            g = by.get((pol, cell))
            if g is None:
                ax.set_visible(False)
                continue
            o = g.runs[0].objects
            m = o.pivot(index="object", columns="frame", values="state").map(
                lambda s: code.get(s, 4)
            )
            ax.imshow(
                m.to_numpy(float),
                aspect="auto",
                interpolation="nearest",
                cmap=cmap,
                norm=norm,
                extent=(m.columns.min() - 0.5, m.columns.max() + 0.5, len(m.index) - 0.5, -0.5),
            )
            names = g.runs[0].object_names()
            step = max(1, len(m.index) // 12)
            ax.set_yticks(
                range(0, len(m.index), step),
                [f"{x} {names.get(int(x), '')}".strip() for x in m.index[::step]],
                fontsize=8,
            )
            # Thin lines between objects so that neighbouring rows with the same state read apart.
            for y in np.arange(len(m.index) - 1) + 0.5:
                ax.axhline(y, color="white", linewidth=0.3)
            ax.set_title(f"{pol} on {cell_label(cell, cells)}")
            if i == len(policies) - 1:
                ax.set_xlabel("shown frame")
        axes[i][0].set_ylabel("object")
    patches = [
        Patch(facecolor=STATE_COLOURS[s], edgecolor="black", linewidth=0.4, label=STATE_LABELS[s])
        for s in STATE_ORDER
    ]
    _legend_below(fig, patches, [p.get_label() for p in patches], ncol=5 if len(cells) > 1 else 3)
    return fig


FIGURES: dict[str, tuple[str, Callable[[Sequence[Group]], Any]]] = {
    "fps_deadlines": ("Frame rate and deadlines met", fig_fps_deadlines),
    "quality_over_time": ("PSNR and SSIM per frame", fig_quality_over_time),
    "latency": ("Frame latency against the deadline", fig_latency),
    "utilisation": ("Processor utilisation", fig_utilisation),
    "object_states": ("What happened to each object, frame by frame", fig_object_states),
}
