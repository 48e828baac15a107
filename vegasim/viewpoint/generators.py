"""Viewpoint generators: the motions 6DoF-video viewers make, sampled at ``rate_hz`` (90 Hz,
a headset's pose rate, by default).

:func:`orbit` (circling or sweeping around the scene), :func:`walk` (a walk-through along a
smooth path, looking ahead and at the scene) and :func:`seated` (a seated viewer: head sway
and breathing, with occasional quick turns of a few hundred degrees per second and back).
:func:`default_viewpoint` orbits a scene that ships no trace, and :func:`viewpoint_for`
gives what a scenario's ``[viewpoint]`` table asks for. Generators are seeded
(``np.random.default_rng``) and deterministic; each returns a
:class:`~vegasim.viewpoint.trace.ViewpointTrace`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..camera import Camera, rotmat_to_quat
from .trace import DEFAULT_RATE_HZ, ViewpointTrace, look_rotation

LOOK_AHEAD_M = 0.5  # a walker looks at the path this far ahead


def _yaw_pitch(forward: np.ndarray, up: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    """``forward`` turned by ``yaw`` about ``up`` (positive: to the left, counter-clockwise
    seen from above) and then ``pitch`` up."""
    f = forward / np.linalg.norm(forward)
    u = up / np.linalg.norm(up)
    f = f * math.cos(yaw) + np.cross(u, f) * math.sin(yaw) + u * (u @ f) * (1 - math.cos(yaw))
    right = np.cross(f, u)
    right /= np.linalg.norm(right)
    return f * math.cos(pitch) + np.cross(right, f) * math.sin(pitch)


def _trace(
    times: np.ndarray,
    positions: np.ndarray,
    rotations: Sequence[np.ndarray],
    source: str,
    fov_deg: float | None = None,
) -> ViewpointTrace:
    quats = np.stack([rotmat_to_quat(r) for r in rotations])
    # Keep consecutive quaternions in one hemisphere so the CSV reads smoothly.
    for i in range(1, len(quats)):
        if quats[i] @ quats[i - 1] < 0:
            quats[i] = -quats[i]
    fovs = None if fov_deg is None else np.full(len(times), float(fov_deg))
    return ViewpointTrace(times, positions, quats, fovs, source=source)


def _times(duration_s: float, rate_hz: float) -> np.ndarray:
    if duration_s <= 0 or rate_hz <= 0:
        raise ValueError("duration_s and rate_hz must be positive")
    n = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    return np.arange(n) / rate_hz


# -- generators ---------------------------------------------------------------------------
def orbit(
    center: ArrayLike,
    radius: float,
    height: float,
    period_s: float,
    duration_s: float,
    *,
    start_deg: float = 0.0,
    sweep_deg: float | None = None,
    target: ArrayLike | None = None,
    up: ArrayLike = (0.0, 1.0, 0.0),
    rate_hz: float = DEFAULT_RATE_HZ,
    fov_deg: float | None = None,
) -> ViewpointTrace:
    """Circle ``center`` at ``radius`` with the eye ``height`` above it (along ``up``),
    once per ``period_s``, looking at ``target`` (default: the centre). Azimuth 0 is the
    +z side (the scene's front); with ``sweep_deg`` the viewer sweeps back and forth over
    that arc around ``start_deg`` instead of going all the way round (a room seen from
    inside, where the far side of a full circle is a wall)."""
    c = np.asarray(center, np.float64)
    u = np.asarray(up, np.float64)
    u = u / np.linalg.norm(u)
    front = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    front = front - (front @ u) * u
    front /= np.linalg.norm(front)
    side = np.cross(u, front)
    tgt = c if target is None else np.asarray(target, np.float64)
    t = _times(duration_s, rate_hz)
    if sweep_deg is None:
        az = math.radians(start_deg) + 2 * math.pi * t / period_s
    else:
        az = math.radians(start_deg) + math.radians(sweep_deg) / 2 * np.sin(
            2 * math.pi * t / period_s
        )
    pos = c + radius * (np.cos(az)[:, None] * front + np.sin(az)[:, None] * side) + height * u
    rots = [look_rotation(tgt - p, u) for p in pos]
    return _trace(t, pos, rots, "orbit", fov_deg)


def _catmull_rom(points: np.ndarray, samples_per_seg: int = 64) -> np.ndarray:
    """A dense centripetal Catmull-Rom curve [M, 3] through ``points`` [K, 3]."""
    p = np.concatenate([2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]])
    out = []
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        t0 = 0.0
        t1 = t0 + max(float(np.linalg.norm(p1 - p0)), 1e-6) ** 0.5
        t2 = t1 + max(float(np.linalg.norm(p2 - p1)), 1e-6) ** 0.5
        t3 = t2 + max(float(np.linalg.norm(p3 - p2)), 1e-6) ** 0.5
        for s in np.linspace(t1, t2, samples_per_seg, endpoint=False):
            a1 = (t1 - s) / (t1 - t0) * p0 + (s - t0) / (t1 - t0) * p1
            a2 = (t2 - s) / (t2 - t1) * p1 + (s - t1) / (t2 - t1) * p2
            a3 = (t3 - s) / (t3 - t2) * p2 + (s - t2) / (t3 - t2) * p3
            b1 = (t2 - s) / (t2 - t0) * a1 + (s - t0) / (t2 - t0) * a2
            b2 = (t3 - s) / (t3 - t1) * a2 + (s - t1) / (t3 - t1) * a3
            out.append((t2 - s) / (t2 - t1) * b1 + (s - t1) / (t2 - t1) * b2)
    out.append(points[-1])
    return np.asarray(out)


def walk(
    waypoints: ArrayLike,
    speed: float,
    *,
    look_at: ArrayLike | None = None,
    look_weight: float = 0.6,
    bob_m: float = 0.015,
    step_hz: float = 1.8,
    up: ArrayLike = (0.0, 1.0, 0.0),
    rate_hz: float = DEFAULT_RATE_HZ,
    fov_deg: float | None = None,
    seed: int = 0,
) -> ViewpointTrace:
    """A walk-through at ``speed`` m/s along a smooth curve through ``waypoints`` [K, 3]
    (eye positions). The viewer looks ahead along the path, turned towards ``look_at`` by
    ``look_weight`` (0: straight ahead, 1: always at it), with a small head bob per step."""
    wp = np.asarray(waypoints, np.float64)
    if wp.ndim != 2 or wp.shape[1] != 3 or len(wp) < 2:
        raise ValueError("walk needs at least two [x, y, z] waypoints")
    if speed <= 0:
        raise ValueError("walk speed must be positive")
    u = np.asarray(up, np.float64)
    u = u / np.linalg.norm(u)
    curve = _catmull_rom(wp)
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    t = _times(arc[-1] / speed, rate_hz)
    s = np.minimum(t * speed, arc[-1])
    # Extend the curve straight on past its end so there is always a point to look ahead at.
    tail = curve[-1] + (curve[-1] - curve[-2]) / max(seg[-1], 1e-9) * LOOK_AHEAD_M
    ext, ext_arc = np.vstack([curve, tail]), np.append(arc, arc[-1] + LOOK_AHEAD_M)
    at = lambda d: np.stack([np.interp(d, ext_arc, ext[:, k]) for k in range(3)], axis=1)  # noqa: E731
    pos, ahead = at(s), at(s + LOOK_AHEAD_M)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    phase = rng.uniform(0, 2 * math.pi, 3)
    rots = []
    for i in range(len(t)):
        fwd = ahead[i] - pos[i]
        fwd = fwd - (fwd @ u) * u * 0.8  # walkers look ahead, a little down at most
        fwd /= max(np.linalg.norm(fwd), 1e-9)
        if look_at is not None:
            to = np.asarray(look_at, np.float64) - pos[i]
            fwd = (1 - look_weight) * fwd + look_weight * to / np.linalg.norm(to)
        yaw = math.radians(2.0) * math.sin(2 * math.pi * 0.3 * t[i] + phase[0])
        rots.append(
            look_rotation(
                _yaw_pitch(fwd, u, yaw, 0.0),
                u,
                math.radians(1.0) * math.sin(math.pi * step_hz * t[i] + phase[1]),
            )
        )
    pos = pos + bob_m * np.abs(np.sin(math.pi * step_hz * t + phase[2]))[:, None] * u
    return _trace(t, pos, rots, "walk", fov_deg)


def seated(
    eye: ArrayLike,
    target: ArrayLike,
    duration_s: float,
    seed: int = 0,
    *,
    sway_m: float = 0.02,
    look_deg: float = 4.0,
    turns_per_min: float = 5.0,
    turn_deg: tuple[float, float] = (60.0, 110.0),
    turn_speed_dps: float = 300.0,
    hold_s: tuple[float, float] = (0.6, 1.6),
    up: ArrayLike = (0.0, 1.0, 0.0),
    rate_hz: float = DEFAULT_RATE_HZ,
    fov_deg: float | None = None,
) -> ViewpointTrace:
    """A seated viewer at ``eye`` watching ``target``: head sway of about ``sway_m`` and
    breathing, small gaze drift of ``look_deg``, and about ``turns_per_min`` quick turns to
    either side by ``turn_deg`` at a peak of ``turn_speed_dps`` degrees per second, held
    for ``hold_s`` and turned back (objects leave the view and come back)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
    u = np.asarray(up, np.float64)
    u = u / np.linalg.norm(u)
    e = np.asarray(eye, np.float64)
    base_fwd = np.asarray(target, np.float64) - e
    base_fwd /= np.linalg.norm(base_fwd)
    t = _times(duration_s, rate_hz)
    # Head sway: a few incommensurate sines per axis (0.1-0.5 Hz), breathing at ~0.25 Hz.
    freqs = rng.uniform(0.1, 0.5, (3, 3))
    phases = rng.uniform(0, 2 * math.pi, (3, 3))
    sway = np.sin(2 * math.pi * freqs[None] * t[:, None, None] + phases[None]).sum(2) * sway_m / 3
    breath = 0.004 * np.sin(2 * math.pi * rng.uniform(0.2, 0.3) * t + rng.uniform(0, 6.3))
    pos = e + sway + breath[:, None] * u
    gaze_f = rng.uniform(0.05, 0.3, (2, 3))
    gaze_p = rng.uniform(0, 2 * math.pi, (2, 3))
    yaw = math.radians(look_deg) * np.sin(2 * math.pi * gaze_f[0] * t[:, None] + gaze_p[0]).mean(1)
    pitch = math.radians(look_deg / 2) * np.sin(
        2 * math.pi * gaze_f[1] * t[:, None] + gaze_p[1]
    ).mean(1)
    # Quick turns: exponential gaps, a smooth (raised-cosine) turn whose peak angular speed
    # is turn_speed_dps, a hold, and the same turn back.
    clock = rng.uniform(1.0, 3.0)
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    while turns_per_min > 0 and clock < duration_s:
        amp = math.radians(rng.uniform(*turn_deg)) * side
        dur = abs(amp) * math.pi / 2 / math.radians(turn_speed_dps)  # peak of raised cosine
        hold = rng.uniform(*hold_s)
        a0, a2, a3 = clock, clock + dur + hold, clock + 2 * dur + hold  # turn out, back, end
        ramp_up = np.clip((t - a0) / dur, 0, 1)
        ramp_dn = np.clip((t - a2) / dur, 0, 1)
        shape = 0.5 - 0.5 * np.cos(math.pi * ramp_up) - (0.5 - 0.5 * np.cos(math.pi * ramp_dn))
        yaw = yaw + amp * np.where((t >= a0) & (t <= a3), shape, 0.0)
        clock = a3 + rng.exponential(60.0 / turns_per_min)
        side = -side if rng.uniform() < 0.7 else side
    rots = [look_rotation(_yaw_pitch(base_fwd, u, yaw[i], pitch[i]), u) for i in range(len(t))]
    return _trace(t, pos, rots, "seated", fov_deg)


@dataclass(frozen=True)
class _RigView:
    """Where a scene's training rig stands: the point it looks at, its up axis, the cameras'
    median distance and height, and the azimuth arc they cover (radians, from ``front``
    towards ``side``)."""

    center: np.ndarray
    up: np.ndarray
    front: np.ndarray
    side: np.ndarray
    radius: float
    height: float
    az_mid: float
    az_span: float  # 2π for a rig all round the scene

    def point(self, az: float, radius: float, height: float) -> np.ndarray:
        return (
            self.center
            + radius * (math.cos(az) * self.front + math.sin(az) * self.side)
            + height * self.up
        )


def _rig_view(scene) -> _RigView | None:
    """The :class:`_RigView` of ``scene.rig``; None when the scene has no usable rig."""
    try:
        cams = scene.rig(64, 48)
    except Exception:  # noqa: BLE001 - a source without a rig still gets a viewpoint
        return None
    if len(cams) < 2:
        return None
    up = -np.mean([c.rotation[:, 1] for c in cams], axis=0)  # camera y is image-down
    up /= np.linalg.norm(up)
    center = _closest_point(cams)
    rel = np.array([c.position - center for c in cams])
    flat = rel - (rel @ up)[:, None] * up
    front = np.array([0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    front = front - (front @ up) * up
    front /= np.linalg.norm(front)
    side = np.cross(up, front)
    az = np.sort(np.arctan2(flat @ side, flat @ front))
    gaps = np.diff(np.concatenate([az, az[:1] + 2 * math.pi]))
    if gaps.max() < math.radians(90):  # cameras all round
        mid, span = 0.0, 2 * math.pi
    else:  # a front rig: the arc is everything but the largest gap
        k = int(np.argmax(gaps))
        first = az[(k + 1) % len(az)]
        span = float((az[k] - first) % (2 * math.pi))
        mid = float(first + span / 2)
    return _RigView(
        center,
        up,
        front,
        side,
        float(np.median(np.linalg.norm(flat, axis=1))),
        float(np.median(rel @ up)),
        mid,
        span,
    )


def default_viewpoint(
    scene, duration_s: float, seed: int = 0, *, rate_hz: float = DEFAULT_RATE_HZ
) -> ViewpointTrace:
    """An orbit for a scene that ships no trace, derived from its training rig: around the
    point the rig's cameras look at, at their median distance and height, sweeping over the
    rig's azimuth range (a full circle when the rig surrounds the scene). Without a usable
    rig it orbits ``scene.bounds()`` from outside."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 4]))
    period = 12.0
    rv = _rig_view(scene)
    if rv is not None:
        if rv.az_span >= 2 * math.pi - 1e-9:  # the rig surrounds the scene: a full circle
            start, sweep = float(rng.uniform(0, 360)), None
        else:  # sweep over the rig's arc
            start, sweep = math.degrees(rv.az_mid), max(math.degrees(rv.az_span), 20.0)
        return orbit(
            rv.center,
            rv.radius,
            rv.height,
            period,
            duration_s,
            up=rv.up,
            rate_hz=rate_hz,
            start_deg=start,
            sweep_deg=sweep,
        )
    lo, hi = scene.bounds()
    center = (lo + hi) / 2
    radius = 1.5 * float(np.linalg.norm(hi - lo)) / 2
    return orbit(center, radius, 0.3 * radius, period, duration_s, rate_hz=rate_hz)


def viewpoint_for(scenario, scene, duration_s: float) -> ViewpointTrace:
    """The viewpoint a scenario asks for (``[viewpoint]``): its ``trace`` CSV; else its
    ``generator`` with placements derived from the scene's rig (``orbit``: as
    :func:`default_viewpoint`; ``seated``: at the rig's middle camera, watching the rig's
    centre; ``walk``: a stroll across the rig's arc, a little inside it, taking
    ``duration_s``); else :func:`default_viewpoint`. Seeded by ``scenario.seed``."""
    vp = scenario.viewpoint
    if vp.trace:
        return ViewpointTrace.from_csv(scenario.resolve_path(vp.trace, "viewpoint.trace"))
    rv = _rig_view(scene)
    seed = int(scenario.seed)
    if vp.generator in ("", "orbit") or rv is None:
        return default_viewpoint(scene, duration_s, seed)
    if vp.generator == "seated":
        eye = rv.point(rv.az_mid, rv.radius, rv.height)
        return seated(eye, rv.center, duration_s, seed, up=rv.up)
    if vp.generator == "walk":
        span = min(rv.az_span, math.radians(120))
        azs = rv.az_mid + span * np.array([-0.5, -0.15, 0.15, 0.5])
        radii = rv.radius * np.array([0.95, 0.8, 0.8, 0.95])
        pts = [rv.point(a, r, rv.height) for a, r in zip(azs, radii)]
        length = float(np.linalg.norm(np.diff(_catmull_rom(np.asarray(pts)), axis=0), axis=1).sum())
        return walk(pts, length / max(duration_s, 1e-3), look_at=rv.center, up=rv.up, seed=seed)
    raise ValueError(f"unknown viewpoint generator {vp.generator!r}")  # the schema forbids it


def _closest_point(cams: Sequence[Camera]) -> np.ndarray:
    """The point nearest (least squares) to every camera's optical axis: where a rig looks."""
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for c in cams:
        d = c.forward
        m = np.eye(3) - np.outer(d, d)
        a += m
        b += m @ c.position
    return np.linalg.solve(a + 1e-9 * np.eye(3), b)
