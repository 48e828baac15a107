"""summary.json: one run's figures, keys carrying their units.

Everything outside the ``wall`` table is a function of the scenario and seed alone (the same
run gives the same bytes); ``wall`` holds host timings and cache hit counts.

Definitions (docs/player.md has the whole list):

* ``fps``: frames shown after start-up over the simulated time from playback start to the
  last frame's display (stalls included);
* ``deadline_met_ratio``: share of shown frames whose latency (start to raster end) is within
  the frame period ``1 / player.target_fps``;
* ``latency_p50_ms`` … ``p99``: frame latency percentiles; ``motion_to_photon_*_ms``: from
  the viewpoint sample (the frame's start) to the display (raster end, or the next refresh);
* ``utilisation`` and ``energy_j`` per processor over the whole simulated run (0 to the end),
  ``energy_per_frame_mj`` their sum over shown frames;
* ``psnr_mean`` (dB), ``ssim_mean``, ``delta_e2000_mean`` over shown frames; ``*_fresh_mean``
  over the frames where the all-computed image was measured (the encoder's own loss) and
  ``scheduling_loss_psnr_db`` the mean gap between the two on those frames;
* ``psnr_display_mean``, ``ssim_display_mean``, ``delta_e2000_display_mean`` over the scored
  display refreshes (``displays_scored`` of them, every ``display_stride``-th refresh of a
  ``display_hz`` panel): the image on screen then against the truth of that instant's media
  time and pose; ``display_age_mean_ms`` the mean of refresh time minus the shown frame's
  start over the refreshes that showed a frame (:mod:`vegasim.playback.display`);
* ``prio_sum_mean``: Eq. 8's objective per shown frame, the total priority of the objects
  the policy computed (what ``vega`` greedily and ``optimal`` exactly maximise);
* ``concealed_govs`` (GOVs whose corrupt chunk was concealed, ``network.on_corrupt =
  "conceal"``) and ``frames_concealed`` (shown frames that showed the last good frame
  instead); a concealed frame's quality is scored against the frame it stands in for.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..network import NS
from .outputs import percentiles
from .stats import RunStats


def _mean(xs: list[float] | list[float | None]) -> float | None:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.mean(xs)) if xs else None


def concealment_warning(summary: dict[str, Any], layout: Any) -> str | None:
    """The one line a run with concealed frames warns with (None when nothing was concealed):
    such a run exits 0, and its quality figures include the frames that showed stale
    content, so whoever reads the figures must know."""
    n = summary.get("frames_concealed") or 0
    if not n:
        return None
    govs = summary.get("concealed_govs") or []
    names = ", ".join(
        f"{g} ({layout.chunk_names[g]})" if g < len(layout.chunk_names) else str(g) for g in govs
    )
    return (
        f"{n} of {summary['frames_shown']} shown frames concealed corrupt GOV{'s' if len(govs) > 1 else ''} "
        f"{names} with the last good frame; quality is scored against the frames they stand in for "
        "(summary.json: frames_concealed, concealed_govs)"
    )


def summarize(
    sc: Any,
    stats: RunStats,
    layout: Any,
    device: Any,
    quality: Any,
    bandwidth: Any,
    wall: dict[str, float],
) -> dict[str, Any]:
    """The summary of a finished run from its :class:`~.stats.RunStats` (what
    :meth:`~.engine.Engine.run` returned), the device its processors' busy time and power."""
    end = stats.end_ns
    n = stats.frames_shown
    t0 = stats.t0_ns
    span_ns = stats.last_display_ns - t0 if t0 is not None else 0
    fps = n / (span_ns / NS) if n and span_ns > 0 else 0.0
    lat = percentiles(stats.latencies_ms)
    mtp = percentiles(stats.mtp_ms)
    procs = device.processors
    energy = {p: pr.energy_j(end) for p, pr in procs.items()}
    util = {p: pr.utilisation(end) for p, pr in procs.items()}
    s: dict[str, Any] = {
        "scenario": sc.name,
        "scenario_hash": sc.content_hash(),
        "scene_hash": layout.scene_hash or None,
        "stream": layout.name,
        "stream_hash": layout.content_hash,
        "object_names": {
            str(int(i)): n for i, n in zip(layout.object_ids, layout.object_names) if n
        },
        "policy": stats.policy if stats.policy is not None else sc.player.policy,
        "device": device.profile.name,
        "config": device.config.name,
        "seed": sc.seed,
        "target_fps": sc.player.target_fps,
        "safety_margin": sc.player.safety_margin,
        "rendered": quality is not None,
        "fps": fps,
        "frames_shown": n,
        "video_frames": stats.video_frames,
        "video_frames_shown": len(stats.video_frames_shown),
        "deadline_met_ratio": stats.deadlines_met / n if n else None,
        "latency_mean_ms": _mean(stats.latencies_ms),
        "latency_p50_ms": lat[0],
        "latency_p95_ms": lat[1],
        "latency_p99_ms": lat[2],
        "motion_to_photon_mean_ms": _mean(stats.mtp_ms),
        "motion_to_photon_p50_ms": mtp[0],
        "motion_to_photon_p95_ms": mtp[1],
        "motion_to_photon_p99_ms": mtp[2],
        "objects": layout.n_objects,
        "gaussians": int(layout.gaussians.sum()),
        "objects_computed_mean": stats.computed_sum / n if n else None,
        "prio_sum_mean": stats.prio_sum / n if n else None,
        "startup_ms": t0 / 1e6 if t0 is not None else None,
        "stall_count": stats.stalls,
        "stall_ms": stats.stall_ns / 1e6,
        "gave_up": stats.gave_up,
        "simulated_ms": end / 1e6,
        "concealed_govs": sorted(stats.concealed_govs),
        "frames_concealed": stats.frames_concealed,
        "network_mean_mbps": bandwidth.mean_mbps(),
        "stream_bitrate_mbps": layout.bitrate_mbps(),
        "bytes_downloaded": stats.bytes_downloaded,
        "utilisation": util,
        "energy_j": energy,
        "energy_per_frame_mj": sum(energy.values()) / n * 1e3 if n else None,
        **_quality_figures(stats),
    }
    s.update(_display_figures(sc, quality))
    if quality is not None:
        s["objects_decoded"] = quality.decoded_objects
    s["wall"] = _wall_figures(wall, quality)
    return s


def _quality_figures(stats: RunStats) -> dict[str, Any]:
    """The image-quality means over the rendered frames (None on a timeline-only run)."""
    q = stats.quality_rows
    fresh_pairs = [(r.psnr_db, r.psnr_fresh_db) for r in q if r.psnr_fresh_db is not None]
    tile_ratio = None
    if q:
        real = sum(r.tile_pairs_real for r in q)
        tile_ratio = stats.tile_pairs_est_sum / real if real else None
    return {
        "psnr_mean": _mean([r.psnr_db for r in q]) if q else None,
        "ssim_mean": _mean([r.ssim for r in q]) if q else None,
        "delta_e2000_mean": _mean([r.delta_e2000 for r in q]) if q else None,
        "psnr_fresh_mean": _mean([b for _, b in fresh_pairs]) if fresh_pairs else None,
        "ssim_fresh_mean": _mean([r.ssim_fresh for r in q if r.ssim_fresh is not None])
        if q
        else None,
        "delta_e2000_fresh_mean": (
            _mean([r.delta_e2000_fresh for r in q if r.delta_e2000_fresh is not None])
            if q
            else None
        ),
        "scheduling_loss_psnr_db": _mean([b - a for a, b in fresh_pairs]) if fresh_pairs else None,
        "tile_pairs_est_over_real": tile_ratio,
    }


def _display_figures(sc: Any, quality: Any) -> dict[str, Any]:
    """Quality as displayed (None on a timeline-only run, which scores no refresh)."""
    d = getattr(quality, "display", None)
    if d is not None:
        return dict(d.figures())
    keys = ("psnr_display_mean", "ssim_display_mean", "delta_e2000_display_mean")
    return {
        "display_hz": sc.player.display_hz,
        "display_stride": sc.output.display_stride,
        "displays_scored": 0,
        **{k: None for k in keys},
        "display_age_mean_ms": None,
    }


def _wall_figures(wall: dict[str, float], quality: Any) -> dict[str, Any]:
    """Host timings and cache counts (the only figures that differ between reruns)."""
    w: dict[str, Any] = {k if "wall" in k else f"wall_{k}": v for k, v in wall.items()}
    if quality is not None:
        w.update({f"wall_quality_{k}": v for k, v in quality.wall.items()})
        w["wall_ground_truth_hits"] = quality.gt.hits
        w["wall_ground_truth_misses"] = quality.gt.misses
        d = quality.display
        if d is not None:
            w["wall_display_s"] = d.wall_s
            w["wall_display_ground_truth_hits"] = d.gt.hits
            w["wall_display_ground_truth_misses"] = d.gt.misses
    return w
