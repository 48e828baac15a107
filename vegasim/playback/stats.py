"""What a run accumulates: its totals for the summary, and what it learns of reuse errors.

:class:`RunStats` is filled as the run goes (start-up, stalls, one :meth:`RunStats.add_frame`
per shown frame) and returned by :meth:`vegasim.playback.engine.Engine.run`;
:func:`vegasim.playback.summary.summarize` reads it, never the engine. It keeps one float
per frame (the latency percentiles need them) and the frame-level quality numbers, so memory
stays small over long runs.

:class:`ReuseErrors` is the one thing the player learns from the images: each object's share
of the image error the last time it was drawn reused and the last time it was computed
(rendering runs only); a policy sees their difference (``ObjectView.reuse_error``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..policies.base import REUSE
from .records import FrameRecord, Quality


@dataclass
class RunStats:
    """A run's totals (times in simulated ns since the run's start)."""

    policy: str | None
    """The policy's ``name`` (None: it has none)."""
    video_frames: int
    """Video frames the run plays: the stream's times ``player.loops``."""
    t0_ns: int | None = None
    """Playback start (None: it never started)."""
    end_ns: int = 0
    """Simulated time when playback ended."""
    stalls: int = 0
    stall_ns: int = 0
    gave_up: bool = False
    frames_shown: int = 0
    last_display_ns: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    mtp_ms: list[float] = field(default_factory=list)
    deadlines_met: int = 0
    computed_sum: int = 0
    prio_sum: float = 0.0
    """Eq. 8's objective summed over shown frames: the priority of every computed object."""
    video_frames_shown: set[int] = field(default_factory=set)
    quality_rows: list[Quality] = field(default_factory=list)
    tile_pairs_est_sum: float = 0.0
    """Estimated tile pairs over the rendered frames (against the real ones in quality_rows)."""
    concealed_govs: set[int] = field(default_factory=set)
    frames_concealed: int = 0
    bytes_downloaded: int = 0

    def add_frame(self, rec: FrameRecord, quality: Quality | None, tile_pairs_est: float) -> None:
        """Count one shown frame; ``tile_pairs_est`` unrounded (the record holds it rounded)."""
        self.frames_shown += 1
        self.last_display_ns = rec.display_ns
        self.latencies_ms.append(rec.latency_ms)
        self.mtp_ms.append(rec.motion_to_photon_ms)
        self.deadlines_met += int(rec.deadline_met)
        self.computed_sum += rec.objects_computed
        self.video_frames_shown.add(rec.video_frame)
        if quality is not None:
            q = quality
            # Only the frame-level numbers are kept (memory stays small over long runs).
            self.quality_rows.append(
                Quality(
                    q.psnr_db,
                    q.ssim,
                    q.delta_e2000,
                    q.tile_pairs_real,
                    {},
                    psnr_fresh_db=q.psnr_fresh_db,
                    ssim_fresh=q.ssim_fresh,
                    delta_e2000_fresh=q.delta_e2000_fresh,
                )
            )
            self.tile_pairs_est_sum += tile_pairs_est


class ReuseErrors:
    """Each object's measured image-error shares: the last when drawn reused, the last when
    computed (``object_ids`` ascending, as in the layout)."""

    __slots__ = ("ids", "reused", "fresh")

    def __init__(self, object_ids: np.ndarray) -> None:
        self.ids = object_ids
        self.reused: list[float | None] = [None] * len(object_ids)
        self.fresh: list[float | None] = [None] * len(object_ids)

    def error(self, i: int) -> float | None:
        """What reusing object ``i`` (an index) cost the image when last measured: its share
        of the image MSE when drawn reused, less its share when last computed (the encoder's
        own error, which computing cannot remove); None until it has been seen reused."""
        r = self.reused[i]
        if r is None:
            return None
        f = self.fresh[i]
        return r if f is None else max(0.0, r - f)

    def learn(self, shares: Mapping[int, float], decision: Mapping[int, str]) -> None:
        """Take one rendered frame's per-object shares (object id -> share) under the
        frame's decision."""
        for oid, share in shares.items():
            i = int(np.searchsorted(self.ids, oid))
            if decision.get(oid) == REUSE:
                self.reused[i] = share
            elif oid in decision:
                self.fresh[i] = share
