"""Look at a run in 3D, or at why a frame missed its deadline.

The default view draws one shown frame: the Gaussians as a coloured point cloud, each
object's bounding box coloured by what the player did with it (computed on CPU or GPU,
reused, culled) with its priority, the viewer's frustum and its trajectory so far. Without
--frame it shows the slowest frame that missed its deadline (else the middle one).
--animate writes that view over a frame range as .mp4 or .gif; --timeline draws the
processor lanes around the frame, with the reasons it took as long as it did. Renders
offscreen (EGL/Mesa): no display needed.

Example: vegasim viz runs/demo/runs/vega-galaxy-s24-cpu+gpu+npu-seed0 --timeline --out why.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "draw a run's frame in 3D (boxes by state, frustum, trajectory), animate it, or its timeline"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", help="a run directory (vegasim run / compare output)")
    p.add_argument(
        "--frame",
        type=int,
        help="shown frame (none given: the slowest missed frame, else the middle one)",
    )
    p.add_argument(
        "--out",
        help="PNG to write (none given: RUN_DIR/viz-frameNNNNN.png or RUN_DIR/timeline-frameNNNNN.png)",
    )
    p.add_argument(
        "--timeline",
        action="store_true",
        help="processor lanes × time around the frame, and why it "
        "missed its deadline, instead of the 3D view",
    )
    p.add_argument("--context", type=int, default=1, help="frames either side in the timeline")
    p.add_argument(
        "--animate", metavar="OUT.mp4|OUT.gif", help="write an animation of the 3D view instead"
    )
    p.add_argument(
        "--range",
        dest="frame_range",
        metavar="A:B",
        help="shown frames A..B (inclusive) to animate (none given: all)",
    )
    p.add_argument("--fps", type=float, default=10.0, help="animation frame rate")
    p.add_argument("--size", help="image size WxH (none given: 1280x720, 960x540 for animations)")


def _size(text: str | None, default: tuple[int, int]) -> tuple[int, int]:
    from ..errors import UserError

    if not text:
        return default
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise UserError(f"expected WxH, got {text!r}", where="--size") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise UserError(f"size out of range: {text}", where="--size")
    return w, h


def _range(text: str | None, ids: list[int]) -> list[int] | None:
    from ..errors import UserError

    if not text:
        return None
    try:
        a, b = (int(x) if x else None for x in text.split(":"))
    except ValueError:
        raise UserError(f"expected A:B, got {text!r}", where="--range") from None
    lo = ids[0] if a is None else a
    hi = ids[-1] if b is None else b
    ks = [k for k in ids if lo <= k <= hi]
    if not ks:
        raise UserError(f"no shown frame in {text} (frames {ids[0]}..{ids[-1]})", where="--range")
    return ks


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError

    w = sys.stdout.write
    run_dir = Path(args.run_dir)
    if args.timeline:
        from ..report.runs import load_run
        from ..report.style import setup_matplotlib
        from ..report.timeline import fig_frame_timeline
        from ..viz.runview import check_tables

        r = load_run(run_dir, need=("summary.json", "frames.csv", "objects.csv", "trace.json"))
        check_tables(r)
        if args.frame is not None and args.frame not in set(r.frames["frame"]):
            raise UserError(
                f"frame {args.frame} was not shown (frames 0..{int(r.frames['frame'].max())})",
                where="--frame",
            )
        fig, k = fig_frame_timeline(r, args.frame, context=max(0, args.context))
        out = Path(args.out) if args.out else run_dir / f"timeline-frame{k:05d}.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out)
        setup_matplotlib().close(fig)
        w(f"wrote {out}\n")
        return 0
    if args.animate:
        from ..viz.runview import RunView
        from ..viz.scene3d import animate

        view = RunView(run_dir)
        ks = _range(args.frame_range, view.frame_ids())
        bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(ks or view.frame_ids()), unit="frame", desc="animate")
        try:
            out = animate(
                run_dir,
                args.animate,
                ks,
                size=_size(args.size, (960, 540)),
                fps=args.fps,
                progress=bar.update if bar else None,
            )
        finally:
            if bar is not None:
                bar.close()
        w(f"wrote {out}\n")
        return 0
    from ..viz.runview import RunView
    from ..viz.scene3d import pick_frame, render_frame

    view = RunView(run_dir)
    k = pick_frame(view) if args.frame is None else view.check_frame(args.frame)
    out = Path(args.out) if args.out else run_dir / f"viz-frame{k:05d}.png"
    render_frame(run_dir, k, out, size=_size(args.size, (1280, 720)))
    w(f"wrote {out}\n")
    return 0
