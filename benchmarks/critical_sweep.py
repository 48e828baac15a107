"""Deadlines met and objects computed by ``critical`` for a few (quantile, floor_margin)
settings against ``vega``, on the kitchen stream's timeline (no rendering).

    python benchmarks/critical_sweep.py STREAM_FOLDER

Prints one line per (setting, device, seed): quantile, floor_margin, device, seed, deadline
met ratio, objects computed per frame. ``vega`` is the row with ``None`` settings.
"""

import sys
from pathlib import Path

from vegasim.machine import machine_line

sys.path.insert(0, str(Path(__file__).resolve().parent))
import player_bench as pb  # noqa: E402

SETTINGS = [(0.95, 0.02), (1.0, 0.02), (0.95, 0.05), (1.0, 0.05), (None, None)]


def main() -> None:
    print(machine_line(), flush=True)
    pb.STREAM = sys.argv[1]
    for q, fm in SETTINGS:
        for dev in ("galaxy-s24", "galaxy-s25"):
            for seed in (0, 1):
                ov = {
                    "network.trace": "traces/bw-constant-2000.csv",
                    "device.name": dev,
                    "seed": seed,
                    "player.policy": "vega" if q is None else "critical",
                }
                if q is not None:
                    ov["player.policy_params"] = {"quantile": q, "floor_margin": fm}
                sc, layout, cams, _, _ = pb._content("kitchen", False, ov)
                _, eng = pb._engine_once(sc, layout, cams)
                n = eng.frames_shown
                print(
                    q,
                    fm,
                    dev,
                    seed,
                    round(eng.deadlines_met / n, 3),
                    round(eng.computed_sum / n, 1),
                    flush=True,
                )


if __name__ == "__main__":
    main()
