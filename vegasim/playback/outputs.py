"""The run directory: written under a temporary name, renamed into place when complete.

Layout (docs/player.md lists every column)::

    <run>/summary.json   one JSON object (keys carry their units; ``wall`` keys are host time)
    <run>/frames.csv     one row per shown frame (:class:`~.records.FrameRecord`)
    <run>/objects.csv    one row per frame and object (:class:`~.records.ObjectRecord`)
    <run>/displays.csv   one row per scored display refresh (:data:`DISPLAY_COLUMNS`)
    <run>/trace.json     Chrome Trace Event JSON for Perfetto (``output.trace``)
    <run>/scenario.json  the resolved scenario the run played
    <run>/frames/        rendered and ground-truth PNGs (``--save-frames``)
    <run>/.vegasim-output  the marker saying this folder is a run (:mod:`vegasim.outdir`)

Rows are streamed to disk as the run goes, so memory stays flat over long runs. Nothing in an
existing run directory is ever half-overwritten: the new run is built in a sibling folder
``.<name>.tmp-<pid>-<hex>`` and swapped in by renames only after every file is complete; a
failed run removes its temporary folder and leaves the old directory as it was. Only an
empty folder or a previous run is ever replaced (:func:`vegasim.outdir.check`).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from operator import attrgetter
from pathlib import Path
from typing import Any

from ..outdir import RUN, StagedDir
from .records import OBJECT_COLUMNS, SHIPPED_COLUMNS, FrameColumns, FrameRecord, ObjectRecord


def _cell(v: Any) -> Any:
    """A CSV cell: None and non-finite floats empty, floats rounded to 6 places."""
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(round(v, 6)) if math.isfinite(v) else ""
    return v


def _cells(values: Iterable[Any]) -> list[Any]:
    """``[_cell(v) for v in values]``, inlined (one row per object and frame)."""
    return [
        (repr(round(v, 6)) if v - v == 0.0 else "")
        if isinstance(v, float)
        else ("" if v is None else v)
        for v in values
    ]


class RunDir(StagedDir):
    """A run directory being written (see the module docstring); refuses a target that is
    not empty, absent or a previous run (one-line :class:`~vegasim.errors.UserError`)."""

    def __init__(self, final: str | Path) -> None:
        super().__init__(final, RUN)


class CsvSink:
    """Streams frame and object rows to frames.csv and objects.csv; ``columns`` are the
    device's (:func:`vegasim.playback.pipeline.record_processors`)."""

    def __init__(
        self, frames_path: Path, objects_path: Path, columns: FrameColumns = SHIPPED_COLUMNS
    ) -> None:
        self._ff = open(frames_path, "w", newline="", encoding="utf-8")
        self._of = open(objects_path, "w", newline="", encoding="utf-8")
        self._fw = csv.writer(self._ff, lineterminator="\n")
        self._ow = csv.writer(self._of, lineterminator="\n")
        self._get = columns.getters
        self._object_row = attrgetter(*OBJECT_COLUMNS)
        self._fw.writerow(columns.names)
        self._ow.writerow(OBJECT_COLUMNS)
        self.n_frames = 0

    def frame(self, rec: FrameRecord) -> None:
        self._fw.writerow(_cells([g(rec) for g in self._get]))
        self.n_frames += 1

    def objects(self, recs: list[ObjectRecord]) -> None:
        row = self._object_row
        self._ow.writerows([_cells(row(r)) for r in recs])

    def close(self) -> None:
        self._ff.close()
        self._of.close()


DISPLAY_COLUMNS = (
    "time_ns",
    "media_ns",
    "video_frame",
    "shown_frame",
    "age_ms",
    "psnr_db",
    "ssim",
    "delta_e2000",
)
"""displays.csv: one row per scored refresh (:mod:`.display`): its simulated time, media time
(over loops) and the stream's video frame playing then (as frames.csv's ``video_frame``), the
frame on screen (frames.csv's ``frame``; empty before the first), its age and the scores
against that refresh's truth."""


class DisplayCsv:
    """Streams displays.csv rows as the run goes (memory stays flat over long runs)."""

    def __init__(self, path: Path) -> None:
        self._f = open(path, "w", newline="", encoding="utf-8")
        self._w = csv.writer(self._f, lineterminator="\n")
        self._w.writerow(DISPLAY_COLUMNS)

    def row(self, r: Any, video_frame: int, psnr: float, ssim: float, delta_e: float) -> None:
        """``r``: a :class:`~.display.Refresh`; ``video_frame`` its frame of the stream."""
        age = r.age_ns
        self._w.writerow(
            [
                r.time_ns,
                r.media_ns,
                video_frame,
                _cell(r.shown),
                _cell(None if age is None else age / 1e6),
                _cell(float(psnr)),
                _cell(float(ssim)),
                _cell(float(delta_e)),
            ]
        )

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def write_json(path: Path, data: Mapping[str, Any]) -> dict[str, Any]:
    """Deterministic JSON: keys in insertion order, floats rounded to 6 decimals, NaN as
    null. Returns the data as written."""
    clean: dict[str, Any] = _clean(data)
    path.write_text(json.dumps(clean, indent=2, allow_nan=False) + "\n")
    return clean


def _clean(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, float):
        return round(v, 6) if math.isfinite(v) else None
    if hasattr(v, "item"):  # numpy scalars
        return _clean(v.item())
    return v


def percentiles(values: Sequence[float], qs: Sequence[float] = (50, 95, 99)) -> list[float | None]:
    """Percentiles (linear interpolation, numpy's default), None for an empty list."""
    if not values:
        return [None for _ in qs]
    import numpy as np

    return [float(x) for x in np.percentile(np.asarray(values, float), qs)]
