"""``vegasim paper``: the Vega paper's experiments on the sweep engine, each number beside the
paper's.

::

    from vegasim.paper import run_paper
    res = run_paper("runs/paper", quick=True)
    print(res.markdown.read_text())

:mod:`.protocol` says what is run (two sweeps per scene from its fixed test camera, at full
size or ``--quick``), :mod:`.numbers` holds the paper's own numbers, :mod:`.tables` sets them
beside vegasim's with the difference and a note, :mod:`.figures` redraws Fig. 11, 12 and 17.
Writes ``DIR/paper.md``, one CSV per table (``table1.csv``, ``table2.csv``, ``fig11.csv``,
``fig12.csv``, ``fig17.csv``), ``DIR/figures/*.png``, ``DIR/paper.json`` (settings, times)
and the sweeps themselves under ``DIR/sweeps/<scene>-main`` and ``<scene>-ablation`` (each a
sweep folder: ``vegasim report`` works on it, and a second ``vegasim paper`` reuses every
finished run).
"""

from __future__ import annotations

import json
import os
import resource
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .protocol import FULL, QUICK, Settings

__all__ = ["run_paper", "PaperResult", "Settings", "FULL", "QUICK", "write_paper"]

TABLES = ("table1", "table2", "fig11", "fig12", "fig17")


@dataclass(frozen=True)
class PaperResult:
    """Where the page, the tables and the figures are; how long it took."""

    markdown: Path
    csvs: dict[str, Path]
    figures: tuple[Path, ...]
    tables: dict[str, list[dict[str, Any]]]
    wall_s: float
    cpu_s: float
    runs: int
    reused: int
    failed: int


def _cpu_s() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def _sweeps(
    settings: Settings,
    scenes: Sequence[str],
    out: Path,
    extra: Mapping[str, Any] | None,
    scenarios: Mapping[str, str],
    common: dict[str, Any],
    on_sweep: Callable[[str, Any], None] | None,
) -> tuple[dict[str, Any], dict[str, Any], list[Any]]:
    """Run the main and the ablation sweep of every scene; their tables by scene."""
    from ..sweep import sweep
    from ..sweep.grid import Axis
    from .protocol import DEVICES, MAIN_POINTS, RUNGS, TARGET

    main, abl, results = {}, {}, []
    for scene in scenes:
        over = settings.scene_overrides(scene, extra)
        res = sweep(
            scenarios[scene],
            out / "sweeps" / f"{scene}-main",
            axes=[
                Axis(("player.policy", "device.config"), MAIN_POINTS, "paper: main"),
                Axis(("device.name",), tuple((d,) for d in DEVICES), "paper: devices"),
            ],
            seeds=settings.seeds,
            overrides=over,
            **common,
        )
        main[scene] = res.table
        results.append(res)
        if on_sweep is not None:
            on_sweep(f"{scene} main", res)
        res = sweep(
            scenarios[scene],
            out / "sweeps" / f"{scene}-ablation",
            axes=[Axis(("player.stream",), tuple((r,) for r in RUNGS), "paper: ablation")],
            seeds=1,
            overrides={
                **over,
                "player.policy": "all",
                "device.name": DEVICES[0],
                "device.config": TARGET,
            },
            **common,
        )
        abl[scene] = res.table
        results.append(res)
        if on_sweep is not None:
            on_sweep(f"{scene} ablation", res)
    return main, abl, results


def run_paper(
    out: str | Path,
    *,
    quick: bool = False,
    settings: Settings | None = None,
    scenes: Sequence[str] = ("kitchen", "court"),
    extra_overrides: Mapping[str, Any] | None = None,
    scenarios: Mapping[str, str] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    in_process: bool = False,
    progress: bool = False,
    on_start: Callable[[str], None] | None = None,
    on_sweep: Callable[[str, Any], None] | None = None,
    command: str = "",
) -> PaperResult:
    """Run the experiments (``settings``, else :data:`QUICK` or :data:`FULL`; ``scenes`` of
    :data:`~vegasim.paper.protocol.SCENARIOS`, ``extra_overrides`` on top of the settings'
    for every run; ``scenarios``: another scenario per scene, for tests) on one Dask cluster (a local one unless ``scheduler``, or this process)
    and write the page into ``out`` (module docstring)."""
    from .. import outdir
    from ..errors import UserError
    from ..sweep import exec as ex
    from . import tables as T
    from .protocol import SCENARIOS

    t0, c0 = time.perf_counter(), _cpu_s()
    load0 = os.getloadavg()[0]
    settings = settings or (QUICK if quick else FULL)
    scenarios = {**SCENARIOS, **dict(scenarios or {})}
    bad = [s for s in scenes if s not in SCENARIOS]
    if bad or not scenes:
        raise UserError(
            f"unknown scene {bad[0]!r} (scenes: {', '.join(SCENARIOS)})" if bad else "no scene",
            where="--scenes",
        )
    if workers is not None and (workers < 1 or scheduler or in_process):
        raise UserError(
            "must be at least 1" if workers < 1 else "sizes the local cluster only",
            where="--workers",
        )
    out = Path(out).resolve()
    outdir.check(out, outdir.PAPER)
    outdir.prepare(out, outdir.PAPER)
    cluster = None
    if not in_process and not scheduler:
        cluster = ex.connect(None, workers)
        scheduler = cluster.scheduler
    common = dict(scheduler=scheduler, in_process=in_process, progress=progress, on_start=on_start)
    try:
        main, abl, results = _sweeps(
            settings, scenes, out, extra_overrides, scenarios, common, on_sweep
        )
    finally:
        if cluster is not None:
            cluster.close()
    reduced = settings is not FULL
    tables = {
        "table1": T.table1(main, reduced),
        "table2": T.table2(main, reduced),
        "fig11": T.fig11(abl, reduced),
        "fig12": T.fig12(main, reduced),
        "fig17": T.fig17(),
    }
    wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    timing = {
        "wall_s": round(wall, 1),
        "cpu_s": round(cpu, 1),
        "load_before": round(load0, 2),
        "load_after": round(os.getloadavg()[0], 2),
        "runs": sum(r.ran for r in results),
        "reused": sum(r.reused for r in results),
        "failed": sum(r.failed for r in results),
        "streams": sum(r.streams for r in results),
        "workers": max(r.workers for r in results),
        "cpu_scope": "this process only: the workers of the cluster at --scheduler are not counted"
        if scheduler and cluster is None
        else "this process and its workers",
    }
    if extra_overrides:
        timing = {**timing, "set": dict(extra_overrides)}
    md, csvs, figs = write_paper(out, tables, settings, timing, command=command)
    return PaperResult(
        md, csvs, figs, tables, wall, cpu, timing["runs"], timing["reused"], timing["failed"]
    )


def write_paper(
    out: Path,
    tables: Mapping[str, list[dict[str, Any]]],
    settings: Settings,
    timing: Mapping[str, Any],
    *,
    command: str = "",
) -> tuple[Path, dict[str, Path], tuple[Path, ...]]:
    """paper.md, the CSVs, the figures and paper.json from the tables (temporary names, then
    renames)."""
    import pandas as pd

    from .. import outdir
    from . import figures as F
    from .page import page

    csvs = {}
    for name in TABLES:
        df = pd.DataFrame(tables[name])
        csvs[name] = outdir.write_file(
            out / f"{name}.csv", df.to_csv(index=False, lineterminator="\n"), what="paper table"
        )
    figdir = out / "figures"
    figs = []
    for name, draw in (("fig11", F.fig11), ("fig12", F.fig12), ("fig17", F.fig17)):
        tmp = figdir / f".{name}.{os.getpid()}.png"  # renamed into place when drawn
        draw(tables[name], tmp)
        os.replace(tmp, figdir / f"{name}.png")
        figs.append(figdir / f"{name}.png")
    md = outdir.write_file(
        out / "paper.md", page(tables, settings, timing, command), what="paper page"
    )
    outdir.write_file(
        out / "paper.json",
        json.dumps(
            {
                "settings": settings.name,
                "seeds": settings.seeds,
                "overrides": settings.overrides,
                "reduced": list(settings.reduced),
                **timing,
            },
            indent=1,
        )
        + "\n",
        what="paper record",
    )
    return md, csvs, tuple(figs)
