"""Compare scheduling policies on simulated phones: run the grid, then write a report.

Runs every combination of --policies, --devices, --configs, --seeds and --traces as a sweep
(vegasim sweep's engine: a local Dask cluster sized to this machine, --workers N, or an existing
one with --scheduler; reusing encoded streams, ground truth and any run in DIR whose inputs have
not changed), then writes
DIR/report.html (self-contained: open it in a browser, mail it), DIR/report.md with its
figures in DIR/figures/, the runs themselves under DIR/runs/ and the sweep's table
(DIR/results.parquet, results.csv: vegasim report DIR rewrites the report from it). With several
seeds or viewpoint traces every number and figure carries a 95% confidence interval. A run that
fails is left out of the report; the exit code is the number of failed runs (0: all ran).

Example: vegasim compare quickstart --policies vega,random,all --devices galaxy-s24,galaxy-s25 --out runs/cmp
"""

from __future__ import annotations

import argparse
import sys

from .options import add_cluster_options, add_scenario_options, scenario_overrides

HELP = "run policies × devices on a scenario and write a comparison report"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="scenario file, or a shipped scenario's name (quickstart, kitchen, court)"
    )
    p.add_argument(
        "--policies", required=True, help="comma-separated policy names, e.g. vega,random,all"
    )
    p.add_argument("--devices", help="comma-separated device profiles; none given: the scenario's")
    p.add_argument(
        "--configs",
        help="comma-separated processor configurations, e.g. cpu,cpu+gpu,cpu+gpu+npu "
        "; none given: the scenario's",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        help="replicates with seeds s, s+1, … (s: the scenario's seed); by default of the run "
        "on one stream (scene.seed and encoder.seed stay fixed), see --vary-seeds",
    )
    p.add_argument(
        "--vary-seeds",
        choices=("run", "stream", "scene"),
        default="run",
        help="what --seeds varies: the run alone (replicates on one stream), the stream too (an "
        "encode per seed) or the scene as well",
    )
    p.add_argument(
        "--traces",
        help="comma-separated viewpoint traces (CSV files, or orbit/walk/seated) "
        "as further replicates; none given: the scenario's",
    )
    add_scenario_options(p)
    p.add_argument(
        "--show-frames",
        help="comma-separated video frames for the image grid "
        "; none given: two, at 40%% and 80%% of the video",
    )
    p.add_argument(
        "--reference",
        help="policy the report's PSNR gaps are taken from (none given: vega, else the "
        "first policy)",
    )
    p.add_argument(
        "--gantt-frames", type=int, default=4, help="frames per policy in the timeline chart"
    )
    p.add_argument("--no-render", action="store_true", help="timeline only: no images or quality")
    p.add_argument("--force", action="store_true", help="rerun every cell even when its run exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cluster_options(p, "cell")
    p.add_argument(
        "--out",
        required=True,
        help="output folder (report.html, report.md, figures/, runs/): "
        "empty, or an earlier report's; a folder holding anything else is refused",
    )


def _list(text: str | None) -> list[str]:
    return [text] if text else []


def parse_frames(text: str | None, where: str) -> list[int] | None:
    from ..errors import UserError

    if not text or not text.strip():
        return None
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UserError(
            f"expected comma-separated frame numbers, got {text!r}", where=where
        ) from None


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..sweep.compare import compare

    overrides = scenario_overrides(args)
    if args.gantt_frames < 1:
        raise UserError("must be at least 1", where="--gantt-frames")
    w = sys.stdout.write

    def started(what: str) -> None:
        w(f"running on {what}\n")
        sys.stdout.flush()

    res = compare(
        args.scenario,
        args.out,
        policies=[args.policies],
        devices=_list(args.devices),
        configs=_list(args.configs),
        seeds=args.seeds,
        vary_seeds=args.vary_seeds,
        traces=_list(args.traces),
        overrides=overrides,
        show_frames=parse_frames(args.show_frames, "--show-frames"),
        gantt_frames=args.gantt_frames,
        progress=not args.no_progress and sys.stderr.isatty(),
        force=args.force,
        render=not args.no_render,
        reference=args.reference,
        scheduler=args.scheduler,
        workers=args.workers,
        in_process=args.in_process,
        on_start=started,
    )
    w(
        f"{res.ran} run(s) simulated, {res.reused} reused, {len(res.figures)} figures in {res.seconds:.1f} s\n"
    )
    w(f"report: {res.html}\n        {res.markdown}\n")
    for line in res.failures[:5]:
        sys.stderr.write(f"vegasim compare: failed: {line}\n")
    if res.failed > 5:
        sys.stderr.write(f"vegasim compare: ... and {res.failed - 5} more (results.csv)\n")
    return min(res.failed, 100)
