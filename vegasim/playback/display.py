"""Quality as displayed: what is on the phone's panel at each of its refreshes.

The per-frame scores (:mod:`.quality`) judge each rendered frame at its own start time and
pose, as if it were on screen the instant it started. A viewer sees something else: a panel
that refreshes at ``player.display_hz`` (the phone's, not the video's rate) and, at each
refresh, the last frame whose raster had finished (its ``display_ns``: the raster's end, or
the next vsync with ``player.vsync_hz``), held there while the scene and the head move on.

Definitions (docs/outputs.md repeats them):

* **Refresh instants** are ``round(j · 1e9 / display_hz)`` ns of simulated time, ``j`` an
  integer; with ``output.display_stride = k`` only those with ``j % k == 0`` are scored (a
  grid fixed in absolute time, so that two policies score the same instants).
* **Scored span**: refreshes from playback start (``t0``, when media time starts) to the end
  of playback whose media time lies inside the video. The buffering before ``t0`` is
  ``startup_ms``, not scored.
* **Media time** at a refresh: ``t − t0 − stalled(t)``, ``stalled(t)`` the stall time up to
  ``t`` (a stall in progress counts up to ``t``: media time pauses during it, as the
  player's clock does). The ground truth is that media time's video frame rendered from the
  viewpoint trace's pose at ``t − t0`` (the same clock the player samples its poses on).
* **Shown image**: the last frame with ``display_ns ≤ t``; before the first, nothing (the
  background). Start-up and stalls are a frozen image, scored as such.
* **Age** (``age_ms``): ``t`` minus the shown frame's start time (when the player sampled its
  pose and media time): its motion-to-photon latency at its first refresh, growing by a
  period for every refresh it stays on screen; empty while nothing is shown.

:class:`DisplayClock` is that mapping alone (pure integers, tested against hand-computed
timelines); :class:`DisplayQuality` scores its refreshes against ground truth from the same
content-keyed cache as the per-frame truth (:class:`~.groundtruth.GroundTruth`: video frame
and exact camera), so runs whose refresh instants and media times agree share every entry.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..network import NS
from ..render.metrics import Reference, image_lab, reference, score
from .groundtruth import GroundTruth, camera_key
from .outputs import DisplayCsv


def media_frame(media_ns: int, fps: float) -> int:
    """The video frame playing at ``media_ns`` (the engine's rule: frame ``v`` starts at
    ``round(v · 1e9 / fps)`` ns)."""

    def start(v: int) -> int:
        return int(round(v * NS / fps))

    v = int(media_ns * fps // NS)
    while start(v + 1) <= media_ns:
        v += 1
    while v > 0 and start(v) > media_ns:
        v -= 1
    return v


@dataclass(frozen=True, slots=True)
class Refresh:
    """One scored refresh: its time, media time and video frame (absolute, over loops), the
    frame on screen (its index in frames.csv, None: nothing yet) and that frame's start."""

    time_ns: int
    media_ns: int
    video_frame: int
    shown: int | None
    shown_start_ns: int | None

    @property
    def age_ns(self) -> int | None:
        return None if self.shown_start_ns is None else self.time_ns - self.shown_start_ns


class DisplayClock:
    """Which refreshes are scored and what each shows (see the module docstring).

    Fed one call per shown frame, in order, then one at the end of playback; each returns
    the refreshes that the previous frame (or nothing) held, which are known only once the
    next frame is on screen."""

    def __init__(self, hz: float, stride: int, fps: float, total_frames: int) -> None:
        if not (hz > 0 and math.isfinite(hz)):
            raise ValueError(f"display rate must be positive, got {hz!r}")
        if stride < 1:
            raise ValueError(f"display stride must be at least 1, got {stride!r}")
        self.hz, self.stride, self.fps, self.total = float(hz), int(stride), fps, total_frames
        self.t0: int | None = None
        self._cursor = 0  # the first instant not yet handed out
        self._shown: int | None = None
        self._shown_start: int | None = None
        self._stalled = 0  # stall time up to the shown frame's start

    def _at(self, j: int) -> int:
        return int(round(j * NS / self.hz))

    def _first_j(self, t: int) -> int:
        """The smallest refresh index at or after ``t`` that the stride scores."""
        j = max(0, int(t * self.hz // NS) - 1)
        while self._at(j) < t:
            j += 1
        return -(-j // self.stride) * self.stride

    def _span(self, end_ns: int, stalled_ns: int, stall_end_ns: int) -> list[Refresh]:
        """Refreshes in [cursor, end_ns) showing the current frame; the stall time grows from
        ``self._stalled`` to ``stalled_ns`` in the interval ending at ``stall_end_ns``."""
        assert self.t0 is not None
        out: list[Refresh] = []
        stall = stalled_ns - self._stalled
        stall_from = stall_end_ns - stall
        j = self._first_j(self._cursor)
        while True:
            t = self._at(j)
            if t >= end_ns:
                break
            stalled = self._stalled + min(max(t - stall_from, 0), stall)
            m = t - self.t0 - stalled
            v = media_frame(m, self.fps)
            if v < self.total:
                out.append(Refresh(t, m, v, self._shown, self._shown_start))
            j += self.stride
        self._cursor = max(self._cursor, end_ns)
        return out

    def frame(
        self, k: int, start_ns: int, display_ns: int, t0_ns: int, stalled_ns: int
    ) -> list[Refresh]:
        """Frame ``k`` (started at ``start_ns`` after ``stalled_ns`` of stalls in all, shown
        from ``display_ns``) replaces what was on screen: the refreshes until then."""
        if self.t0 is None:
            self.t0 = self._cursor = int(t0_ns)
        out = self._span(display_ns, stalled_ns, start_ns)
        self._shown, self._shown_start, self._stalled = k, start_ns, stalled_ns
        return out

    def end(self, end_ns: int, stalled_ns: int) -> list[Refresh]:
        """The refreshes from the last frame's display to the end of playback (a stall that
        ended the run lies just before ``end_ns``); none if playback never started."""
        if self.t0 is None:
            return []
        out = self._span(end_ns, stalled_ns, end_ns)
        self._stalled = stalled_ns
        return out


class DisplayQuality:
    """Scores every refresh of a :class:`DisplayClock` and writes displays.csv.

    ``cameras`` is the player's (pose at a time since playback start); ``scene`` and
    ``background`` make the ground truth, through its own :class:`GroundTruth` (the same
    cache folder as the per-frame truth, its own scene-frame memory and counters)."""

    def __init__(
        self,
        scene: Any,
        cameras: Any,
        *,
        fps: float,
        n_frames: int,
        total_frames: int,
        hz: float,
        stride: int,
        background: tuple[float, ...] | list[float],
        csv_path: Path | None,
        use_cache: bool = True,
    ) -> None:
        self.clock = DisplayClock(hz, stride, fps, total_frames)
        self.cameras, self.n_frames = cameras, n_frames
        self.gt = GroundTruth(scene, background, use_cache=use_cache)
        self.background = tuple(float(x) for x in background)
        self._csv = DisplayCsv(csv_path) if csv_path is not None else None
        self._image: np.ndarray | None = None  # the shown frame's image (None: nothing yet)
        self._lab: np.ndarray | None = None  # its Lab, computed once for all its refreshes
        self._blank: tuple[np.ndarray, np.ndarray] | None = None  # the background and its Lab
        self._truth: tuple[tuple[int, str], Reference] | None = None
        self._last: tuple[tuple[int | None, int, str], tuple[float, float, float]] | None = None
        self.psnr: list[float] = []
        self.ssim: list[float] = []
        self.delta_e: list[float] = []
        self.ages_ms: list[float] = []
        self.wall_s = 0.0

    @property
    def scored(self) -> int:
        return len(self.psnr)

    def frame(
        self,
        k: int,
        start_ns: int,
        display_ns: int,
        t0_ns: int,
        stalled_ns: int,
        image: np.ndarray | None,
        lab: np.ndarray | None = None,
    ) -> None:
        """Frame ``k`` (its rendered ``image``, with its :func:`~vegasim.render.metrics.image_lab`
        when the caller has it) goes on screen at ``display_ns``: score the refreshes that the
        previous one held."""
        t = time.perf_counter()
        self._score(self.clock.frame(k, start_ns, display_ns, t0_ns, stalled_ns))
        self._image, self._lab = image, lab
        self.wall_s += time.perf_counter() - t

    def end(self, end_ns: int, stalled_ns: int) -> None:
        """Playback ended: score the last frame's refreshes and close displays.csv."""
        t = time.perf_counter()
        try:
            self._score(self.clock.end(end_ns, stalled_ns))
        finally:
            self.close()
        self.wall_s += time.perf_counter() - t

    def close(self) -> None:
        if self._csv is not None:
            self._csv.close()

    def _score(self, refreshes: list[Refresh]) -> None:
        for r in refreshes:
            v = r.video_frame % self.n_frames
            cam = self.cameras.camera_at((r.time_ns - self.clock.t0) / NS)  # type: ignore[operator]
            key = (v, camera_key(cam))
            if self._last is not None and self._last[0] == (r.shown, *key):
                p, s, de = self._last[1]  # the same image against the same truth
            else:
                img, lab = self._shown() if r.shown is not None else self._nothing(cam)
                p, s, de = score(img, self._reference(key, v, cam), lab=lab)[:3]
                self._last = ((r.shown, *key), (p, s, de))
            age = r.age_ns
            self.psnr.append(p)
            self.ssim.append(s)
            self.delta_e.append(de)
            if age is not None:
                self.ages_ms.append(age / 1e6)
            if self._csv is not None:
                self._csv.row(r, v, p, s, de)

    def _reference(self, key: tuple[int, str], v: int, cam: Any) -> Reference:
        """The truth's fused-metric terms, computed once per distinct truth (a still camera
        on a held media frame repeats it), their arrays reused for the next."""
        if self._truth is not None and self._truth[0] == key:
            return self._truth[1]
        gt, _ = self.gt.get(v, cam)
        ref = reference(gt, reuse=self._truth[1] if self._truth is not None else None)
        self._truth = (key, ref)
        return ref

    def _shown(self) -> tuple[np.ndarray, np.ndarray]:
        """The shown frame's image and its Lab (computed at its first refresh if not given)."""
        assert self._image is not None
        if self._lab is None:
            self._lab = image_lab(self._image)
        return self._image, self._lab

    def _nothing(self, cam: Any) -> tuple[np.ndarray, np.ndarray]:
        """The panel before the first frame: the background, and its Lab."""
        if self._blank is None:
            blank = np.broadcast_to(
                np.asarray(self.background, np.float32), (cam.height, cam.width, 3)
            ).copy()
            self._blank = (blank, image_lab(blank))
        return self._blank

    def figures(self) -> dict[str, Any]:
        """summary.json's display figures (means over the scored refreshes)."""

        def mean(xs: list[float]) -> float | None:
            ys = [x for x in xs if math.isfinite(x)]
            return float(np.mean(ys)) if ys else None

        c = self.clock
        return {
            "display_hz": c.hz,
            "display_stride": c.stride,
            "displays_scored": self.scored,
            "psnr_display_mean": mean(self.psnr),
            "ssim_display_mean": mean(self.ssim),
            "delta_e2000_display_mean": mean(self.delta_e),
            "display_age_mean_ms": mean(self.ages_ms),
        }
