"""Run directories read back for reports and views (layout: docs/outputs.md).

:func:`load_run` checks that the files a report needs are there and says in one line which
are missing (a :class:`~vegasim.errors.UserError`: exit code 2 on the command line).
:func:`load_slices` turns trace.json's complete slices into a table: one row per task run on
a processor lane (and per frame, per chunk download, per stall), times in ms.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from ..errors import UserError

RUN_FILES: tuple[str, ...] = ("summary.json", "frames.csv", "objects.csv")
"""What every run directory holds (trace.json too unless ``output.trace = false``)."""

FRAME_IMAGE = "{frame:05d}-{kind}.png"
"""Saved images under ``frames/``: kind ``render``, ``truth`` or ``fresh`` (all computed)."""


def check_run_dir(path: str | Path, need: Sequence[str] = RUN_FILES) -> Path:
    """``path`` as a run directory holding ``need``; else a one-line UserError naming what is missing."""
    d = Path(path)
    if not d.is_dir():
        raise UserError(
            "no such run directory" if not d.exists() else "not a directory", where=str(d)
        )
    missing = [n for n in need if not (d / n).is_file()]
    if missing:
        raise UserError(f"not a complete run directory: missing {', '.join(missing)}", where=str(d))
    return d


@dataclass
class Run:
    """One finished run: its summary and tables (loaded on first use)."""

    path: Path
    summary: dict[str, Any]
    labels: dict[str, Any] = field(default_factory=dict)
    """Grid coordinates (policy, device, config, seed, trace), from the compare grid or the summary."""

    @cached_property
    def frames(self):  # -> pandas.DataFrame
        import pandas as pd

        return pd.read_csv(self.path / "frames.csv")

    @cached_property
    def displays(self):  # -> pandas.DataFrame | None
        """displays.csv (one row per scored display refresh), None where the run has none
        (timeline-only runs, older runs)."""
        import pandas as pd

        p = self.path / "displays.csv"
        return pd.read_csv(p) if p.is_file() else None

    @cached_property
    def objects(self):  # -> pandas.DataFrame
        import pandas as pd

        return pd.read_csv(self.path / "objects.csv")

    @cached_property
    def scenario(self) -> dict[str, Any] | None:
        """The resolved scenario the run played (scenario.json), or None for older runs."""
        p = self.path / "scenario.json"
        return json.loads(p.read_text()) if p.is_file() else None

    @property
    def fps_video(self) -> float:
        """The video's frame rate (for video time = video_frame / fps)."""
        sc = self.scenario
        return float(sc["scene"]["fps"]) if sc else 30.0

    @property
    def policy(self) -> str:
        return str(self.labels.get("policy", self.summary.get("policy")))

    @property
    def device(self) -> str:
        return str(self.labels.get("device", self.summary.get("device")))

    @property
    def config(self) -> str:
        return str(self.labels.get("config", self.summary.get("config")))

    @property
    def period_ms(self) -> float:
        return 1e3 / float(self.summary.get("target_fps") or 30.0)

    def image_path(self, frame: int, kind: str) -> Path:
        return self.path / "frames" / FRAME_IMAGE.format(frame=frame, kind=kind)

    def saved_frames(self) -> list[int]:
        """Shown frames whose render and truth images were saved."""
        d = self.path / "frames"
        if not d.is_dir():
            return []
        out = []
        for p in sorted(d.glob("*-render.png")):
            k = int(p.name.split("-")[0])
            if self.image_path(k, "truth").is_file():
                out.append(k)
        return out

    @cached_property
    def slices(self):  # -> pandas.DataFrame
        return load_slices(self.path / "trace.json")

    def object_names(self) -> dict[int, str]:
        """Object id -> name, as the run's summary recorded them from its stream."""
        return {int(k): str(v) for k, v in (self.summary.get("object_names") or {}).items()}


def load_run(
    path: str | Path, labels: dict[str, Any] | None = None, need: Sequence[str] = RUN_FILES
) -> Run:
    """A run directory read back (see :func:`check_run_dir` for what a bad one raises)."""
    d = check_run_dir(path, need)
    try:
        summary = json.loads((d / "summary.json").read_text())
    except json.JSONDecodeError as e:
        raise UserError(f"summary.json is not valid JSON ({e})", where=str(d)) from None
    return Run(d, summary, dict(labels or {}))


def load_slices(path: str | Path):  # -> pandas.DataFrame
    """trace.json's complete slices (``"ph": "X"``) as a table.

    Columns: ``track`` (lane name, ``frames``, ``network``, ``player``), ``name`` (task name,
    ``frame K``, ``chunk …``, ``stall``), ``cat``, ``start_ms``, ``end_ms``, ``frame``,
    ``object``, ``gaussians`` (-1 where the slice has none), ``video_frame``, ``deadline_met``
    (frame slices)."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise UserError(
            "missing trace.json (the run had output.trace = false?)", where=str(p.parent)
        )
    try:
        data = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise UserError(f"trace.json is not valid JSON ({e})", where=str(p.parent)) from None
    events = data["traceEvents"] if isinstance(data, dict) else data
    names: dict[int, str] = {}
    rows = []
    for ev in events:
        ph = ev.get("ph")
        if ph == "M" and ev.get("name") == "thread_name":
            names[int(ev["tid"])] = str(ev["args"]["name"])
        elif ph == "X":
            a = ev.get("args") or {}
            ts = float(ev["ts"]) / 1e3
            rows.append(
                (
                    int(ev["tid"]),
                    ev["name"],
                    ev.get("cat", ""),
                    ts,
                    ts + float(ev["dur"]) / 1e3,
                    int(a.get("frame", -1)),
                    int(a.get("object", -1)),
                    int(a.get("gaussians", -1)),
                    int(a.get("video_frame", -1)),
                    a.get("deadline_met"),
                )
            )
    df = pd.DataFrame(
        rows,
        columns=[
            "tid",
            "name",
            "cat",
            "start_ms",
            "end_ms",
            "frame",
            "object",
            "gaussians",
            "video_frame",
            "deadline_met",
        ],
    )
    df.insert(0, "track", df.pop("tid").map(names).fillna("?"))
    return df


LANE_ORDER = ("cpu", "gpu", "npu")


def lane_tracks(slices) -> list[str]:
    """Processor lane tracks in display order (cpu, cpu.1, …, gpu, npu)."""
    tracks = [t for t in slices["track"].unique() if t.split(".")[0] in LANE_ORDER]

    def key(t: str) -> tuple[int, int]:
        base, _, lane = t.partition(".")
        return LANE_ORDER.index(base), int(lane or 0)

    return sorted(tracks, key=key)


@dataclass
class Group:
    """The replicates (seeds × viewpoint traces) of one (policy, device, config) cell."""

    policy: str
    device: str
    config: str
    runs: list[Run]

    @property
    def cell(self) -> tuple[str, str]:
        """The (device, config) column this group belongs to."""
        return self.device, self.config

    def values(self, key: str) -> list[Any]:
        """``summary[key]`` of every replicate (dotted keys reach nested tables: ``utilisation.gpu``)."""
        out = []
        for r in self.runs:
            v: Any = r.summary
            for part in key.split("."):
                v = v.get(part) if isinstance(v, dict) else None
            out.append(v)
        return out


def group_runs(runs: Sequence[Run]) -> list[Group]:
    """Runs grouped by (policy, device, config), in first-seen order (the grid's order)."""
    groups: dict[tuple[str, str, str], Group] = {}
    for r in runs:
        k = (r.policy, r.device, r.config)
        if k not in groups:
            groups[k] = Group(*k, [])
        groups[k].runs.append(r)
    return list(groups.values())


def cells_of(groups: Sequence[Group]) -> list[tuple[str, str]]:
    """Distinct (device, config) columns in first-seen order."""
    seen: dict[tuple[str, str], None] = {}
    for g in groups:
        seen.setdefault(g.cell, None)
    return list(seen)


def policies_of(groups: Sequence[Group]) -> list[str]:
    seen: dict[str, None] = {}
    for g in groups:
        seen.setdefault(g.policy, None)
    return list(seen)


def cell_label(cell: tuple[str, str], all_cells: Sequence[tuple[str, str]]) -> str:
    """``galaxy-s24`` or, when configurations vary, ``galaxy-s24 (cpu+gpu)``."""
    configs = {c for _, c in all_cells}
    return cell[0] if len(configs) == 1 else f"{cell[0]} ({cell[1]})"
