"""The one-command demo: a case where scheduling matters, end to end.

Plays the quickstart scene on a simulated Galaxy S24 with the CPU alone and a player that
aims at 40 FPS for its 60 Hz panel: the budget then holds about half of the visible objects,
so what a policy computes shows in the image. Four policies, three paired seeds each:
``vega`` (the paper's priority scheduler), ``random`` (the paper's baseline), ``all`` (Vega
(Base): every object every frame, whatever the deadline) and ``oracle`` (the greedy on the
true image error: the headroom any budget-respecting policy could reach). The report's
headline gives per-frame and displayed quality, vega − random and each policy's share of the
headroom, with their 95% intervals. To keep it within a few minutes on two cores it plays
the first 2 s of the video at 320x180 (every refresh of the panel is scored: a sampled one
can lock to a phase of the frames, docs/outputs.md).

The first run encodes the stream and compiles the kernels; later ones reuse everything and
only rewrite the report.
"""

from __future__ import annotations

import argparse
import sys
import time

from .options import add_scenario_options, scenario_overrides

HELP = (
    "play a contended case (quickstart on the S24's CPU at 40 FPS) with vega, random, all "
    "and oracle over 3 seeds and write the comparison report"
)

SCENARIO = "quickstart"
POLICIES = ("vega", "random", "all", "oracle")
DEVICE = "galaxy-s24"
CONFIG = "cpu"
SEEDS = 3
SETTINGS = {
    "scene.frames": 60,
    "render.width": 320,
    "render.height": 180,
    "player.target_fps": 40.0,
}
"""What makes the quickstart a case where policies part, and what keeps the demo short
(docs/guide.md, section 1)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out", default="runs/demo", help="output folder (empty, or an earlier report's)"
    )
    add_scenario_options(
        p,
        frames_help=f"use the first N video frames (default {SETTINGS['scene.frames']})",
        set_help="override a scenario key, e.g. --set scene.scale=0.25 (repeatable)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..sweep.compare import compare

    overrides = scenario_overrides(args, SETTINGS)
    w = sys.stdout.write
    w(
        f"vegasim demo: {SCENARIO} on the {DEVICE}'s {CONFIG} at "
        f"{overrides['player.target_fps']:g} FPS, policies {', '.join(POLICIES)}, "
        f"{SEEDS} seeds\n"
        "  (the first time, encoding the stream and compiling kernels takes a few minutes)\n"
    )
    sys.stdout.flush()
    t0 = time.perf_counter()
    res = compare(
        SCENARIO,
        args.out,
        policies=list(POLICIES),
        devices=[DEVICE],
        configs=[CONFIG],
        seeds=SEEDS,
        overrides=overrides,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    w(f"{res.ran} run(s) simulated, {res.reused} reused, in {time.perf_counter() - t0:.0f} s\n")
    w(f"open the report: {res.html}\n  (Markdown with PNGs: {res.markdown})\n")
    return 0
