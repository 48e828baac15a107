"""How long ``vegasim compare`` takes to write its report once the runs exist.

    python benchmarks/report_bench.py [--runs DIR/runs] [--repeats 3] [--out /tmp/report-bench]

With ``--runs`` it reports on existing run directories (e.g. a ``vegasim compare`` output's
``runs/`` folder); without, it builds a 3-policy × 2-device grid of quickstart-sized runs
(timeline-only runs of a hand-made layout with quality columns and saved images filled in,
the same helper the tests use), so the figures have the size a real report's have. Prints
the median wall time of :func:`vegasim.report.compare.build_report` and the time of each
figure (target: at most 30 s for 3 policies × 2 devices).
"""

from __future__ import annotations

import argparse
import logging
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

from vegasim.machine import machine_line


class _FigureTimes(logging.Handler):
    def __init__(self) -> None:
        super().__init__()
        self.times: dict[str, list[float]] = {}

    def emit(self, record: logging.LogRecord) -> None:
        m = re.match(r"figure (\S+): ([\d.]+) s", record.getMessage())
        if m:
            self.times.setdefault(m.group(1), []).append(float(m.group(2)))


def _make_runs(root: Path) -> list[Path]:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from _report_runs import make_grid  # the tests' run builder: no encoding, seconds per run

    return make_grid(root, seeds=(0,))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", help="folder of run directories (default: build a 3 × 2 grid)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    print(machine_line(), flush=True)
    from vegasim.report.compare import build_report

    tmp = Path(tempfile.mkdtemp(prefix="report-bench-"))
    if args.runs:
        dirs = sorted(p for p in Path(args.runs).iterdir() if (p / "summary.json").is_file())
    else:
        t = time.perf_counter()
        dirs = _make_runs(tmp / "runs")
        print(f"built {len(dirs)} runs in {time.perf_counter() - t:.1f} s")
    h = _FigureTimes()
    log = logging.getLogger("vegasim.report.compare")
    log.setLevel(logging.INFO)
    log.addHandler(h)
    out = Path(args.out) if args.out else tmp / "report"
    times, cpu = [], []
    for _ in range(args.repeats):
        t, c = time.perf_counter(), time.process_time()
        res = build_report(dirs, out)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    print(
        f"{len(dirs)} runs, {len(res.figures)} figures, report.html {res.html.stat().st_size / 1e6:.1f} MB"
    )
    print(
        f"build_report: median {statistics.median(times):.2f} s over {args.repeats} (min {min(times):.2f}, "
        f"max {max(times):.2f}); CPU time median {statistics.median(cpu):.2f} s "
        "(wall ≈ CPU on an idle machine: the report is single-threaded)"
    )
    for name, ts in h.times.items():
        print(f"  {name:20s} {statistics.median(ts):6.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
