"""Regenerate the viewpoint traces shipped for the synthetic presets.

    python traces/make_traces.py            # writes traces/<preset>-<motion>.csv

Each trace is made by a generator of :mod:`vegasim.viewpoint` from fixed parameters and a
fixed seed, so running this again gives the same files byte for byte. The placements follow
the presets' layouts (:mod:`vegasim.scene.synth.presets`): the kitchen viewer stands where a
Neu3D camera would, in front of the island; the court viewer circles the players inside the
dome or sits at the court side. Seated traces turn the head quickly now and then, so objects
leave the view (what the player's culling is for) and come back.
"""

from __future__ import annotations

import sys
from pathlib import Path

from vegasim.viewpoint import ViewpointTrace, orbit, seated, walk

HERE = Path(__file__).resolve().parent


def traces() -> dict[str, ViewpointTrace]:
    """File name -> trace."""
    return {
        # quickstart (3 s): a slow pan over 100 degrees in front of the table at standing eye
        # height (the room's back wall is too close for a full circle).
        "quickstart-orbit.csv": orbit((0.0, 0.85, -0.8), 2.2, 0.6, 10.8, 3.0, start_deg=-50.0,
                                      target=(0.0, 1.0, -0.8)),
        # kitchen (10 s): seated in front of the island, and a stroll across the front.
        "kitchen-seated.csv": seated((0.1, 1.25, 1.6), (0.1, 1.05, -1.0), 10.0, seed=1,
                                     turns_per_min=9.0, turn_deg=(55.0, 100.0)),
        "kitchen-walk.csv": walk([(2.0, 1.6, 2.3), (1.2, 1.6, 1.35), (0.0, 1.6, 1.05),
                                  (-1.0, 1.6, 1.2), (-1.5, 1.6, 2.0)], 0.5,
                                 look_at=(0.0, 1.1, -1.0), look_weight=0.65, seed=2),
        # court (5 s): circling the players, and seated at the court side.
        "court-orbit.csv": orbit((0.0, 1.0, 0.0), 3.9, 0.8, 14.0, 5.0, start_deg=20.0),
        "court-seated.csv": seated((3.6, 1.3, 1.2), (0.0, 0.9, 0.0), 5.0, seed=3,
                                   turns_per_min=8.0, turn_deg=(45.0, 80.0)),
    }


def main(out_dir: Path = HERE) -> int:
    for name, tr in traces().items():
        tr.to_csv(out_dir / name)
        sys.stdout.write(f"{name}: {len(tr)} samples, {tr.duration_s:.2f} s\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
