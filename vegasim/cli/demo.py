"""The one-command demo: the quickstart scenario end to end.

Encodes the quickstart scene (cached after the first time), plays it with the vega, random
and all policies on a simulated Galaxy S24, and writes the comparison report; prints where it
is. The first run takes a few minutes (encoding, and compiling the kernels); later ones reuse
everything and only rewrite the report.
"""

from __future__ import annotations

import argparse
import sys
import time

HELP = "run the quickstart comparison (vega, random, all on galaxy-s24) and write its report"

POLICIES = ("vega", "random", "all")
DEVICE = "galaxy-s24"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out", default="runs/demo", help="output folder (empty, or an earlier report's)"
    )
    p.add_argument("--frames", type=int, help="use the first N video frames (none given: all 90)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set scene.scale=0.25 (repeatable)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..report.compare import compare
    from ..scenario import parse_override

    overrides = dict(parse_override(s) for s in args.overrides)
    if args.frames is not None:
        if args.frames <= 0:
            raise UserError("must be a positive number of frames", where="--frames")
        overrides["scene.frames"] = args.frames
    w = sys.stdout.write
    w(
        f"vegasim demo: quickstart, policies {', '.join(POLICIES)} on {DEVICE}\n"
        "  (the first time, encoding the stream and compiling kernels takes several minutes)\n"
    )
    sys.stdout.flush()
    t0 = time.perf_counter()
    res = compare(
        "quickstart",
        args.out,
        policies=list(POLICIES),
        devices=[DEVICE],
        overrides=overrides,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    w(f"{res.ran} run(s) simulated, {res.reused} reused, in {time.perf_counter() - t0:.0f} s\n")
    w(f"open the report: {res.html}\n  (Markdown with PNGs: {res.markdown})\n")
    return 0
