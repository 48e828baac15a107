"""Write the comparison report of an existing sweep (vegasim sweep --out DIR).

Reads DIR/results.parquet and writes DIR/report.html (self-contained), DIR/report.md and
DIR/figures/ from the finished runs; nothing is run. Runs are grouped by policy, device and
configuration with seeds and viewpoint traces as replicates; any other grid key that varies
joins the policy's label. Failed runs are left out.

Example: vegasim report runs/sw --policies vega,random
"""

from __future__ import annotations

import argparse
import sys

HELP = "write the comparison report of an existing sweep"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", help="a sweep's output folder (holding results.parquet)")
    p.add_argument("--policies", help="comma-separated policies to report on; none given: all")
    p.add_argument(
        "--reference",
        help="policy label the report's PSNR gaps are taken from (none given: vega, else "
        "the first)",
    )
    p.add_argument(
        "--show-frames",
        help="comma-separated video frames for the image grid (runs that saved them)",
    )
    p.add_argument(
        "--gantt-frames", type=int, default=4, help="frames per policy in the timeline chart"
    )


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..sweep.report import report_sweep
    from .compare import parse_frames

    if args.gantt_frames < 1:
        raise UserError("must be at least 1", where="--gantt-frames")
    pols = [p.strip() for p in (args.policies or "").split(",") if p.strip()]
    res = report_sweep(
        args.dir,
        policies=pols,
        reference=args.reference,
        gantt_frames=args.gantt_frames,
        show_frames=parse_frames(args.show_frames, "--show-frames"),
    )
    sys.stdout.write(
        f"{len(res.run_dirs)} run(s), {len(res.figures)} figures in {res.seconds:.1f} s\n"
        f"report: {res.html}\n        {res.markdown}\n"
    )
    return 0
