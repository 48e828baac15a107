"""The report's summary and per-frame figures (matplotlib, Agg).

Every function takes the run groups (:class:`~.runs.Group`: the replicates of one policy on
one device and configuration) and returns a matplotlib Figure. Colours come from
:mod:`.style`; bars carry 95% Student-t intervals over replicates and per-frame lines a
shaded band, wherever there are two or more replicates (:mod:`.stats`).

Per-frame series are put on a common axis of *video time* (``video_frame / fps``): a slow
policy skips video frames, and each replicate shows different ones, so every replicate's
series is interpolated linearly onto the video frames between its first and last shown
frame before the band is taken.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from .runs import Group, Run, cell_label, cells_of, policies_of
from .stats import band, estimate
from .style import (PROCESSOR_COLOURS, STATE_COLOURS, STATE_LABELS, STATE_ORDER, policy_colour,
                    setup_matplotlib)


def _grid(n_cells: int, rows: int = 1, width: float = 5.2, height: float = 3.2, sharey: bool | str = "row"):
    plt = setup_matplotlib()
    fig, axes = plt.subplots(rows, n_cells, figsize=(max(6.0, width * n_cells), height * rows),
                             squeeze=False, sharey=sharey)
    return fig, axes


def _legend_below(fig: Any, handles: list, labels: list, ncol: int | None = None) -> None:
    """One legend for the whole figure, under the plots (never over the data)."""
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol or min(len(labels), 6), frameon=False)


# -- bars ------------------------------------------------------------------------------------
def _bars(ax: Any, groups: Sequence[Group], cells: Sequence[tuple[str, str]], key: str,
          scale: float = 1.0, fmt: str = "{:.1f}") -> list:
    """Grouped bars: x = cells, one bar per policy; error bars = 95% intervals. Returns handles."""
    policies = policies_of(groups)
    by = {(g.policy, g.cell): g for g in groups}
    width = 0.8 / max(1, len(policies))
    handles = []
    for i, pol in enumerate(policies):
        xs, ms, hs = [], [], []
        for j, cell in enumerate(cells):
            g = by.get((pol, cell))
            if g is None:
                continue
            e = estimate(g.values(key))
            if e.mean is None:
                continue
            xs.append(j + (i - (len(policies) - 1) / 2) * width)
            ms.append(e.mean * scale)
            hs.append((e.half or 0.0) * scale)
        if not xs:
            continue
        b = ax.bar(xs, ms, width * 0.92, yerr=hs if any(hs) else None, capsize=3, color=policy_colour(pol),
                   edgecolor="black", linewidth=0.4, label=pol, error_kw={"elinewidth": 0.9})
        for x, m, h in zip(xs, ms, hs):
            ax.annotate(fmt.format(m), (x, m + h), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7.5,
                        bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85})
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
        handles.append(a.axhline(target, color="black", linestyle="--", linewidth=1, label=f"target {target:g} FPS"))
    a.set_ylabel("frame rate (frames/s)")
    a.set_title("Frames shown per second")
    _bars(b, groups, cells, "deadline_met_ratio", scale=100.0, fmt="{:.0f}")
    b.set_ylabel("deadlines met (% of shown frames)")
    b.set_ylim(0, 112)
    b.set_title(f"Frames finished within 1/{target:g} s" if target else "Frames finished within the deadline")
    _legend_below(fig, handles, [h.get_label() for h in handles])
    return fig


def fig_utilisation(groups: Sequence[Group]) -> Any:
    """Busy share of each processor over the run, per policy (one panel per device)."""
    cells = cells_of(groups)
    fig, axes = _grid(len(cells), width=4.2, height=3.4, sharey=True)
    procs = [p for p in ("cpu", "gpu", "npu") if any(p in (r.summary.get("utilisation") or {})
                                                    for g in groups for r in g.runs)]
    width = 0.8 / max(1, len(procs))
    handles: dict[str, Any] = {}
    for ax, cell in zip(axes[0], cells):
        gs = [g for g in groups if g.cell == cell]
        for i, p in enumerate(procs):
            for j, g in enumerate(gs):
                e = estimate(g.values(f"utilisation.{p}"))
                if e.mean is None:
                    continue
                x = j + (i - (len(procs) - 1) / 2) * width
                h = ax.bar(x, e.mean * 100, width * 0.92, yerr=(e.half * 100) if e.half else None, capsize=2,
                           color=PROCESSOR_COLOURS[p], edgecolor="black", linewidth=0.4)
                handles[p] = h
        ax.set_xticks(range(len(gs)), [g.policy for g in gs])
        ax.grid(axis="x", visible=False)
        ax.set_ylim(0, 105)
        ax.set_title(cell_label(cell, cells))
        ax.set_xlabel("policy")
    axes[0][0].set_ylabel("utilisation (% of simulated time busy)")
    _legend_below(fig, list(handles.values()), [p.upper() for p in handles])
    return fig


# -- per-frame series ------------------------------------------------------------------------
def _series(run: Run, column: str, n_video: int) -> np.ndarray:
    """One replicate's ``column`` interpolated onto video frames 0..n_video-1 (NaN outside
    the shown range and where the column is empty)."""
    f = run.frames
    out = np.full(n_video, np.nan)
    if column not in f or f[column].isna().all():
        return out
    d = f[["video_frame", column]].dropna().groupby("video_frame")[column].mean()
    x, y = d.index.to_numpy(float), d.to_numpy(float)
    grid = np.arange(n_video, dtype=float)
    inside = (grid >= x.min()) & (grid <= x.max())
    out[inside] = np.interp(grid[inside], x, y)
    return out


def _n_video(groups: Sequence[Group]) -> int:
    return int(max((r.frames["video_frame"].max() for g in groups for r in g.runs if len(r.frames)), default=0)) + 1


# Policies that make the same decisions draw the same curve: a line style per policy keeps the
# lower ones visible under the upper ones.
LINESTYLES = ("-", (0, (5, 2)), (0, (1.5, 1.5)), (0, (6, 2, 1.5, 2)), (0, (3, 1)), (0, (1, 3)))


def _line(ax: Any, g: Group, column: str, n_video: int, scale: float = 1.0, label: str | None = None,
          index: int = 0) -> Any:
    series = [_series(r, column, n_video) * scale for r in g.runs]
    mean, half = band(series)
    fps = g.runs[0].fps_video
    t = np.arange(n_video) / fps
    c = policy_colour(g.policy)
    (line,) = ax.plot(t, mean, color=c, linewidth=1.6 if index == 0 else 1.4,
                      linestyle=LINESTYLES[index % len(LINESTYLES)], label=label or g.policy)
    if half is not None:
        ax.fill_between(t, mean - half, mean + half, color=c, alpha=0.2, linewidth=0)
    return line


def _has(groups: Sequence[Group], column: str) -> bool:
    return any(column in r.frames and r.frames[column].notna().any() for g in groups for r in g.runs)


def fig_quality_over_time(groups: Sequence[Group]) -> Any | None:
    """PSNR and SSIM of each shown frame against ground truth, over video time (None when
    the runs were timeline-only)."""
    if not _has(groups, "psnr_db"):
        return None
    cells = cells_of(groups)
    fig, axes = _grid(len(cells), rows=2, width=5.0, height=2.9)
    n = _n_video(groups)
    handles: dict[str, Any] = {}
    for j, cell in enumerate(cells):
        for g in (g for g in groups if g.cell == cell):
            i = policies_of(groups).index(g.policy)
            handles[g.policy] = _line(axes[0][j], g, "psnr_db", n, index=i)
            _line(axes[1][j], g, "ssim", n, index=i)
        axes[0][j].set_title(cell_label(cell, cells))
        axes[1][j].set_xlabel("video time (s)")
    axes[0][0].set_ylabel("PSNR (dB)")
    axes[1][0].set_ylabel("SSIM")
    reps = max(len(g.runs) for g in groups)
    note = f"  (bands: 95% interval over {reps} replicates)" if reps > 1 else ""
    fig.suptitle("Image quality per frame against the uncompressed Gaussians" + note, fontsize=10.5)
    _legend_below(fig, list(handles.values()), list(handles))
    return fig


def fig_latency(groups: Sequence[Group]) -> Any:
    """Frame latency (start to raster end) over video time, and its distribution, against
    the frame deadline."""
    cells = cells_of(groups)
    fig, axes = _grid(len(cells), rows=2, width=5.0, height=2.9, sharey=False)
    n = _n_video(groups)
    handles: dict[str, Any] = {}
    for j, cell in enumerate(cells):
        gs = [g for g in groups if g.cell == cell]
        top, bottom = axes[0][j], axes[1][j]
        deadline = gs[0].runs[0].period_ms
        for g in gs:
            i = policies_of(groups).index(g.policy)
            handles[g.policy] = _line(top, g, "latency_ms", n, index=i)
            lat = np.sort(np.concatenate([r.frames["latency_ms"].to_numpy(float) for r in g.runs]))
            if lat.size:
                bottom.step(lat, np.arange(1, lat.size + 1) / lat.size * 100, where="post",
                            color=policy_colour(g.policy), linewidth=1.4, linestyle=LINESTYLES[i % len(LINESTYLES)])
        for ax in (top,):
            ax.axhline(deadline, color="black", linestyle="--", linewidth=1)
            ax.annotate(f"deadline {deadline:.1f} ms", (0.0, deadline), xycoords=("axes fraction", "data"),
                        xytext=(2, 3), textcoords="offset points", fontsize=8)
            ax.set_ylim(bottom=0)
        bottom.axvline(deadline, color="black", linestyle="--", linewidth=1)
        bottom.set_ylim(0, 101)
        bottom.set_xlim(left=0)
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
    fig, axes = plt.subplots(len(policies), len(cells), figsize=(max(7.5, 5.4 * len(cells)), h * len(policies)),
                             squeeze=False, sharey=True)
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
            m = o.pivot(index="object", columns="frame", values="state").map(lambda s: code.get(s, 4))
            ax.imshow(m.to_numpy(float), aspect="auto", interpolation="nearest", cmap=cmap, norm=norm,
                      extent=(m.columns.min() - 0.5, m.columns.max() + 0.5, len(m.index) - 0.5, -0.5))
            names = g.runs[0].object_names()
            step = max(1, len(m.index) // 12)
            ax.set_yticks(range(0, len(m.index), step),
                          [f"{x} {names.get(int(x), '')}".strip() for x in m.index[::step]], fontsize=8)
            # Thin lines between objects so that neighbouring rows with the same state read apart.
            for y in np.arange(len(m.index) - 1) + 0.5:
                ax.axhline(y, color="white", linewidth=0.3)
            ax.set_title(f"{pol} on {cell_label(cell, cells)}")
            if i == len(policies) - 1:
                ax.set_xlabel("shown frame")
        axes[i][0].set_ylabel("object")
    patches = [Patch(facecolor=STATE_COLOURS[s], edgecolor="black", linewidth=0.4, label=STATE_LABELS[s])
               for s in STATE_ORDER]
    _legend_below(fig, patches, [p.get_label() for p in patches], ncol=5 if len(cells) > 1 else 3)
    return fig


FIGURES: dict[str, tuple[str, Callable[[Sequence[Group]], Any]]] = {
    "fps_deadlines": ("Frame rate and deadlines met", fig_fps_deadlines),
    "quality_over_time": ("PSNR and SSIM per frame", fig_quality_over_time),
    "latency": ("Frame latency against the deadline", fig_latency),
    "utilisation": ("Processor utilisation", fig_utilisation),
    "object_states": ("What happened to each object, frame by frame", fig_object_states),
}
