"""``vegasim compare`` as a function: run a grid of policies × devices, then write the report.

:func:`compare` plans the grid (:mod:`.grid`), runs it as a sweep (:mod:`vegasim.sweep.compare`)
and calls :func:`build_report`, which
reads the run directories back and writes ``report.html``, ``report.md`` and ``figures/*.png``
into the output folder (built in a hidden folder inside it and moved into place at the end).
Only an empty folder or an earlier report (:data:`vegasim.outdir.REPORT`) is written into.
:func:`build_report` works on any run directories (``vegasim run`` outputs too), which is
also what the report benchmark times.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from .. import outdir
from ..cache import temp_path
from .runs import Group, Run, cell_label, cells_of, group_runs, load_run, policies_of

log = logging.getLogger(__name__)

GROUND_TRUTH_NOTE = (
    "Image quality (PSNR, SSIM, CIEDE2000 ΔE) is measured against the uncompressed Gaussians of each frame "
    "rendered from the same viewpoint, not against captured photographs as in the paper: the numbers say what "
    "the encoder and the schedule lose, not how close the video is to the real scene. Frame times are simulated "
    "on calibrated latency models of the device; the images are really decoded and rasterized."
)


def _policy_note(name: str) -> str:
    """What the report says of a policy: its docstring's first line (a run directory may name
    a third-party policy that is not installed here)."""
    from ..errors import UserError
    from ..policies import describe_policy

    try:
        return describe_policy(name)
    except UserError:
        return "a policy not installed here"


@dataclass(frozen=True)
class ReportResult:
    html: Path
    markdown: Path
    figures: tuple[Path, ...]
    run_dirs: tuple[Path, ...]
    ran: int = 0
    reused: int = 0
    seconds: float = 0.0
    failed: int = 0
    failures: tuple[str, ...] = ()
    """``cell: error`` of each run that failed (left out of the report)."""


def build_report(
    run_dirs: Sequence[str | Path],
    out: str | Path,
    *,
    labels: Sequence[dict] | None = None,
    title: str | None = None,
    about: str = "",
    gantt_frames: int = 4,
    show_frames: Sequence[int] | None = None,
    reference: str | None = None,
) -> ReportResult:
    """Read ``run_dirs`` and write the report into ``out`` (see the module docstring)."""
    t0 = time.perf_counter()
    out = Path(out)
    outdir.check(out, outdir.REPORT)  # only an empty folder or an earlier report is written into
    runs = [load_run(d, labels[i] if labels else None) for i, d in enumerate(run_dirs)]
    if not runs:
        from ..errors import UserError

        raise UserError("no runs to report on")
    groups = group_runs(runs)
    cells = cells_of(groups)
    pols = policies_of(groups)
    if reference is not None and reference not in pols:
        from ..errors import UserError

        raise UserError(
            f"policy {reference!r} is not in the grid (policies: {', '.join(pols)})",
            where="--reference",
        )
    ref = reference or ("vega" if "vega" in pols else pols[0])
    outdir.prepare(out, outdir.REPORT)
    # Everything is written into a hidden folder inside ``out`` and moved into place at the end:
    # an interrupted or failed report leaves the previous one (and its figures) as they were.
    stage = temp_path(out / "report")
    with outdir.writing(out, outdir.REPORT.label, stage):
        outdir.clean_stale(out / "report")
        stage.mkdir()
        try:
            return _write_report(
                out,
                stage,
                runs,
                groups,
                cells,
                pols,
                ref,
                title,
                about,
                gantt_frames,
                show_frames,
                t0,
            )
        finally:
            shutil.rmtree(stage, ignore_errors=True)


def _write_report(
    out: Path,
    stage: Path,
    runs: list[Run],
    groups: list[Group],
    cells: list,
    pols: list[str],
    ref: str,
    title: str | None,
    about: str,
    gantt_frames: int,
    show_frames: Sequence[int] | None,
    t0: float,
) -> ReportResult:
    """Write report.html, report.md and figures/ into ``stage``, then move them into ``out``."""
    from .images import fig_image_grid, wanted_video_frames
    from .objects import CSV_NAME
    from .objects import section as objects_section
    from .plots import (
        fig_fps_deadlines,
        fig_latency,
        fig_object_states,
        fig_quality_over_time,
        fig_utilisation,
    )
    from .tables import details, headline, objective, policy_gaps
    from .timeline import fig_gantt
    from .write import Figure, Section, save_figure, write_html, write_markdown

    figdir = stage / "figures"
    figdir.mkdir()
    figures: list[Path] = []

    def fig(name: str, title_: str, caption: str, make: Callable[[], Any]) -> list[Figure]:
        t = time.perf_counter()
        f = make()
        if f is None:
            return []
        p = save_figure(f, figdir / f"{name}.png")
        figures.append(p)
        log.info("figure %s: %.2f s", name, time.perf_counter() - t)
        return [Figure(name, title_, caption, p)]

    sc_name = runs[0].summary.get("scenario", "scenario")
    title = title or f"vegasim: {', '.join(policies_of(groups))} on {sc_name}"
    reps = max(len(g.runs) for g in groups)
    intro = (
        f"{len(runs)} runs of scenario '{sc_name}': policies {', '.join(policies_of(groups))}; "
        f"devices {', '.join(cell_label(c, cells) for c in cells)}; {reps} replicate(s) per cell "
        f"(seeds × viewpoint traces); {runs[0].summary.get('video_frames')} video frames at "
        f"{runs[0].fps_video:g} FPS, target {runs[0].summary.get('target_fps')} FPS. {about}"
    ).strip()
    ci = " Error bars and bands: 95% Student-t intervals over replicates." if reps > 1 else ""
    secs: list[Section] = []
    secs.append(Section("Policies", bullets=[f"{p}: {_policy_note(p)}" for p in pols]))
    secs.append(
        Section(
            "Headline",
            "Shaped like the paper's Table 1: one row per policy and device (as its Vega "
            "(S24) and Vega (S25) rows), with its quality and its frame rate on that device.",
            tables=[headline(groups)],
            bullets=policy_gaps(groups, ref),
        )
    )
    secs.append(
        Section(
            "Objective and headroom",
            "Eq. 8's objective beside the image quality it is meant to buy, and (where the "
            "grid has random and oracle) how much of the quality random leaves on the table "
            "each policy takes.",
            tables=[objective(groups)],
        )
    )
    secs.append(
        Section(
            "Frame rate and deadlines",
            figures=fig(
                "fps_deadlines",
                "Frame rate and deadlines met",
                "Left: frames shown per simulated second after start-up (the dashed line is the target). Right: share of "
                "shown frames whose latency stayed within the frame period." + ci,
                lambda: fig_fps_deadlines(groups),
            ),
        )
    )
    q = fig(
        "quality_over_time",
        "PSNR and SSIM per frame",
        "Each shown frame against the uncompressed Gaussians from the same viewpoint, over video time; "
        "higher is better. Peaks usually mark key frames (the first frame of each group of frames, GOV), which "
        "the encoder stores best; dips follow frames where many objects were reused. The displayed rows (runs "
        "that wrote displays.csv) score what was on the panel at each refresh against the truth of that "
        "instant, placed at the video frame playing then (the start-up's background left out of the figure, "
        "not of the means): the gap to the row above is what holding a frame while the scene and the head "
        "move on costs." + ci,
        lambda: fig_quality_over_time(groups),
    )
    if q:
        secs.append(Section("Image quality over time", figures=q))
    secs.append(
        Section(
            "Frame latency",
            figures=fig(
                "latency",
                "Frame latency against the deadline",
                "Top: latency (frame start to raster end) over video time; bottom: the share of frames at or below each "
                "latency. Frames right of the dashed deadline missed it." + ci,
                lambda: fig_latency(groups),
            ),
        )
    )
    secs.append(
        Section(
            "Processor utilisation",
            figures=fig(
                "utilisation",
                "Processor utilisation",
                "Share of the simulated run each processor was busy (all lanes averaged)." + ci,
                lambda: fig_utilisation(groups),
            ),
        )
    )
    gantt: list[Figure] = []
    for j, cell in enumerate(cells):
        firsts = [g.runs[0] for g in groups if g.cell == cell]
        gantt += fig(
            f"timeline_{j}",
            f"Processor lanes on {cell_label(cell, cells)}",
            f"{gantt_frames} frames of each policy's run (first replicate) on every processor lane, "
            "around its first missed deadline (or mid-run when it missed none). Bars are tasks, numbered "
            "by object; solid lines are frame starts, dashed lines deadlines (red: missed, with the "
            "overrun shaded).",
            partial(fig_gantt, firsts, gantt_frames),
        )
    secs.append(
        Section(
            "Timeline",
            text="vegasim viz RUN_DIR --timeline shows any one frame with the "
            "reasons it took as long as it did; trace.json in each run opens in ui.perfetto.dev.",
            figures=gantt,
        )
    )
    secs.append(
        Section(
            "Objects × frames",
            figures=fig(
                "object_states",
                "What happened to each object, frame by frame",
                "For each shown frame (x) and object (y): computed on the CPU or the GPU, reused from its last "
                "computation, visible but not drawn yet, or culled (outside the view). First replicate of each cell.",
                lambda: fig_object_states(groups),
            ),
        )
    )
    secs.append(objects_section(groups, stage, fig))
    grids: list[Figure] = []
    n_video = int(runs[0].summary.get("video_frames") or 0)
    targets = list(show_frames) if show_frames else wanted_video_frames(n_video)
    for j, cell in enumerate(cells):
        for v in targets:
            grids += fig(
                f"images_{j}_{v}",
                f"Ground truth and each policy near video frame {v}, {cell_label(cell, cells)}",
                "Each row: a policy's ground truth (from its own viewpoint at that time), its render, the "
                "per-pixel error on one scale for the whole grid, and a zoom on the region (cyan box) "
                "where the errors are largest.",
                partial(fig_image_grid, groups, cell, v, cells),
            )
    if grids:
        secs.append(Section("Images", figures=grids))
    elif not any(r.summary.get("rendered", True) for r in runs):
        secs.append(
            Section(
                "Images",
                text="The runs were timeline-only (--no-render): no images and no quality.",
            )
        )
    else:
        secs.append(
            Section(
                "Images",
                text="No run saved images (run with --save-frames, or use vegasim compare, "
                "which asks its runs for the frames it shows).",
            )
        )
    secs.append(Section("Details", tables=[details(groups)]))
    rel = [_rel(r.path, out) for r in runs]
    secs.append(
        Section(
            "Run directories",
            text="summary.json, frames.csv, objects.csv and trace.json of every "
            "run (docs/outputs.md describes them):",
            bullets=rel,
        )
    )
    write_html(stage / "report.html", title, intro, GROUND_TRUTH_NOTE, secs)
    write_markdown(stage / "report.md", title, intro, GROUND_TRUTH_NOTE, secs)
    # Figures of an earlier, different grid must not linger beside report.md: figures/ is
    # replaced as a whole, then object_choices.csv, report.md and report.html (each one rename).
    outdir.replace_dir(figdir, out / "figures")
    for name in (CSV_NAME, "report.md", "report.html"):
        os.replace(stage / name, out / name)
    return ReportResult(
        out / "report.html",
        out / "report.md",
        tuple(out / "figures" / p.name for p in figures),
        tuple(r.path for r in runs),
        seconds=time.perf_counter() - t0,
    )


def _rel(p: Path, base: Path) -> str:
    try:
        return p.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return str(p)


__all__ = ["build_report", "ReportResult", "GROUND_TRUTH_NOTE", "Group", "Run"]
