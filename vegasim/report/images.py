"""Image grids: ground truth against each policy at chosen frames, with error maps and crops.

The runs save PNGs of the frames the report shows (``--save-frames``, or only the frames
:func:`wanted_video_frames` asks for). Each run shows its own frames (a slow policy skips
video frames, and the viewpoint is that of the frame's start time), so each policy's row
shows *its* ground truth (the uncompressed Gaussians from its viewpoint) beside its render,
the per-pixel error on one colour scale shared by the whole grid (so a darker map really is a
smaller error), and a zoom on the region where the policies' errors are largest.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .runs import Group, Run, cell_label
from .style import policy_colour, setup_matplotlib


def wanted_video_frames(n_frames: int, count: int = 2) -> list[int]:
    """``count`` video frames spread over the video (at 40%, 80%, … of it): late enough that
    the schedule has settled, far enough apart to show different content."""
    if n_frames <= 0 or count <= 0:
        return []
    fr = np.linspace(0.4, 0.8, count) if count > 1 else np.array([0.5])
    return sorted({int(min(n_frames - 1, round(f * (n_frames - 1)))) for f in fr})


def nearest_saved(run: Run, video_frame: int) -> int | None:
    """The saved shown frame whose video frame is closest to ``video_frame`` (first at or
    after it on a tie), or None when the run saved no images."""
    saved = run.saved_frames()
    if not saved:
        return None
    f = run.frames.set_index("frame")["video_frame"]
    cand = [
        (abs(int(f.get(k, 1 << 30)) - video_frame), -int(f.get(k, 0) >= video_frame), k)
        for k in saved
    ]
    return min(cand)[2]


def _read(path: Any) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), np.float32) / 255.0


def _crop_box(err_maps: Sequence[np.ndarray], frac: float = 0.3) -> tuple[int, int, int, int]:
    """(y0, y1, x0, x1) of a window ``frac`` of the image wide and high, centred on the most
    erroneous region (box-filtered sum of the error maps)."""
    e = np.sum(err_maps, axis=0)
    h, w = e.shape
    ch, cw = max(8, int(h * frac)), max(8, int(w * frac))
    # Box filter by integral image: the window with the largest total error.
    ii = np.pad(e, ((1, 0), (1, 0))).cumsum(0).cumsum(1)
    tot = ii[ch:, cw:] - ii[:-ch, cw:] - ii[ch:, :-cw] + ii[:-ch, :-cw]
    y0, x0 = np.unravel_index(int(np.argmax(tot)), tot.shape)
    return int(y0), int(y0 + ch), int(x0), int(x0 + cw)


def fig_image_grid(
    groups: Sequence[Group],
    cell: tuple[str, str],
    video_frame: int,
    all_cells: Sequence[tuple[str, str]],
) -> Any | None:
    """Rows: the policies of ``cell`` (first replicate each); columns: ground truth, render,
    |error|, zoomed truth, zoomed render. None when no run of the cell saved images."""
    from matplotlib.patches import Rectangle

    rows = []
    for g in groups:
        if g.cell != cell:
            continue
        r = g.runs[0]
        k = nearest_saved(r, video_frame)
        if k is None:
            continue
        img, gt = _read(r.image_path(k, "render")), _read(r.image_path(k, "truth"))
        rec = r.frames.set_index("frame").loc[k]
        rows.append((g.policy, r, k, rec, img, gt, np.abs(img - gt).mean(axis=2)))
    if not rows:
        return None
    errs = [x[6] for x in rows]
    vmax = max(1e-3, float(np.percentile(np.concatenate([e.ravel() for e in errs]), 99.5)))
    y0, y1, x0, x1 = _crop_box(errs)
    h, w = rows[0][4].shape[:2]
    plt = setup_matplotlib()
    col_w = 2.5  # inches per panel; every panel (crops too) has the image's aspect ratio
    fig, axes = plt.subplots(
        len(rows),
        5,
        figsize=(col_w * 5 + 0.6, 0.7 + (col_w * h / w + 0.32) * len(rows)),
        squeeze=False,
    )
    im = None
    for i, (pol, _r, k, rec, img, gt, err) in enumerate(rows):
        ax = axes[i]
        ax[0].imshow(gt)
        ax[1].imshow(np.clip(img, 0, 1))
        im = ax[2].imshow(err, cmap="magma", vmin=0, vmax=vmax)
        ax[3].imshow(gt[y0:y1, x0:x1], interpolation="nearest")
        ax[4].imshow(np.clip(img[y0:y1, x0:x1], 0, 1), interpolation="nearest")
        for a in (ax[0], ax[1], ax[2]):
            a.add_patch(
                Rectangle(
                    (x0 - 0.5, y0 - 0.5),
                    x1 - x0,
                    y1 - y0,
                    fill=False,
                    edgecolor="#00E5FF",
                    linewidth=1.2,
                )
            )
        psnr = rec.get("psnr_db")
        q = f"PSNR {psnr:.2f} dB" if psnr is not None and np.isfinite(psnr) else ""
        ax[0].set_ylabel(pol, color=policy_colour(pol), fontsize=10, fontweight="bold")
        ax[0].set_title(f"truth, frame {k} (video {int(rec['video_frame'])})", fontsize=8.5)
        ax[1].set_title(f"{pol} render, {q}", fontsize=8.5, color=policy_colour(pol))
        for a in ax:
            a.set_xticks([])
            a.set_yticks([])
            a.grid(False)
            for sp in a.spines.values():
                sp.set_visible(False)
        ax[2].set_title("|render − truth|", fontsize=8.5)
        ax[3].set_title("zoom: truth", fontsize=8.5)
        ax[4].set_title("zoom: render", fontsize=8.5)
    # One colour bar for the whole grid (beside it, so that no column of panels shrinks).
    cb = fig.colorbar(
        im,
        ax=axes.ravel().tolist(),
        location="right",
        shrink=min(0.9, 0.35 + 0.2 * len(rows)),
        aspect=25,
        pad=0.01,
    )
    cb.set_label("mean |error| over RGB (0–1 scale)", fontsize=8)
    cb.ax.tick_params(labelsize=7)
    fig.suptitle(
        f"{cell_label(cell, all_cells)}, near video frame {video_frame}: ground truth is the uncompressed "
        "Gaussians from each run's own viewpoint",
        fontsize=9.5,
    )
    return fig
