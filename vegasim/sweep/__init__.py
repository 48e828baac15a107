"""``vegasim sweep``: a grid of runs as a task graph on dask.distributed.

::

    from vegasim.sweep import sweep, parse_axis
    res = sweep("quickstart", "runs/sw", axes=[parse_axis("player.policy=vega,random")], seeds=3)
    res.table.groupby("player.policy").psnr_mean.describe()

:mod:`.grid` parses and validates the grid, :mod:`.graph` turns it into tasks (each distinct
stream once, upstream of its runs), :mod:`.exec` runs them (a local cluster by default, an
existing one with ``scheduler``, or this process), :mod:`.storage` checks first that every
worker shares the cache and the sweep folder, and :mod:`.results` writes
``DIR/results.parquet`` and ``DIR/results.csv``. docs/sweep.md is the user's page.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .graph import SweepGraph, build_graph
from .grid import Axis, Cell, Grid, build_grid, parse_axis, read_grid_file, split_values

log = logging.getLogger(__name__)

__all__ = [
    "sweep",
    "SweepResult",
    "Axis",
    "Cell",
    "Grid",
    "build_grid",
    "build_graph",
    "SweepGraph",
    "parse_axis",
    "read_grid_file",
    "split_values",
]


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep: the table (a pandas DataFrame) and where it was written."""

    table: Any
    parquet: Path
    csv: Path
    ran: int
    reused: int
    failed: int
    streams: int
    seconds: float
    workers: int
    dashboard: str | None
    grid: Grid | None = None
    """The validated grid (its cells and their scenarios, in the table's order)."""


def _write_failures(out: Path, failures: Sequence[tuple[str, str]]) -> None:
    """Each failed run's traceback in ``DIR/failed/<cell>.txt`` (the table has one line)."""
    if not failures:
        return
    d = out / "failed"
    d.mkdir(exist_ok=True)
    for name, text in failures:
        (d / f"{name}.txt").write_text(text)


def sweep(
    scenario: str | Path,
    out: str | Path,
    *,
    axes: Sequence[Axis] = (),
    grid_file: str | Path | None = None,
    seeds: int | None = None,
    vary_seeds: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    in_process: bool = False,
    render: bool = True,
    force: bool = False,
    progress: bool = False,
    on_start: Callable[[str], None] | None = None,
    dir_name: Callable[[Cell], str] | None = None,
    save_frames: Callable[[Cell], Sequence[int]] | None = None,
) -> SweepResult:
    """Run the grid (``axes``, a grid file's axes after them, ``seeds`` replicates varying
    the stages ``vary_seeds`` names: ``run``, ``stream`` or ``scene``) into ``out`` and write its table; see the module docstring. ``on_start`` is told, once, what
    runs the sweep (the dashboard's address when there is one). ``dir_name`` and
    ``save_frames``: :func:`~vegasim.sweep.graph.build_graph`'s (``vegasim compare``'s run
    directories and image frames)."""
    from .. import outdir
    from ..errors import UserError
    from . import exec as ex
    from .results import make_row, table, write_results

    t0 = time.perf_counter()
    if workers is not None and (workers < 1 or scheduler or in_process):
        raise UserError(
            "must be at least 1"
            if workers < 1
            else "sizes the local cluster only; leave it out with "
            f"{'--scheduler' if scheduler else '--in-process'}",
            where="--workers",
        )
    if scheduler and in_process:
        raise UserError("runs without Dask: leave out --scheduler", where="--in-process")
    out = Path(out).resolve()
    axes = list(axes)
    fixed = dict(overrides or {})
    if grid_file is not None:
        f_axes, f_fixed, f_seeds, f_vary = read_grid_file(grid_file)
        axes += f_axes
        fixed = {**f_fixed, **fixed}
        seeds = f_seeds if seeds is None else seeds
        vary_seeds = f_vary if vary_seeds is None else vary_seeds
    grid = build_grid(
        scenario, axes=axes, overrides=fixed, seeds=seeds or 1, vary_seeds=vary_seeds or "run"
    )
    # Only an empty folder, an earlier sweep or a comparison is written into (a folder holding
    # anything else is refused before any run); it is marked as vegasim's.
    outdir.check(out, outdir.REPORT)
    graph = build_graph(
        grid, out, render=render, force=force, dir_name=dir_name, save_frames=save_frames
    )
    outdir.prepare(out, outdir.REPORT)
    outdir.write_file(
        out / "sweep.json",
        json.dumps({**grid.describe(), "render": render}, indent=1, default=str) + "\n",
        what="sweep record",
    )

    rows: list[tuple[int, dict]] = [
        (
            c.index,
            make_row(
                c, out, d, {"status": "ok", "summary": json.loads((d / "summary.json").read_text())}
            ),
        )
        for c, d in graph.finished
    ]
    failures: list[tuple[str, str]] = []
    bar = ex.Progress(len(grid.cells))

    def on_done(task, res: Mapping[str, Any]) -> None:
        rows.append((task.cell.index, make_row(task.cell, out, task.run_dir, res)))
        if res.get("status") != "ok":
            failures.append((task.run_dir.name, res.get("traceback") or res.get("error", "")))
            log.warning("cell %s failed: %s", task.cell.name, res.get("error"))
        bar.finished(res.get("status") != "ok")

    cluster = None
    n_workers, dashboard = 1, None
    try:
        if graph.runs and not in_process:
            from .storage import check_storage, threads_per_worker

            cluster = ex.connect(scheduler, workers)
            views = check_storage(cluster.client, out)
            n_workers, dashboard = len(views), cluster.dashboard
            if on_start is not None:
                on_start(
                    f"{len(views)} worker(s) at {cluster.scheduler}; dashboard: "
                    f"{dashboard or 'none answers (a scheduler serves one with bokeh, unless --no-dashboard)'}"
                )
            bar.start(progress, len(graph.finished))
            ex.run_on_dask(graph, cluster, threads_per_worker(views), on_done, bar)
        elif graph.runs:
            if on_start is not None:
                on_start("in this process, one task at a time")
            bar.start(progress, len(graph.finished))
            ex.run_in_process(graph, on_done, bar)
    finally:
        bar.close()
        if cluster is not None:
            cluster.close()
        _write_failures(out, failures)
    df = table(rows, grid.keys)
    parquet, csv = write_results(df, out)
    failed = int((df["status"] != "ok").sum()) if len(df) else 0
    return SweepResult(
        df,
        parquet,
        csv,
        len(graph.runs),
        len(graph.finished),
        failed,
        len(graph.streams),
        time.perf_counter() - t0,
        n_workers,
        dashboard,
        grid,
    )
