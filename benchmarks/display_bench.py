"""What quality as displayed costs, and what sampling its refreshes changes.

    python benchmarks/display_bench.py [--scenario quickstart] [--policies vega,random]
        [--strides 1,2,4] [--set KEY=VALUE ...]

For each stride (``output.display_stride``) it plays the scenario once per policy with a
ground-truth cache of its own (cold: the first policy renders the display truth, the next
ones read what it left, as a ``vegasim compare`` grid does), through the user's stream cache
(no encoding when the stream is there). Printed per run: the host seconds the display took
(``wall.wall_display_s``: truth renders, reads and the fused scores), the run's own seconds
(``wall.wall_run_s``, which include them), the process CPU seconds of the whole run, the
display truth rendered and read, and the display means. Then, from each policy's stride-1 displays.csv, the means every offset of
every stride would have given (a stride-k sample is the stride-1 rows with
``j % k == 0``), so the sampling error can be read without more runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path


def _isolated_truth(root: Path) -> None:
    """A cache root whose streams and layouts are the user's, its ground truth its own."""
    user = Path(os.environ.get("VEGASIM_CACHE") or Path.home() / ".cache" / "vegasim")
    root.mkdir(parents=True, exist_ok=True)
    for kind in ("streams", "layouts"):
        (user / kind).mkdir(parents=True, exist_ok=True)
        (root / kind).symlink_to(user / kind)
    os.environ["VEGASIM_CACHE"] = str(root)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="quickstart")
    ap.add_argument("--policies", default="vega,random")
    ap.add_argument("--strides", default="1,2,4")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()

    from vegasim import _jit  # noqa: F401  (numba's cache stays the user's)
    from vegasim.machine import machine_line
    from vegasim.scenario import parse_override

    overrides = dict(parse_override(s) for s in args.set)
    overrides.setdefault("output.trace", False)
    policies = args.policies.split(",")
    strides = [int(s) for s in args.strides.split(",")]
    print(machine_line())
    tmp = Path(tempfile.mkdtemp(prefix="display-bench-"))
    base_cache = os.environ.get("VEGASIM_CACHE")
    csvs: dict[str, Path] = {}
    print(
        "stride policy  display_s run_s  cpu_s  truth_rendered truth_read scored  "
        "psnr_disp psnr_frame age_ms"
    )
    for k in strides:
        if base_cache is None:
            os.environ.pop("VEGASIM_CACHE", None)
        else:
            os.environ["VEGASIM_CACHE"] = base_cache
        _isolated_truth(tmp / f"cache-{k}")
        from vegasim.run import run_scenario

        for pol in policies:
            out = tmp / f"s{k}-{pol}"
            cpu = time.process_time()
            r = run_scenario(
                args.scenario,
                overrides={**overrides, "player.policy": pol, "output.display_stride": k},
                out=out,
            )
            cpu = time.process_time() - cpu
            s, w = r.summary, r.summary["wall"]
            print(
                f"{k:6d} {pol:7s} {w['wall_display_s']:9.2f} {w['wall_run_s']:6.2f} {cpu:6.1f} "
                f"{w['wall_display_ground_truth_misses']:14d} "
                f"{w['wall_display_ground_truth_hits']:10d} {s['displays_scored']:6d}  "
                f"{s['psnr_display_mean']:9.3f} {s['psnr_mean']:10.3f} "
                f"{s['display_age_mean_ms']:6.2f}"
            )
            if k == 1:
                csvs[pol] = out / "displays.csv"
    if not csvs:
        return
    import pandas as pd

    print("\nfrom the stride-1 rows: mean displayed PSNR of each sample (offset 0 .. k-1)")
    hz = None
    for pol, path in csvs.items():
        d = pd.read_csv(path)
        if hz is None:
            hz = 1e9 / statistics.median(d.time_ns.diff().dropna())
        j = (d.time_ns * hz / 1e9).round().astype(int)
        full = d.psnr_db.mean()
        for k in strides:
            means = [d.psnr_db[j % k == o].mean() for o in range(k)]
            spread = max(means) - min(means)
            print(
                f"{pol:7s} stride {k}: "
                + " ".join(f"{m:.3f}" for m in means)
                + f"  (all refreshes {full:.3f}; spread {spread:.3f} dB)"
            )


if __name__ == "__main__":
    main()
