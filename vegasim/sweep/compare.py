"""``vegasim compare`` on the sweep engine: its grid as sweep axes, then the report.

The comparison's grid (:func:`vegasim.report.grid.plan_grid`: names checked first, cells in
the order seed × trace × device × configuration × policy, the video frames of the image grid)
becomes sweep axes in that order (the seed axis varies what ``vary_seeds`` says, as
``vegasim sweep --seeds`` does), so the cells run through :func:`vegasim.sweep.sweep` (a local
cluster by default, ``scheduler`` or ``in_process`` as for a sweep) and ``DIR/results.parquet``
is written beside the report: ``vegasim report DIR`` reports on a comparison's folder too.
The run directories keep their names (``runs/vega-galaxy-s24-cpu+gpu+npu-seed0``) and run keys
(the first replicate of each cell saves the image grid's frames), so a comparison written
before reuses its runs. A run that fails is left out of the report and counted in it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import UserError
from ..scenario import Scenario
from .grid import SEED_STAGES, Axis, Cell

if TYPE_CHECKING:
    from ..report.compare import ReportResult


def seeds_note(scenarios: Sequence[Scenario]) -> str:
    """Which seeds vary across the replicates (the run's, the encoder's, the scene's) and
    which stay fixed, as the report's introduction says it."""

    def span(vals: set[int]) -> str:
        return f"{min(vals)}..{max(vals)}"

    run = {s.seed for s in scenarios}
    enc = {s.encoder_seed for s in scenarios}
    scene = {s.scene_seed for s in scenarios}
    if len(run) < 2 and len(enc) < 2 and len(scene) < 2:
        return ""
    b = scenarios[0]
    text = (
        f" Replicates vary the run's seed ({span(run)}: latency jitter, the random policy, "
        "viewpoint generators)"
        if len(run) > 1
        else f" Replicates keep the run's seed {b.seed}"
    )
    if len(enc) < 2 and len(scene) < 2:
        return text + f" on one stream: scene seed {b.scene_seed}, encoder seed {b.encoder_seed}."
    if len(scene) < 2:
        return text + f" and the encoder's ({span(enc)}: a stream each); scene seed {b.scene_seed}."
    return text + f", the encoder's and the scene's ({span(scene)}: a scene and a stream each)."


def _axes(plan: Any, seeds: int, vary_seeds: str) -> list[Axis]:
    """The plan's grid as sweep axes whose product is the plan's cells in the plan's order."""
    from ..report.grid import GENERATORS

    def distinct(f: Callable[[Any], Any]) -> list[Any]:
        return list(dict.fromkeys(f(c) for c in plan.cells))

    keys = SEED_STAGES[vary_seeds]
    s0 = plan.base.seed
    axes = [Axis(keys, tuple((s0 + i,) * len(keys) for i in range(seeds)), "--seeds")]
    traces = distinct(lambda c: c.trace)
    if traces != [""]:
        axes.append(
            Axis(
                ("viewpoint.generator", "viewpoint.trace"),
                tuple((t, "") if t in GENERATORS else ("", t) for t in traces),
                "--traces",
            )
        )
    axes.append(
        Axis(("device.name",), tuple((d,) for d in distinct(lambda c: c.device)), "--devices")
    )
    axes.append(
        Axis(("device.config",), tuple((c,) for c in distinct(lambda c: c.config)), "--configs")
    )
    axes.append(
        Axis(("player.policy",), tuple((p,) for p in distinct(lambda c: c.policy)), "--policies")
    )
    return axes


def compare(
    scenario: str | Path,
    out: str | Path,
    *,
    policies: Sequence[str],
    devices: Sequence[str] = (),
    configs: Sequence[str] = (),
    seeds: int = 1,
    vary_seeds: str = "run",
    traces: Sequence[str] = (),
    overrides: dict[str, Any] | None = None,
    show_frames: Sequence[int] | None = None,
    gantt_frames: int = 4,
    progress: bool = True,
    force: bool = False,
    render: bool = True,
    reference: str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    in_process: bool = False,
    on_start: Callable[[str], None] | None = None,
) -> ReportResult:
    """Run the comparison's grid as a sweep into ``out`` (module docstring: a local Dask
    cluster unless ``scheduler`` or ``in_process``; reusing what exists) and write the report
    (:func:`vegasim.report.compare.build_report`). ``seeds`` replicates vary what
    ``vary_seeds`` says (``run``, ``stream`` or ``scene``); ``reference``: the policy the
    report's PSNR gaps are taken from (default ``vega``, else the first)."""
    from .. import outdir
    from ..report.compare import ReportResult, build_report
    from ..report.grid import _split, plan_grid
    from . import sweep

    t0 = time.perf_counter()
    out = Path(out)
    outdir.check(out, outdir.REPORT)  # a folder holding anything else is refused before any run
    if reference is not None and reference not in _split(policies):
        raise UserError(
            f"policy {reference!r} is not in the grid (policies: {', '.join(_split(policies))})",
            where="--reference",
        )
    if vary_seeds not in SEED_STAGES:
        raise UserError(
            f"expected one of {', '.join(SEED_STAGES)}, got {vary_seeds!r}", where="--vary-seeds"
        )
    plan = plan_grid(
        scenario,
        policies=policies,
        devices=devices,
        configs=configs,
        seeds=seeds,
        traces=traces,
        overrides=overrides,
        show_frames=show_frames,
    )
    names = [c.name for c in plan.cells]

    def saved(cell: Cell) -> Sequence[int]:
        return plan.save_at if plan.first_replicate(plan.cells[cell.index]) else ()

    res = sweep(
        scenario,
        out,
        axes=_axes(plan, seeds, vary_seeds),
        seeds=1,
        overrides=overrides,
        scheduler=scheduler,
        workers=workers,
        in_process=in_process,
        render=render,
        force=force,
        progress=progress,
        on_start=on_start,
        dir_name=lambda cell: names[cell.index],
        save_frames=saved,
    )
    assert res.grid is not None and len(res.grid.cells) == len(plan.cells)
    df = res.table
    ok = [i for i, status in enumerate(df["status"]) if status == "ok"]
    failed = len(df) - len(ok)
    if not ok:
        first = df.iloc[0]
        raise UserError(
            f"every run failed ({len(df)}); the first, {first['cell']}: {first['error']}",
            where=str(out),
        )
    about = (
        f"{res.ran - failed} run(s) simulated now, {res.reused} reused from {out / 'runs'}."
        + seeds_note(res.grid.scenarios)
        + (f" {failed} run(s) failed and are left out (results.csv says why)." if failed else "")
    )
    rep = build_report(
        [out / df["run_dir"].iloc[i] for i in ok],
        out,
        labels=[plan.cells[i].labels() for i in ok],
        about=about,
        gantt_frames=gantt_frames,
        show_frames=plan.save_at,
        reference=reference,
    )
    return ReportResult(
        rep.html,
        rep.markdown,
        rep.figures,
        rep.run_dirs,
        res.ran - failed,
        res.reused,
        time.perf_counter() - t0,
        failed,
        tuple(f"{c}: {e}" for c, e in zip(df.cell, df.error) if e),
    )
