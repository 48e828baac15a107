"""The paper's figures redrawn from ``vegasim paper``'s tables (PNG): Fig. 11's ladder,
Fig. 12's Vega-vs-Random bars with intervals, Fig. 17's per-task latency; the paper's
number drawn beside vegasim's wherever the paper gives one."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

PAPER_COLOUR = "#999999"


def _pick(rows: Sequence[dict], **kv: Any) -> list[dict]:
    return [r for r in rows if all(r.get(k) == v for k, v in kv.items())]


def _val(rows: Sequence[dict], **kv: Any) -> tuple[float, float, float | None]:
    got = _pick(rows, **kv)
    if not got or got[0]["vegasim"] is None:
        return float("nan"), 0.0, None
    r = got[0]
    return float(r["vegasim"]), float(r["ci95"] or 0.0), r["paper"]


def _save(fig: Any, path: Path) -> Path:
    from ..report.write import save_figure

    return save_figure(fig, path)


def fig11(rows: Sequence[dict], path: Path) -> Path:
    """Size per frame and PSNR of each rung, one colour per scene."""
    import matplotlib.pyplot as plt
    import numpy as np

    from .protocol import RUNGS

    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    x = np.arange(len(RUNGS))
    w = 0.8 / max(1, len(scenes))
    for j, sc in enumerate(scenes):
        mb = [_val(rows, scene=sc, rung=g, metric="mb_per_frame")[0] for g in RUNGS]
        db = [_val(rows, scene=sc, rung=g, metric="psnr_db")[0] for g in RUNGS]
        ds = _pick(rows, scene=sc)[0]["dataset"]
        axes[0].bar(x + j * w, mb, w, label=f"{sc} ({ds})")
        axes[1].bar(x + j * w, db, w, label=f"{sc} ({ds})")
    for ax, title in zip(axes, ("size per frame (MB)", "PSNR from the test camera (dB)")):
        ax.set_xticks(x + w * (len(scenes) - 1) / 2, ["Base", "+big", "+tiny", "Vega"])
        ax.set_title(title)
        ax.legend(fontsize=8)
    axes[0].set_yscale("log")
    fig.suptitle("Fig. 11: encoder ablation (every rung with Vega's GOVs)")
    return _save(fig, path)


def fig12(rows: Sequence[dict], path: Path) -> Path:
    """Vega − Random per phone and scene (paired seeds, 95% interval) beside the paper's."""
    import matplotlib.pyplot as plt
    import numpy as np

    from .protocol import DEVICES

    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, ax = plt.subplots(figsize=(7, 3.4), constrained_layout=True)
    labels, ours, half, paper = [], [], [], []
    for sc in scenes:
        for dev in DEVICES:
            v, h, p = _val(rows, scene=sc, device=dev, metric="gap_db")
            labels.append(f"{sc}\n{dev.replace('galaxy-', '').upper()}")
            ours.append(v)
            half.append(h)
            paper.append(float("nan") if p is None else p)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, ours, 0.4, yerr=half, capsize=3, label="vegasim (95% CI, paired seeds)")
    ax.bar(x + 0.2, paper, 0.4, color=PAPER_COLOUR, label="paper")
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks(x, labels)
    ax.set_ylabel("PSNR, Vega − Random (dB)")
    ax.set_title("Fig. 12: priority vs random selection at 30 FPS")
    ax.legend(fontsize=8)
    return _save(fig, path)


def fig17(rows: Sequence[dict], path: Path) -> Path:
    """Per-task latency of one object (5K, 20K Gaussians) on each phone, from the models."""
    import matplotlib.pyplot as plt
    import numpy as np

    from . import numbers as P
    from .protocol import DEVICES

    tasks = list(P.FIG17_PROCESSORS)
    fig, axes = plt.subplots(
        1, len(DEVICES), figsize=(9, 3.4), constrained_layout=True, sharey=True
    )
    x = np.arange(len(tasks))
    for ax, dev in zip(axes, DEVICES):
        for j, n in enumerate(P.FIG17_SIZES):
            ms = [
                _val(rows, device=dev, task=t, gaussians=n, metric="latency_ms")[0] for t in tasks
            ]
            ax.bar(x + (j - 0.5) * 0.4, ms, 0.4, label=f"{n // 1000}K Gaussians")
        names = {"raster": "render"}  # the paper's name for the raster task
        ax.set_xticks(x, [f"{names.get(t, t)}\n({P.FIG17_PROCESSORS[t]})" for t in tasks])
        ax.set_title(dev)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("latency per object (ms)")
    fig.suptitle(
        "Fig. 17: task latency for one object (latency models; paper: hash > MLP > sort > render)"
    )
    return _save(fig, path)
