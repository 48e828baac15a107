"""Reproduce the Vega paper's tables and figures on the sweep engine, each number beside the
paper's with the difference.

Runs, for each scene's fixed held-out test camera (kitchen-testcam for flame_steak,
court-testcam for basketball), a main sweep (all, vega on CPU / CPU+GPU / CPU+GPU+NPU, random;
both phones; run seeds) and the encoder ablation (Base, +big, +tiny, Vega), then writes
DIR/paper.md with Table 1, Table 2, Fig. 11, Fig. 12 and Fig. 17 (vegasim, paper, difference,
note), a CSV per table, DIR/figures/*.png and the sweeps under DIR/sweeps/. Started again it
reuses every finished run.

--quick shrinks the work (12 frames, a twentieth of the Gaussians, a quarter of the display,
a small codec, 2 seeds; it prints what it reduced) to finish in minutes; the full run is hours
(docs/paper.md).

Example: vegasim paper --quick --out runs/paper-quick
"""

from __future__ import annotations

import argparse
import shlex
import sys

from .options import add_cluster_options

HELP = "reproduce the paper's tables and figures, each beside the paper's number"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder (paper.md, CSVs, figures/, sweeps/)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer frames, a reduced scale, a small codec, 2 seeds (printed)",
    )
    p.add_argument(
        "--scenes", default="kitchen,court", help="comma-separated scenes: kitchen, court"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key for every run, on top of --quick's (repeatable)",
    )
    add_cluster_options(p, "task")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _command(args: argparse.Namespace) -> str:
    """The command as the page records it (from the parsed options, not sys.argv)."""
    words = ["vegasim", "paper"] + (["--quick"] if args.quick else [])
    if args.scenes != "kitchen,court":
        words += ["--scenes", args.scenes]
    for s in args.overrides:
        words += ["--set", s]
    for flag, v in (("--scheduler", args.scheduler), ("--workers", args.workers)):
        if v is not None:
            words += [flag, str(v)]
    words += ["--in-process"] if args.in_process else []
    return shlex.join(words + ["--out", str(args.out)])


def run(args: argparse.Namespace) -> int:
    from ..paper import FULL, QUICK, run_paper
    from ..scenario import parse_override

    w = sys.stdout.write
    settings = QUICK if args.quick else FULL
    overrides = dict(parse_override(s) for s in args.overrides)
    if settings.reduced:
        w("vegasim paper --quick reduces:\n" + "".join(f"  - {r}\n" for r in settings.reduced))
    if overrides:
        w(
            "  and on every run (--set): "
            + ", ".join(f"{k}={v}" for k, v in overrides.items())
            + "\n"
        )
    else:
        w(f"vegasim paper: the full protocol ({settings.seeds} seeds; hours: docs/paper.md)\n")
    sys.stdout.flush()

    def started(what: str) -> None:
        w(f"  running on {what}\n")
        sys.stdout.flush()

    def swept(name: str, res) -> None:
        w(
            f"  {name}: {res.ran} run(s), {res.reused} reused, {res.failed} failed, {res.seconds:.0f} s\n"
        )
        sys.stdout.flush()

    res = run_paper(
        args.out,
        settings=settings,
        scenes=[s.strip() for s in args.scenes.split(",") if s.strip()],
        extra_overrides=overrides,
        scheduler=args.scheduler,
        workers=args.workers,
        in_process=args.in_process,
        progress=not args.no_progress and sys.stderr.isatty(),
        on_start=started,
        on_sweep=swept,
        command=_command(args),
    )
    w(
        f"{res.runs} run(s), {res.reused} reused, {res.failed} failed; wall {res.wall_s:.0f} s, "
        f"CPU {res.cpu_s:.0f} s\npage: {res.markdown}\n"
    )
    for name, path in res.csvs.items():
        w(f"  {name}: {path}\n")
    return min(res.failed, 100)
