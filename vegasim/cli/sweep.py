"""Run a grid of scenario variants as a task graph on Dask, and tabulate every run.

Any scenario key can be an axis (--grid player.policy=vega,random --grid device.name=galaxy-s24,galaxy-s25);
--grid-file GRID.toml takes long grids and zipped axes (keys that vary together). Values are
checked with their key's type before anything runs. Each distinct stream is encoded once,
upstream of the runs that play it. By default the tasks run on a local cluster of worker
processes sized to this machine (--workers N); --scheduler tcp://HOST:PORT uses an existing
Dask cluster, whose workers must all mount the cache ($VEGASIM_CACHE) and DIR (checked first).

Writes DIR/runs/<cell>/ (one run directory per cell), DIR/results.parquet and DIR/results.csv
(one row per cell: its grid keys, seed, run directory, status and every summary scalar).
Started again, a sweep reuses every finished cell and runs only the rest. A run that fails is a
row with status "failed" and its error (the traceback in DIR/failed/); the others go on, and the
exit code is the number of failed runs (at most 100; 0 when all succeeded).

Example: vegasim sweep quickstart --grid player.policy=vega,random,all --grid device.config=cpu,cpu+gpu+npu --seeds 3 --out runs/sw
"""

from __future__ import annotations

import argparse
import sys

from .options import add_cluster_options, add_scenario_options, scenario_overrides

HELP = "run a grid of scenario variants on Dask and write results.parquet"

MAX_EXIT = 100


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="scenario file, or a shipped scenario's name (quickstart, kitchen, court)"
    )
    p.add_argument(
        "--grid",
        dest="axes",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="an axis: a scenario key and its values (repeatable; the grid is their product)",
    )
    p.add_argument(
        "--grid-file",
        metavar="GRID.toml",
        help="axes, zipped axes, fixed keys and seeds from a file",
    )
    p.add_argument(
        "--seeds",
        type=int,
        help="replicates of every cell with seeds s, s+1, ... (s: the scenario's "
        "seed); none given: the grid file's, else 1",
    )
    p.add_argument(
        "--vary-seeds",
        choices=("run", "stream", "scene"),
        help="what --seeds varies: the run alone "
        "(replicates on one stream), the stream too (an encode per seed) or the scene as well; none "
        "given: the grid file's, else run",
    )
    add_scenario_options(p)
    p.add_argument("--no-render", action="store_true", help="timeline only: no images or quality")
    add_cluster_options(p, "task")
    p.add_argument(
        "--force", action="store_true", help="rerun every cell even when its run is finished"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--out", required=True, help="output folder (runs/, results.parquet, results.csv)"
    )


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..sweep import parse_axis, sweep

    overrides = scenario_overrides(args)
    if not args.axes and not args.grid_file and not args.seeds:
        raise UserError(
            "give at least one --grid KEY=V1,V2,..., a --grid-file or --seeds",
            where="vegasim sweep",
        )
    axes = [parse_axis(a) for a in args.axes]
    w = sys.stdout.write

    def started(what: str) -> None:
        w(f"running on {what}\n")
        sys.stdout.flush()

    res = sweep(
        args.scenario,
        args.out,
        axes=axes,
        grid_file=args.grid_file,
        seeds=args.seeds,
        vary_seeds=args.vary_seeds,
        overrides=overrides,
        scheduler=args.scheduler,
        workers=args.workers,
        in_process=args.in_process,
        render=not args.no_render,
        force=args.force,
        progress=not args.no_progress and sys.stderr.isatty(),
        on_start=started,
    )
    w(
        f"{len(res.table)} cell(s): {res.ran} run now, {res.reused} reused, {res.failed} failed; "
        f"{res.streams} stream task(s); {res.seconds:.1f} s\n"
    )
    w(f"results: {res.parquet}\n         {res.csv}\n")
    if res.failed:
        bad = res.table[res.table.status != "ok"]
        for cell, err in zip(bad.cell.head(5), bad.error.head(5)):
            sys.stderr.write(f"vegasim sweep: failed: {cell}: {err}\n")
        if res.failed > 5:
            sys.stderr.write(
                f"vegasim sweep: ... and {res.failed - 5} more (results.csv, DIR/failed/)\n"
            )
    return min(res.failed, MAX_EXIT)
