"""What ``vegasim viz`` reads from a run directory, and what it rebuilds.

A run directory (docs/outputs.md) holds scenario.json, the resolved scenario the run played;
from it the view rebuilds the scene (its Gaussians per video frame, the same source the
encoder read: a preset or the PLY files it names) and the viewpoint trace. The camera of
shown frame ``k`` is the trace's pose at the frame's start, ``(start_ns − t0) / 1e9`` s after
playback started (``t0`` is summary.json's ``startup_ms``), exactly as the player took it.
Object states and priorities come from objects.csv; each object's box is the bounding box of
its Gaussians in the frame shown (the culling test used the stream's per-frame boxes, which
the encoder takes from the same Gaussians).

A run directory may have been cut short (a full disk, a copy interrupted): :func:`check_tables`
reads frames.csv and objects.csv as complete tables (the last line ended, the columns the views
read present, numeric and filled, shown frames strictly increasing) or says in one line which
file is damaged and how, before any view trips over a half row.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from ..report.runs import Run, check_run_dir, load_run

VIZ_FILES = ("summary.json", "frames.csv", "objects.csv", "scenario.json")
FRAME_COLUMNS = (
    "frame",
    "video_frame",
    "start_ns",
    "end_ns",
    "display_ns",
    "latency_ms",
    "deadline_met",
)
"""The frames.csv columns the views read; every row has them filled."""
OBJECT_COLUMNS = ("frame", "object", "state")
"""The objects.csv columns the views read (``prio`` may be empty: culled objects have none)."""


def check_tables(run: Run) -> None:
    """frames.csv and objects.csv of ``run`` loaded and complete (see the module docstring);
    else a one-line :class:`UserError` naming the file."""
    import pandas as pd

    for name, attr, cols in (
        ("frames.csv", "frames", FRAME_COLUMNS),
        ("objects.csv", "objects", OBJECT_COLUMNS),
    ):
        path = run.path / name
        where = str(path)
        with open(path, "rb") as f:
            size = f.seek(0, 2)
            if size == 0:
                raise UserError("is empty (the run was cut short?)", where=where)
            f.seek(size - 1)
            if f.read(1) != b"\n":
                raise UserError(
                    "is truncated: its last line is incomplete (the run was cut short?)",
                    where=where,
                )
        try:
            df = getattr(run, attr)
        except (
            pd.errors.ParserError,
            pd.errors.EmptyDataError,
            UnicodeDecodeError,
            ValueError,
        ) as e:
            raise UserError(
                f"is not a readable CSV table ({str(e).splitlines()[0] if str(e) else e})",
                where=where,
            ) from None
        missing = [c for c in cols if c not in df.columns]
        if missing:
            raise UserError(
                f"has no column {missing[0]!r} (not a vegasim run table, or truncated)", where=where
            )
        if not len(df):
            raise UserError("has no rows (no frame was shown)", where=where)
        for c in cols:
            if c == "state":
                ok = df[c].notna().all()
            elif c == "deadline_met":
                ok = df[c].dtype == bool
            else:
                ok = df[c].dtype.kind in "iuf" and bool(
                    np.isfinite(df[c].to_numpy(np.float64)).all()
                )
            if not ok:
                raise UserError(
                    f"column {c!r} has empty or non-numeric values (a damaged row?)", where=where
                )
        if attr == "frames" and not (np.diff(df["frame"].to_numpy()) > 0).all():
            raise UserError(
                "shown frames are not strictly increasing (a damaged row?)", where=where
            )


SH_C0 = 0.28209479177387814


@dataclass
class FrameState:
    """One shown frame as the view draws it."""

    frame: int
    video_frame: int
    points: np.ndarray  # [N, 3] float32, Gaussian means
    colours: np.ndarray  # [N, 3] uint8, base colour (SH degree 0)
    boxes: dict[int, tuple[np.ndarray, np.ndarray]]  # object -> (lo [3], hi [3])
    states: dict[int, str]  # object -> cpu / gpu / reuse / undrawn / culled
    prio: dict[int, float | None]
    camera: Any  # vegasim.camera.Camera
    trajectory: np.ndarray  # [k + 1, 3] camera centres of shown frames 0..k
    record: dict[str, Any]  # the frame's row of frames.csv


class RunView:
    """A run directory opened for viewing."""

    def __init__(self, run_dir: str | Path) -> None:
        check_run_dir(run_dir, VIZ_FILES)
        self.run: Run = load_run(run_dir, need=VIZ_FILES)
        self.path = self.run.path
        check_tables(self.run)

    @cached_property
    def scenario(self) -> Any:
        from ..scenario import Scenario

        try:
            data = dict(self.run.scenario or {})
        except (ValueError, OSError) as e:  # json.JSONDecodeError is a ValueError
            raise UserError(
                f"scenario.json is not readable JSON ({e})", where=str(self.path)
            ) from None
        try:
            return Scenario.model_validate(data)
        except Exception as e:  # noqa: BLE001 - pydantic's message is long; the first line says it
            raise UserError(
                f"scenario.json does not validate ({str(e).splitlines()[0]})", where=str(self.path)
            ) from None

    @cached_property
    def scene(self) -> Any:
        from ..scene import build_scene

        return build_scene(self.scenario)

    @cached_property
    def trace(self) -> Any:
        from ..player import viewpoint_of

        return viewpoint_of(self.scenario, self.scene)

    @cached_property
    def frames(self):  # -> pandas.DataFrame indexed by shown frame
        return self.run.frames.set_index("frame", drop=False)

    def frame_ids(self) -> list[int]:
        return [int(k) for k in self.frames.index]

    def check_frame(self, k: int) -> int:
        ids = self.frames.index
        if k not in ids:
            raise UserError(
                f"frame {k} was not shown (frames {int(ids.min())}..{int(ids.max())})",
                where="--frame",
            )
        return int(k)

    def camera(self, k: int) -> Any:
        sc = self.scenario
        t0_ns = float(self.run.summary.get("startup_ms") or 0.0) * 1e6
        t = (float(self.frames.loc[k, "start_ns"]) - t0_ns) / 1e9
        return self.trace.camera_at(
            max(0.0, t), sc.render.width, sc.render.height, sc.render.fov_deg
        )

    def state(self, k: int, max_points: int = 200_000) -> FrameState:
        """Everything to draw shown frame ``k`` (at most ``max_points`` points, evenly thinned)."""
        k = self.check_frame(k)
        rec = self.frames.loc[k].to_dict()
        v = int(rec["video_frame"])
        if not 0 <= v < self.scene.n_frames:
            raise UserError(
                f"frames.csv: shown frame {k} plays video frame {v}, but the scene has "
                f"{self.scene.n_frames}",
                where=str(self.path),
            )
        g = self.scene.frame(v)
        step = max(1, int(np.ceil(g.n / max_points)))
        idx = np.arange(0, g.n, step)
        pts = np.asarray(g.means[idx], np.float32)
        rgb = np.clip(g.sh[idx, 0, :] * SH_C0 + 0.5, 0, 1)
        boxes = {}
        for oid, ix in g.object_index.items():
            m = g.means[ix]
            boxes[oid] = (m.min(axis=0), m.max(axis=0))
        o = self.run.objects
        o = o[o["frame"] == k]
        states = {int(r.object): str(r.state) for r in o.itertuples()}
        prio = {
            int(r.object): (None if r.prio != r.prio else float(r.prio)) for r in o.itertuples()
        }
        traj = np.array([self.camera(int(j)).position for j in self.frames.index if j <= k])
        return FrameState(
            k, v, pts, (rgb * 255).astype(np.uint8), boxes, states, prio, self.camera(k), traj, rec
        )

    def object_names(self) -> dict[int, str]:
        try:
            return {o.id: o.name for o in self.scene.objects}
        except Exception:  # noqa: BLE001 - names are decoration; PLY scenes may have none
            return {}
