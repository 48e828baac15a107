"""The records a run produces, frozen and with units in their names (STYLE.md §10).

One :class:`FrameRecord` per shown frame (a row of frames.csv), one :class:`ObjectRecord`
per frame and object (a row of objects.csv), one :class:`Quality` per rendered frame. ``None``
means "not measured" (a timeline-only run has no quality; a processor the configuration
lacks has no budget).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Mapping


@dataclass(frozen=True, slots=True)
class Quality:
    """Image quality of one shown frame against ground truth (DESIGN.md "Ground truth").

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
    """One shown frame (times are simulated ns since the run's start)."""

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
    objects_cpu: int
    objects_gpu: int
    objects_reused: int
    objects_culled: int
    objects_undrawn: int
    gov_switch: bool
    budget_cpu_ms: float | None
    budget_gpu_ms: float | None
    planned_cpu_ms: float | None
    planned_gpu_ms: float | None
    fixed_ms: float
    busy_cpu_ms: float
    busy_gpu_ms: float
    busy_npu_ms: float
    gaussians_drawn: int
    tile_pairs_est: float
    buffer_s: float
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


FRAME_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(FrameRecord))
OBJECT_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(ObjectRecord))
