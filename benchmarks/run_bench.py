"""What one full run with quality costs, today's tree against a baseline commit, phase by phase.

Usage::

    python benchmarks/run_bench.py                       # quickstart and court, 3 repeats
    python benchmarks/run_bench.py --cases quickstart --repeats 5
    python benchmarks/run_bench.py --baseline 25e61f8    # the commit to compare with
    NUMBA_CPU_NAME=haswell python benchmarks/run_bench.py   # the AVX2 kernels (own caches)
    python benchmarks/run_bench.py --scratch /tmp/rb      # keep the caches for a later call
    python benchmarks/run_bench.py --tree /tmp/wt0 --seed-cache ~/.cache/vegasim

The baseline is checked out into a temporary git worktree (``git worktree add``), so both
trees run the same scenario on the same machine in one invocation: each run is a child
process (``python -c`` with the tree on ``PYTHONPATH``), the two trees alternate run by run
so that the machine's load drifts over both alike, and each tree has its own numba cache (per
numba target) and its own stream cache (an encoder change re-encodes; the stream does not
depend on the target, so a second call with ``--scratch`` and another ``NUMBA_CPU_NAME``
reuses it). ``--tree`` names an existing checkout of the baseline instead (its numba cache then
survives between calls); ``--seed-cache`` copies the streams a tree's scenarios need from another
cache (an encoder cache is keyed by content, so a stream found there is the one the tree would
encode) before the first run. A first, untimed run per tree and case encodes the stream, builds the ground
truth and compiles the kernels; the timed runs then find everything cached, as every cell of
a policy study after the first does. Each child checks that it imported vegasim from its own
tree.

Printed per case: medians of the child's CPU seconds (user + system, from ``getrusage``) and
wall seconds, and of every ``wall`` key of summary.json (the run's own phases: decode,
render, metrics, fresh images, ground truth, setup), for both trees, and their ratio
(baseline / today: above 1 is faster today).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vegasim.machine import machine_line

ROOT = Path(__file__).resolve().parent.parent
BASELINE = "25e61f8"  # main before the host-independence and run-cost work (2026-12-17)

CASES = {
    # The quickstart of the demo on the S24 (all three processors), rendered and scored.
    "quickstart": ("quickstart", {}),
    # Court as shipped, a 6DoF orbit, rendered and scored.
    "court": ("court", {}),
    # Court's first second (30 frames): the same scene, Gaussians and resolution, on a stream
    # each tree encodes in a fifth of the time (the baseline's whole court stream takes its
    # encoder about 20 minutes of wall on 2 cores).
    "court-cut": ("court", {"scene.frames": 30}),
}

CHILD = r"""
import json, sys, time
import vegasim
from vegasim.run import run_scenario
name, over, out = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
r = run_scenario(name, overrides=over, out=out)
print("RESULT " + json.dumps({"wall": r.summary["wall"], "psnr_mean": r.summary.get("psnr_mean"),
                              "frames_shown": r.summary["frames_shown"], "package": vegasim.__file__}))
"""


def _worktree(rev: str, parent: Path) -> Path:
    tree = parent / f"tree-{rev}"
    p = subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev],
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        raise SystemExit(f"git worktree add {rev} failed: {p.stderr.strip()}")
    return tree


SEED = r"""
import json, shutil, sys
from pathlib import Path
from vegasim.codec.encoder import stream_key
from vegasim.scenario import load_scenario
from vegasim.scene import build_scene
src, dst = Path(sys.argv[1]), Path(sys.argv[2])
for name in sys.argv[3:]:
    sc = load_scenario(name, {})
    key = stream_key(sc, build_scene(sc), "vega")
    for d in (src / "streams").glob(f"{name}-vega-{key}"):
        if not (dst / "streams" / d.name).exists():
            shutil.copytree(d, dst / "streams" / d.name)
            print("seeded", d.name)
"""


def _seed(tree: Path, src: Path, caches: Path, names: list[str]) -> None:
    """Copy the streams of ``names`` that ``tree`` would encode from cache ``src``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    dst = caches / "vegasim"
    (dst / "streams").mkdir(parents=True, exist_ok=True)
    p = subprocess.run(
        [sys.executable, "-c", SEED, str(src), str(dst), *names],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        raise SystemExit(f"{tree.name}: seeding the stream cache failed:\n{p.stderr[-2000:]}")
    for line in p.stdout.splitlines():
        print(f"{tree.name}: {line}", flush=True)


def _run(tree: Path, case: str, caches: Path, target: str, out: Path) -> dict:
    name, over = CASES[case]
    env = dict(
        os.environ,
        PYTHONPATH=str(tree),
        VEGASIM_CACHE=str(caches / "vegasim"),
        NUMBA_CACHE_DIR=str(caches / f"numba-{target}"),
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(
        [sys.executable, "-c", CHILD, name, json.dumps(over), str(out)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"{tree.name} {case}: the run failed:\n{p.stderr[-3000:]}")
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith("RESULT "))
    res = json.loads(line[len("RESULT ") :])
    if not Path(res.pop("package")).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(
            f"{tree}: the child imported vegasim from elsewhere; is PYTHONPATH honoured?"
        )
    res["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    res["process_wall_s"] = wall
    res["load"] = os.getloadavg()[0]
    return res


def _table(case: str, runs: dict[str, list[dict]]) -> None:
    keys = ["cpu_s", "process_wall_s"] + sorted(
        k
        for k, v in runs["today"][0]["wall"].items()
        if isinstance(v, (int, float)) and k.endswith("_s")
    )

    def med(tree: str, k: str) -> float:
        vals = [r[k] if k in r else r["wall"].get(k, float("nan")) for r in runs[tree]]
        return statistics.median(vals)

    print(
        f"\n{case}: {runs['today'][0]['frames_shown']} frames shown; PSNR today "
        f"{runs['today'][0]['psnr_mean']:.2f} dB, baseline {runs['baseline'][0]['psnr_mean']:.2f} dB"
    )
    loads = [r["load"] for rs in runs.values() for r in rs]
    print(f"load average over the timed runs: {min(loads):.1f} to {max(loads):.1f}")
    print(f"{'phase (median s)':34s} {'baseline':>10s} {'today':>10s} {'ratio':>7s}")
    for k in keys:
        b, t = med("baseline", k), med("today", k)
        ratio = b / t if t > 0 else float("nan")
        print(f"{k:34s} {b:10.3f} {t:10.3f} {ratio:7.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--cases", default="quickstart,court", help=f"comma-separated: {', '.join(CASES)}"
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", default=BASELINE, help="the commit to compare with")
    ap.add_argument(
        "--scratch", help="folder for the caches and runs, kept (default: a temporary one)"
    )
    ap.add_argument("--tree", help="an existing checkout of the baseline (default: a new worktree)")
    ap.add_argument(
        "--today",
        help="a checkout to measure as today (default: this tree, uncommitted edits and all; "
        "a worktree of HEAD keeps others' work in progress out)",
    )
    ap.add_argument(
        "--seed-cache", help="a vegasim cache to copy the trees' streams from (if it has them)"
    )
    a = ap.parse_args()
    print(machine_line(), flush=True)
    cases = a.cases.split(",")
    for case in cases:
        if case not in CASES:
            raise SystemExit(f"unknown case {case!r}; cases: {', '.join(CASES)}")
    scratch = Path(a.scratch) if a.scratch else Path(tempfile.mkdtemp(prefix="vegasim-runbench-"))
    scratch.mkdir(parents=True, exist_ok=True)
    target = os.environ.get("NUMBA_CPU_NAME", "host")
    if a.tree:
        base = Path(a.tree).resolve()
    else:
        base = _worktree(a.baseline, Path(tempfile.mkdtemp(prefix="vegasim-baseline-")))
    trees = {"baseline": base, "today": Path(a.today).resolve() if a.today else ROOT}
    caches = {k: scratch / k for k in trees}
    if a.seed_cache:
        for k, tree in trees.items():
            _seed(tree, Path(a.seed_cache).expanduser(), caches[k], [CASES[c][0] for c in cases])
    tag = f"{target}-{os.getpid()}"
    try:
        for case in a.cases.split(","):
            for k, tree in trees.items():  # untimed: encode, ground truth, kernels
                print(f"{case}: warming {k} ({tree}), load {os.getloadavg()[0]:.1f}", flush=True)
                _run(tree, case, caches[k], target, scratch / f"{case}-{k}-{tag}-warm")
            runs: dict[str, list[dict]] = {k: [] for k in trees}
            for i in range(a.repeats):
                for k, tree in trees.items() if i % 2 == 0 else reversed(list(trees.items())):
                    r = _run(tree, case, caches[k], target, scratch / f"{case}-{k}-{tag}-{i}")
                    runs[k].append(r)
                    print(f"{case} {k} run {i + 1}: " + json.dumps(r), flush=True)
                print(
                    f"{case}: repeat {i + 1} of {a.repeats} done, load {os.getloadavg()[0]:.1f}",
                    flush=True,
                )
                if i + 1 < a.repeats:  # what there is so far, should the machine run out of time
                    _table(case, runs)
            _table(case, runs)
    finally:
        if not a.tree:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                capture_output=True,
            )
            shutil.rmtree(base.parent, ignore_errors=True)
        if not a.scratch:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
