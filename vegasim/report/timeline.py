"""Processor lanes × time: the Gantt charts of the report and of ``vegasim viz --timeline``.

Slices come from trace.json (:func:`~.runs.load_slices`): one bar per task run on a lane,
coloured by task; frame starts are solid lines, each frame's deadline (start + 1/target_fps)
a dashed line, red where the frame missed it. :func:`miss_explanation` says in words why a
frame missed: which lane finished last, how the actual busy time compared with what the
policy planned and the budget it had, and what else the frame paid for (a GOV switch, a
stall, start-up of new objects).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .runs import Run, lane_tracks
from .style import TASK_COLOURS, policy_colour, setup_matplotlib, task_colour


def pick_window(run: Run, n: int = 4, around: int | None = None) -> tuple[int, int]:
    """``[first, last]`` shown frames to draw: ``n`` frames around ``around``, else around
    the first missed deadline after start-up, else from the middle of the run."""
    f = run.frames
    if not len(f):
        return 0, -1
    last = int(f["frame"].max())
    if around is None:
        missed = f.loc[~f["deadline_met"].astype(bool) & (f["frame"] > 1), "frame"]
        around = int(missed.iloc[0]) if len(missed) else last // 2
    first = max(0, min(around - (n - 1) // 2, last - n + 1))
    return first, min(last, first + n - 1)


def draw_lanes(
    ax: Any,
    run: Run,
    first: int,
    last: int,
    *,
    highlight: int | None = None,
    show_labels: bool = True,
) -> tuple[float, list[str]]:
    """Draw frames ``first..last`` of ``run`` on ``ax``; returns (time origin in ms, lanes).

    x is ms since frame ``first`` started; one row per processor lane (top to bottom: CPU
    lanes, GPU, NPU). Tasks are bars coloured by task; the raster is the bar after which the
    frame ends."""
    sl = run.slices
    fr = run.frames.set_index("frame")
    lanes = lane_tracks(sl)
    t0 = float(fr.loc[first, "start_ns"]) / 1e6
    period = run.period_ms
    # Up to the last frame's end (or display), a little past it: frames much shorter than the
    # period would otherwise leave a window full of the next, unlabelled frames.
    end = max(float(fr.loc[last, "end_ns"]), float(fr.loc[last, "display_ns"])) / 1e6
    t1 = t0 + (end - t0) * 1.04
    win = sl[(sl["end_ms"] > t0) & (sl["start_ms"] < t1) & sl["track"].isin(lanes)]
    row = {t: i for i, t in enumerate(lanes)}
    # One collection per (lane, task): thousands of tasks draw as fast as a few.
    for (track, name), part in win.groupby(["track", "name"], sort=False):
        y = row[track]
        xs = list(zip(part["start_ms"] - t0, np.maximum(part["end_ms"] - part["start_ms"], 1e-3)))
        ax.broken_barh(
            xs, (y - 0.38, 0.76), facecolors=task_colour(name), edgecolors="black", linewidth=0.25
        )
    if show_labels:
        big = win[(win["object"] >= 0) & ((win["end_ms"] - win["start_ms"]) > 0.04 * (t1 - t0))]
        for r in big.itertuples(index=False):
            ax.text(
                (r.start_ms + r.end_ms) / 2 - t0,
                row[r.track],
                str(r.object),
                ha="center",
                va="center",
                fontsize=6.5,
                color="white",
            )
    for k in range(first, last + 1):
        if k not in fr.index:
            continue
        s = float(fr.loc[k, "start_ns"]) / 1e6 - t0
        met = bool(fr.loc[k, "deadline_met"])
        lw = 1.6 if k == highlight else 0.9
        ax.axvline(s, color="black", linewidth=lw)
        if s + period <= t1 - t0:
            col = "black" if met else "#C00000"
            ax.axvline(s + period, color=col, linestyle="--", linewidth=lw)
            # Say whose deadline it is: it falls inside a later frame when frames are short.
            ax.annotate(
                f"{k} due",
                (s + period, 0.0),
                xycoords=("data", "axes fraction"),
                xytext=(-2, 2),
                textcoords="offset points",
                rotation=90,
                ha="right",
                va="bottom",
                fontsize=6.5,
                color=col,
            )
        if not met:  # the overrun: from the deadline to the frame's end
            ax.axvspan(
                s + period,
                s + float(fr.loc[k, "latency_ms"]),
                color="#C00000",
                alpha=0.10,
                linewidth=0,
            )
        ax.annotate(
            f"frame {k}" + ("" if met else " (missed)"),
            (s, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, 2),
            textcoords="offset points",
            fontsize=7.5,
            color="black" if met else "#C00000",
            fontweight="bold" if k == highlight else "normal",
        )
    ax.set_xlim(0, t1 - t0)
    ax.set_ylim(len(lanes) - 0.5, -0.5)
    ax.set_yticks(range(len(lanes)), [t.upper() for t in lanes])
    ax.grid(axis="y", visible=False)
    return t0, lanes


def _task_legend(fig: Any, runs: Sequence[Run]) -> None:
    from matplotlib.patches import Patch

    present: set[str] = set()
    for r in runs:
        present.update(r.slices["name"].unique())
    patches = [
        Patch(facecolor=c, edgecolor="black", linewidth=0.3, label=n.replace("_", " "))
        for n, c in TASK_COLOURS.items()
        if n in present
    ]
    patches.append(
        Patch(facecolor="white", edgecolor="#C00000", linestyle="--", label="deadline missed")
    )
    fig.legend(handles=patches, loc="outside lower center", ncol=len(patches), frameon=False)


def fig_gantt(
    runs: Sequence[Run],
    n: int = 4,
    windows: Sequence[tuple[int, int]] | None = None,
    titles: Sequence[str] | None = None,
) -> Any:
    """One lane chart per run (e.g. one per policy on a device), each over ``n`` of its own
    frames around its first missed deadline (or its middle)."""
    plt = setup_matplotlib()
    fig, axes = plt.subplots(
        len(runs), 1, figsize=(10.5, 0.55 + 0.5 * 4 * len(runs) + 0.6), squeeze=False
    )
    for i, r in enumerate(runs):
        first, last = windows[i] if windows else pick_window(r, n)
        ax = axes[i][0]
        draw_lanes(ax, r, first, last)
        title = titles[i] if titles else f"{r.policy} on {r.device}"
        ax.set_title(
            f"{title}: frames {first}–{last}", loc="left", color=policy_colour(r.policy), pad=12
        )
        ax.set_xlabel("time since the first frame's start (ms)")
    _task_legend(fig, runs)
    return fig


def miss_explanation(run: Run, frame: int) -> list[str]:
    """Why ``frame`` took as long as it did, in a few lines (latency, the lane that ended
    last, planned vs actual busy time per processor against the budget, serial costs)."""
    f = run.frames.set_index("frame")
    if frame not in f.index:
        return [f"frame {frame} was not shown"]
    r = f.loc[frame]
    period = run.period_ms
    lat = float(r["latency_ms"])
    verdict = "met" if bool(r["deadline_met"]) else f"missed by {lat - period:.1f} ms"
    lines = [
        f"frame {frame} (video frame {int(r['video_frame'])}): latency {lat:.1f} ms against a "
        f"{period:.1f} ms deadline: {verdict}"
    ]
    for p in ("cpu", "gpu"):
        b, pl = r.get(f"budget_{p}_ms"), r.get(f"planned_{p}_ms")
        if b is not None and not (isinstance(b, float) and np.isnan(b)):
            lines.append(
                f"{p.upper()}: planned {float(pl):.1f} ms of a {float(b):.1f} ms budget, "
                f"actually busy {float(r[f'busy_{p}_ms']):.1f} ms"
            )
    if float(r.get("busy_npu_ms", 0) or 0) > 0:
        lines.append(f"NPU: busy {float(r['busy_npu_ms']):.1f} ms (MLPs)")
    extra = [f"serial part (reconstruct, cull, raster estimate) {float(r['fixed_ms']):.1f} ms"]
    if bool(r.get("gov_switch", False)):
        extra.append("a GOV switch (new big hash loaded)")
    if float(r.get("stall_before_ms", 0) or 0) > 0:
        extra.append(f"a {float(r['stall_before_ms']):.0f} ms stall before it")
    if int(r.get("objects_undrawn", 0) or 0) > 0:
        extra.append(f"{int(r['objects_undrawn'])} visible objects with no results yet")
    lines.append("; ".join(extra))
    lines.append(
        f"objects: {int(r['objects_visible'])} visible, {int(r['objects_cpu'])} on CPU, "
        f"{int(r['objects_gpu'])} on GPU, {int(r['objects_reused'])} reused"
    )
    try:
        sl = run.slices
    except Exception:  # a run without trace.json still gets the words above
        return lines
    lanes = lane_tracks(sl)
    own = sl[(sl["frame"] == frame) & sl["track"].isin(lanes)]
    raster = own[own["name"] == "raster"]
    pre = own[own["name"] != "raster"]
    if len(pre):
        last = pre.loc[pre["end_ms"].idxmax()]
        start = float(r["start_ns"]) / 1e6
        lines.append(
            f"last task before the raster: {last['name']} of object {int(last['object'])} on "
            f"{last['track'].upper()}, ending {last['end_ms'] - start:.1f} ms into the frame"
        )
    if len(raster):
        ra = raster.iloc[0]
        lines.append(f"raster on {ra['track'].upper()}: {ra['end_ms'] - ra['start_ms']:.1f} ms")
    return lines


def fig_frame_timeline(run: Run, frame: int | None = None, context: int = 1) -> tuple[Any, int]:
    """The lane chart of ``frame`` and ``context`` frames either side with the explanation
    beneath it (``vegasim viz --timeline``); ``frame`` None picks the worst missed frame
    (else the slowest). Returns (figure, frame)."""
    f = run.frames
    if frame is None:
        missed = f[~f["deadline_met"].astype(bool)]
        pool = missed if len(missed) else f
        frame = int(pool.loc[pool["latency_ms"].idxmax(), "frame"])
    first, last = pick_window(run, 2 * context + 1, around=frame)
    plt = setup_matplotlib()
    fig, (ax, tx) = plt.subplots(2, 1, figsize=(10.5, 4.6), height_ratios=[2.2, 1.0])
    draw_lanes(ax, run, first, last, highlight=frame)
    ax.set_xlabel("time since the first frame's start (ms)")
    ax.set_title(
        f"{run.policy} on {run.device} ({run.config}): frames {first}–{last}", loc="left", pad=12
    )
    tx.axis("off")
    tx.text(
        0.0,
        1.0,
        "\n".join(miss_explanation(run, frame)),
        va="top",
        ha="left",
        fontsize=8.5,
        family="monospace",
        transform=tx.transAxes,
    )
    _task_legend(fig, [run])
    return fig, frame
