"""The records a run produces, frozen and with units in their names.

One :class:`FrameRecord` per shown frame (a row of frames.csv), one :class:`ObjectRecord`
per frame and object (a row of objects.csv), one :class:`Quality` per rendered frame. ``None``
means "not measured" (a timeline-only run has no quality; a processor the configuration
lacks has no budget).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from operator import attrgetter
from types import MappingProxyType
from typing import Any

from ..errors import UserError


@dataclass(frozen=True, slots=True)
class Quality:
    """Image quality of one shown frame against the ground truth (docs/player.md).

    ``psnr_fresh_db`` etc. are those of the all-computed image (every visible object decoded
    fresh at this frame and view): the encoder's own loss. Present on the frames the run
    measures it on (``output.fresh_every``), else None. ``object_mse`` maps object id to its
    mean squared error over the pixels it dominates in ground truth; ``object_share`` to its
    share of the image's MSE (its squared error summed over those pixels, over all pixels:
    the shares add up to the image MSE of the dominated pixels).
    """

    psnr_db: float
    ssim: float
    delta_e2000: float
    tile_pairs_real: int
    object_mse: Mapping[int, float]
    object_share: Mapping[int, float] = field(default_factory=lambda: MappingProxyType({}))
    psnr_fresh_db: float | None = None
    ssim_fresh: float | None = None
    delta_e2000_fresh: float | None = None
    wall_render_ms: float = 0.0


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """One shown frame (times are simulated ns since the run's start).

    The per-processor figures are mappings by processor name (frames.csv spreads them into
    one column each: :class:`FrameColumns`): ``objects_on`` the objects computed there and
    ``budget_ms`` / ``planned_ms`` the policy's budget and planned estimate there, for every
    processor a policy could place an object on (None where this configuration does not let
    it); ``busy_ms`` the time every processor of the device spent on this frame's tasks."""

    frame: int
    video_frame: int
    gov: int
    start_ns: int
    decide_ns: int
    end_ns: int
    display_ns: int
    latency_ms: float
    motion_to_photon_ms: float
    deadline_met: bool
    stall_before_ms: float
    objects_visible: int
    objects_computed: int
    objects_reused: int
    objects_culled: int
    objects_undrawn: int
    gov_switch: bool
    fixed_ms: float
    gaussians_drawn: int
    tile_pairs_est: float
    buffer_s: float
    objects_on: Mapping[str, int]
    budget_ms: Mapping[str, float | None]
    planned_ms: Mapping[str, float | None]
    busy_ms: Mapping[str, float]
    tile_pairs_real: int | None = None
    psnr_db: float | None = None
    ssim: float | None = None
    delta_e2000: float | None = None
    psnr_fresh_db: float | None = None
    ssim_fresh: float | None = None
    delta_e2000_fresh: float | None = None


@dataclass(frozen=True, slots=True)
class ObjectRecord:
    """One object in one shown frame. ``state``: ``cpu``/``gpu`` (computed there), ``reuse``
    (drawn with its last results), ``undrawn`` (visible, no results yet, not computed) or
    ``culled``."""

    frame: int
    video_frame: int
    object: int
    state: str
    visible: bool
    prio: float | None
    dyn: float
    prox: float | None
    age: int | None
    gaussians: int
    distance: float
    est_ms: float | None
    mse: float | None = None


_PER_PROCESSOR = {
    "objects_on": "objects_{}",
    "budget_ms": "budget_{}_ms",
    "planned_ms": "planned_{}_ms",
    "busy_ms": "busy_{}_ms",
}
# frames.csv's column order: the scalar fields, with each per-processor mapping spread at its
# place (one column per processor: "placed" ones, or "all" of the device).
_FRAME_LAYOUT: tuple[str | tuple[str, str], ...] = (
    "frame",
    "video_frame",
    "gov",
    "start_ns",
    "decide_ns",
    "end_ns",
    "display_ns",
    "latency_ms",
    "motion_to_photon_ms",
    "deadline_met",
    "stall_before_ms",
    "objects_visible",
    "objects_computed",
    ("objects_on", "placed"),
    "objects_reused",
    "objects_culled",
    "objects_undrawn",
    "gov_switch",
    ("budget_ms", "placed"),
    ("planned_ms", "placed"),
    "fixed_ms",
    ("busy_ms", "all"),
    "gaussians_drawn",
    "tile_pairs_est",
    "buffer_s",
    "tile_pairs_real",
    "psnr_db",
    "ssim",
    "delta_e2000",
    "psnr_fresh_db",
    "ssim_fresh",
    "delta_e2000_fresh",
)


class FrameColumns:
    """frames.csv's columns for a device: ``placed`` are the processors a policy could
    place an object on, ``processors`` all of the device's (both in the profile's order;
    :func:`vegasim.playback.pipeline.record_processors`). The shipped profiles give today's
    names (:data:`FRAME_COLUMNS`): objects_cpu, budget_gpu_ms, busy_npu_ms and so on."""

    __slots__ = ("names", "getters")

    def __init__(self, placed: Sequence[str], processors: Sequence[str]) -> None:
        names: list[str] = []
        get: list[Callable[[FrameRecord], Any]] = []
        for item in _FRAME_LAYOUT:
            if isinstance(item, str):
                names.append(item)
                get.append(attrgetter(item))
                continue
            attr, which = item
            for p in placed if which == "placed" else processors:
                names.append(_PER_PROCESSOR[attr].format(p))
                get.append(_per_processor(attr, p))
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise UserError(
                f"processor names give frames.csv the column {dup[0]!r} twice",
                where="device profile",
            )
        self.names: tuple[str, ...] = tuple(names)
        self.getters: tuple[Callable[[FrameRecord], Any], ...] = tuple(get)
        """One function per column: a record's value there."""

    def row(self, rec: FrameRecord) -> list[Any]:
        """``rec``'s values in column order."""
        return [g(rec) for g in self.getters]

    def value(self, rec: FrameRecord, column: str) -> Any:
        """One column's value of ``rec``."""
        return self.getters[self.names.index(column)](rec)


def _per_processor(attr: str, proc: str) -> Callable[[FrameRecord], Any]:
    def get(rec: FrameRecord) -> Any:
        return getattr(rec, attr).get(proc)

    return get


SHIPPED_COLUMNS = FrameColumns(("cpu", "gpu"), ("cpu", "gpu", "npu"))
"""The columns of the shipped profiles (CPU, GPU and NPU; objects placed on CPU or GPU)."""
FRAME_COLUMNS: tuple[str, ...] = SHIPPED_COLUMNS.names
OBJECT_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(ObjectRecord))
