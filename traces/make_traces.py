"""Regenerate the viewpoint traces shipped for the synthetic presets.

    python traces/make_traces.py            # writes traces/<preset>-<motion>.csv

Each trace is made by a generator of :mod:`vegasim.viewpoint` from fixed parameters and a
fixed seed, so running this again gives the same files byte for byte. The placements follow
the presets' layouts (:mod:`vegasim.scene.synth.presets`): the kitchen viewer stands where a
Neu3D camera would, in front of the island; the court viewer circles the players inside the
dome or sits at the court side. Seated traces turn the head quickly now and then, so objects
leave the view (what the player's culling is for) and come back.

``<preset>-testcam.csv`` is the paper's protocol instead: one fixed, held-out test camera
(the paper scores quality from held-out views of the capture rig, as Neu3D holds out its
centre camera). :func:`test_camera` chooses it from the preset's own training rig
(:mod:`vegasim.scene.rigs`), so that it is no view the encoder trained on: the candidates
are the midpoints between neighbouring rig cameras (each pair of cameras no more than 5%
farther apart than either one's nearest neighbour), at the pair's mean distance from the
point the rig looks at, looking at it with the rig's up and the scenario's field of view; the one chosen
holds the largest share of the dynamic objects' Gaussians inside its image, averaged over
the objects and every third video frame (measured on the preset at scale 0.1: the same
shapes and motions, a tenth of the Gaussians); candidates within 0.01 of the best count as
equal, and of those the one nearest in angle to the rig's mean viewing direction wins (the
middle of a front arc, as Neu3D's held-out camera is). Nothing about quality or policies
enters the choice. The trace is a single sample: the pose is held for the whole run.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vegasim.camera import Camera, rotmat_to_quat
from vegasim.viewpoint import ViewpointTrace, orbit, seated, walk

HERE = Path(__file__).resolve().parent
TEST_CAMERA_PRESETS = ("quickstart", "kitchen", "court")
SELECTION_SCALE = 0.1  # the preset's Gaussian counts when the test camera is chosen
FRAME_STRIDE = 3  # every third video frame
TIE = 0.01  # shares this close to the best count as equal


def traces() -> dict[str, ViewpointTrace]:
    """File name -> trace."""
    return {
        # quickstart (3 s): a slow pan over 100 degrees in front of the table at standing eye
        # height (the room's back wall is too close for a full circle).
        "quickstart-orbit.csv": orbit(
            (0.0, 0.85, -0.8), 2.2, 0.6, 10.8, 3.0, start_deg=-50.0, target=(0.0, 1.0, -0.8)
        ),
        # kitchen (10 s): seated in front of the island, and a stroll across the front.
        "kitchen-seated.csv": seated(
            (0.1, 1.25, 1.6),
            (0.1, 1.05, -1.0),
            10.0,
            seed=1,
            turns_per_min=9.0,
            turn_deg=(55.0, 100.0),
        ),
        "kitchen-walk.csv": walk(
            [
                (2.0, 1.6, 2.3),
                (1.2, 1.6, 1.35),
                (0.0, 1.6, 1.05),
                (-1.0, 1.6, 1.2),
                (-1.5, 1.6, 2.0),
            ],
            0.5,
            look_at=(0.0, 1.1, -1.0),
            look_weight=0.65,
            seed=2,
        ),
        # court (5 s): circling the players, and seated at the court side.
        "court-orbit.csv": orbit((0.0, 1.0, 0.0), 3.9, 0.8, 14.0, 5.0, start_deg=20.0),
        "court-seated.csv": seated(
            (3.6, 1.3, 1.2), (0.0, 0.9, 0.0), 5.0, seed=3, turns_per_min=8.0, turn_deg=(45.0, 80.0)
        ),
    }


def look_point(cams: Sequence[Camera]) -> np.ndarray:
    """The point nearest (least squares) to every camera's optical axis: where a rig looks."""
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for c in cams:
        m = np.eye(3) - np.outer(c.forward, c.forward)
        a += m
        b += m @ c.position
    return np.linalg.solve(a, b)


def held_out_candidates(
    cams: Sequence[Camera], width: int, height: int, fov_deg: float
) -> list[tuple[str, Camera]]:
    """(label, camera) halfway between each pair of neighbouring rig cameras (see the module
    docstring), with the horizontal field of view the player will show it with: held out
    from the rig by construction."""
    centre = look_point(cams)
    up = -np.mean([c.rotation[:, 1] for c in cams], axis=0)  # camera y is image-down
    up /= np.linalg.norm(up)
    pos = np.array([c.position for c in cams])
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    nearest = dist.min(axis=1)
    pairs = sorted(
        {
            (min(i, j), max(i, j))
            for i in range(len(cams))
            for j in map(int, np.flatnonzero(dist[i] <= 1.05 * nearest[i]))
        }
    )
    out = []
    for i, j in pairs:
        a, b = pos[i] - centre, pos[j] - centre
        d = a / np.linalg.norm(a) + b / np.linalg.norm(b)
        eye = centre + d / np.linalg.norm(d) * (np.linalg.norm(a) + np.linalg.norm(b)) / 2
        out.append(
            (
                f"between {cams[i].name} and {cams[j].name}",
                Camera.look_at(eye, centre, width=width, height=height, fov_x_deg=fov_deg, up=up),
            )
        )
    return out


def action_in_view(
    scene: Any, cams: Sequence[Camera], frames: Sequence[int], per_object: int = 200
) -> np.ndarray:
    """[len(cams)] the share of the dynamic objects' Gaussians (up to ``per_object`` of each,
    evenly picked) inside each camera's image, averaged over objects and ``frames``."""
    dyn = [o.id for o in scene.objects if o.role == "dynamic"]
    share = np.zeros((len(cams), len(frames), len(dyn)))
    for f, v in enumerate(frames):
        g = scene.frame(v)
        ix = g.object_index
        for k, oid in enumerate(dyn):
            pts = np.asarray(g.means[ix[oid][:: max(1, len(ix[oid]) // per_object)]], np.float64)
            for c, cam in enumerate(cams):
                q = cam.project(pts)
                share[c, f, k] = np.mean(
                    (q[:, 2] > 0.2)
                    & (q[:, 0] >= 0)
                    & (q[:, 0] < cam.width)
                    & (q[:, 1] >= 0)
                    & (q[:, 1] < cam.height)
                )
    return share.mean(axis=(1, 2))


def test_camera(preset: str) -> tuple[ViewpointTrace, str]:
    """The preset's held-out test camera as a one-sample trace, and how it was chosen."""
    from vegasim.scenario import load_scenario
    from vegasim.scene.synth.presets import build_preset

    r = load_scenario(preset).render
    scene = build_preset(preset, scale=SELECTION_SCALE)
    rig = scene.rig(r.width, r.height)
    cands = held_out_candidates(rig, r.width, r.height, r.fov_deg)
    score = action_in_view(scene, [c for _, c in cands], range(0, scene.n_frames, FRAME_STRIDE))
    centre = look_point(rig)
    mean_dir = np.mean(
        [(c.position - centre) / np.linalg.norm(c.position - centre) for c in rig], axis=0
    )
    mean_dir /= np.linalg.norm(mean_dir)

    def off_middle(cam: Camera) -> float:
        d = (cam.position - centre) / np.linalg.norm(cam.position - centre)
        return math.acos(float(np.clip(d @ mean_dir, -1.0, 1.0)))

    best = float(score.max())
    pick = min(
        (k for k in range(len(cands)) if score[k] >= best - TIE),
        key=lambda k: off_middle(cands[k][1]),
    )
    label, cam = cands[pick]
    snap = lambda x: np.where(np.abs(x) < 1e-12, 0.0, x)[None]  # noqa: E731 - a clean 0 in the CSV, not 1e-18
    tr = ViewpointTrace(
        np.zeros(1), snap(cam.position), snap(rotmat_to_quat(cam.rotation)), source=preset
    )
    return tr, (
        f"{label} of {len(rig)} rig cameras: {score[pick]:.1%} of the moving objects' Gaussians in view "
        f"(best of {len(cands)} candidates {best:.1%})"
    )


def main(out_dir: Path = HERE) -> int:
    for preset in TEST_CAMERA_PRESETS:
        tr, why = test_camera(preset)
        tr.to_csv(out_dir / f"{preset}-testcam.csv")
        sys.stdout.write(f"{preset}-testcam.csv: {why}\n")
    for name, tr in traces().items():
        tr.to_csv(out_dir / name)
        sys.stdout.write(f"{name}: {len(tr)} samples, {tr.duration_s:.2f} s\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
