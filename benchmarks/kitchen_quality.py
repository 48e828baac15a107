"""Quality of vega and random on a whole encoded kitchen stream, kitchen-seated, galaxy-s24
(vega also on the CPU alone): PSNR, the all-fresh PSNR, objects computed, deadlines, FPS.

    python benchmarks/kitchen_quality.py STREAM_FOLDER    # a 300-frame `vegasim encode kitchen`

Each run renders all 300 frames at 1352x1014 against the uncompressed scene (about 4 minutes
a run on 2 cores once the ground truth is cached). One JSON line per run.
"""

import json
import sys
import tempfile
import time
from pathlib import Path

from vegasim.codec.container import StreamReader
from vegasim.machine import machine_line
from vegasim.run import run_scenario


def main() -> None:
    print(machine_line(), flush=True)
    stream = StreamReader(sys.argv[1])
    for pol, cfg in (("vega", "cpu+gpu+npu"), ("random", "cpu+gpu+npu"), ("vega", "cpu")):
        over = {
            "network.trace": "traces/bw-constant-2000.csv",
            "player.vsync_hz": 60.0,
            "player.policy": pol,
            "device.name": "galaxy-s24",
            "device.config": cfg,
            "viewpoint.trace": "traces/kitchen-seated.csv",
            "output.trace": False,
        }
        t = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            r = run_scenario("kitchen", overrides=over, out=Path(d) / "r", stream=stream)
        s = r.summary
        print(
            json.dumps(
                {
                    "policy": pol,
                    "config": cfg,
                    "psnr": s["psnr_mean"],
                    "fresh": s["psnr_fresh_mean"],
                    "objects": s["objects_computed_mean"],
                    "deadlines": s["deadline_met_ratio"],
                    "fps": s["fps"],
                    "wall_s": round(time.perf_counter() - t, 1),
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
