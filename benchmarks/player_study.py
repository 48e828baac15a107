"""The policy study of docs/benchmarks/player.md: FPS, per-frame PSNR, displayed PSNR and the
share of the headroom for `all`, `vega`, `random`, `critical` and `oracle`, each a mean with its
95% interval over paired seeds, on the cases that page names.

    python benchmarks/player_study.py --out runs/player-study                 # every case
    python benchmarks/player_study.py --out runs/player-study --cases quickstart-cpu
    python benchmarks/player_study.py --out runs/player-study --table-only    # reprint

Each case is one ``vegasim sweep`` (policies × seeds, the seeds varying the run only, so every
policy plays the same stream) into ``OUT/CASE``; a case already swept is reused cell by cell,
so an interrupted study resumes. The table is printed as Markdown, ready for the page.

The headroom share of a policy is ``(policy − random) / (oracle − random)`` on a PSNR, a ratio
of paired means with its delta-method interval (:func:`vegasim.report.stats.ratio_estimate`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

POLICIES = ("all", "vega", "random", "critical", "oracle")


@dataclass(frozen=True)
class Case:
    name: str
    scenario: str
    what: str
    overrides: dict[str, object] = field(default_factory=dict)


# The kitchen cases are cut (90 frames) and reduced (a quarter of its Gaussians at half its
# resolution) so that 25 runs of each fit an afternoon on 2 cores; court plays whole (150
# frames at 640x360), on the stream `vegasim run court` encodes.
_KITCHEN = {"scene.frames": 90, "scene.scale": 0.25, "render.width": 676, "render.height": 507}
_COURT: dict[str, object] = {}

CASES = (
    Case("quickstart-cpu", "quickstart", "quickstart, S24 CPU only", {"device.config": "cpu"}),
    Case("kitchen-seated", "kitchen", "kitchen (reduced), S24, seated", dict(_KITCHEN)),
    Case(
        "kitchen-walk",
        "kitchen",
        "kitchen (reduced), S24, walk",
        {**_KITCHEN, "viewpoint.trace": "traces/kitchen-walk.csv"},
    ),
    Case(
        "kitchen-testcam", "kitchen-testcam", "kitchen (reduced), S24, test camera", dict(_KITCHEN)
    ),
    Case("court-orbit", "court", "court, S24, orbit", dict(_COURT)),
    Case("court-testcam", "court-testcam", "court, S24, test camera", dict(_COURT)),
)


def run_case(
    case: Case, out: Path, seeds: int, workers: int | None, policies: tuple[str, ...] = POLICIES
) -> None:
    from vegasim.sweep import parse_axis, sweep

    t0 = time.perf_counter()
    res = sweep(
        case.scenario,
        out / case.name,
        axes=[parse_axis("player.policy=" + ",".join(policies))],
        seeds=seeds,
        overrides={"device.name": "galaxy-s24", **case.overrides},
        workers=workers,
        progress=sys.stderr.isatty(),
    )
    print(
        f"{case.name}: {res.ran} ran, {res.reused} reused, {res.failed} failed "
        f"in {time.perf_counter() - t0:.0f} s",
        file=sys.stderr,
    )


def table(cases: list[Case], out: Path) -> str:
    """The study's Markdown table: the report's own groups and headroom share
    (:func:`vegasim.report.tables.headroom_share`), paired by seed."""
    from vegasim.report.runs import group_runs, load_run
    from vegasim.report.stats import estimate
    from vegasim.report.tables import headroom_share

    lines = [
        "| case | policy | seeds | FPS | PSNR per frame (dB) | PSNR displayed (dB) "
        "| headroom share, per frame | headroom share, displayed |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for case in cases:
        # Every finished run of the case (the sweep renames a run's folder into place only
        # when it is complete), not results.parquet: a sweep of some policies (--policies)
        # writes the parquet of its own cells alone.
        runs_dir = out / case.name / "runs"
        if not runs_dir.is_dir():
            continue
        dirs = sorted(d for d in runs_dir.iterdir() if d.is_dir() and not d.name.startswith("."))
        cells = [d.name.rsplit("-", 1)[0] for d in dirs]  # policy-sSEED (then the run key)
        twice = sorted(c for c, n in Counter(cells).items() if n > 1)
        if twice:
            raise SystemExit(
                f"{runs_dir}: more than one run of {', '.join(twice)} (a changed scenario "
                "leaves its old runs beside the new): move the stale ones away"
            )
        runs = [load_run(d) for d in dirs]
        by = {g.policy: g for g in group_runs(runs)}
        for p in (p for p in POLICIES if p in by):
            g = by[p]
            shares = []
            for key in ("psnr_mean", "psnr_display_mean"):
                if p in ("random", "oracle"):
                    shares.append("0" if p == "random" else "1")
                elif "random" in by and "oracle" in by:
                    e = headroom_share(g, by["random"], by["oracle"], key)
                    shares.append(e.fmt(2) if e.mean is not None else "n/a")
                else:
                    shares.append("–")
            lines.append(
                f"| {case.what} | {p} | {len(g.runs)} | {estimate(g.values('fps')).fmt(1)} "
                f"| {estimate(g.values('psnr_mean')).fmt(2)} "
                f"| {estimate(g.values('psnr_display_mean')).fmt(2)} "
                f"| {shares[0]} | {shares[1]} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/player-study"))
    ap.add_argument(
        "--cases",
        help="comma-separated case names (default: all): " + ", ".join(c.name for c in CASES),
    )
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument(
        "--policies",
        default=",".join(POLICIES),
        help="comma-separated policies to run (default: all five); the table shows every "
        "policy already run, so a study can be run in parts",
    )
    ap.add_argument("--workers", type=int, help="local Dask workers (default: the sweep's)")
    ap.add_argument("--table-only", action="store_true", help="print the table of what exists")
    a = ap.parse_args(argv)
    names = [c.name for c in CASES]
    wanted = a.cases.split(",") if a.cases else names
    bad = [n for n in wanted if n not in names]
    if bad:
        ap.error(f"--cases: unknown case {bad[0]!r} (known: {', '.join(names)})")
    cases = [c for c in CASES if c.name in wanted]
    policies = tuple(a.policies.split(","))
    if any(p not in POLICIES for p in policies):
        ap.error(f"--policies: each one of {', '.join(POLICIES)}")
    from vegasim.machine import machine_line

    print(machine_line())
    if not a.table_only:
        for case in cases:
            run_case(case, a.out, a.seeds, a.workers, policies)
    print(table(cases, a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
