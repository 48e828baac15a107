"""Scripted rigid motions that make objects of a static PLY move (``scene.source = "ply-motion"``).

Each :class:`vegasim.scenario_tables.MotionSpec` becomes one :class:`Motion`: at time ``t`` it gives a
rotation ``R`` about a pivot ``p`` and a translation ``d``, so a point moves as
``x' = R (x - p) + p + d``. Several motions on one object compose in the order listed, each
about the object's pivot *as the motions before it have left it* (a ``bounce`` then a
``spin`` spins the ball about its own, bouncing, centre). Means move with the transform;
each Gaussian's rotation is pre-multiplied by ``R`` (quaternion product ``q_R ⊗ q``); scales,
opacities and colours are unchanged, so every frame holds the same Gaussians in the same
order (stable identity). Everything is a closed-form function of ``t``: deterministic.

Kinds and parameters (vectors are ``[x, y, z]`` in world units; ``up`` is the scene's up):

``path``
    ``waypoints`` (list of displacements from the rest pose, ``[0, 0, 0]`` = at rest),
    ``times_s`` (same length, strictly increasing, >= 0), ``interp`` (``"linear"`` or
    ``"catmull-rom"``: a C1 curve through every waypoint, end points repeated), ``loop``
    (bool: time wraps at the last waypoint). Before the first and after the last time the
    object holds the end waypoints.
``spin``
    ``period_s`` (> 0, one turn), ``axis`` (default ``up``; the sign sets the direction,
    right-handed), ``phase_deg``. About the object's centroid.
``bounce``
    ``height`` (> 0), ``period_s`` (> 0, one hop), ``up`` (default the scene's up),
    ``phase`` (fraction of a hop, [0, 1)). Ballistic hops: ``4 h u (1 - u)``, ``u`` the
    phase within the hop. Rigid (no squash: that would not be a rigid transform).
``orbit``
    ``period_s`` (> 0), ``center`` (default the scene's centre), ``axis`` (default ``up``),
    ``phase_deg``, ``turn`` (bool, default true: the object turns with the orbit like the
    Moon; false: it only translates).
``sway``
    ``period_s`` (> 0) and exactly one of ``amplitude`` (world units, a translation along
    ``direction``, default a horizontal axis) or ``amplitude_deg`` (a rocking rotation about
    ``axis``, default a horizontal axis, pivoting at the object's base, like a plant);
    ``phase_deg``. Sinusoidal.

Bad parameters are one-line :class:`UserError` s naming the motion's index and key; every
number must be finite and within ±1e6 (metres, seconds, degrees: beyond it a frame's means
overflow float32).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..camera import rotmat_to_quat
from ..errors import UserError
from ..limits import MAX_COORD_M

Transform = tuple[np.ndarray, np.ndarray, np.ndarray]  # R [3, 3], pivot [3], d [3]
MAX_PARAM = MAX_COORD_M  # the largest magnitude of any motion parameter


# -- quaternion helpers ------------------------------------------------------------------
def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the unit ``axis`` [3] (Rodrigues; float64 3x3)."""
    k = np.asarray(axis, np.float64)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of wxyz quaternions (broadcasting [..., 4]); float64."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


# -- motions -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Motion(ABC):
    """One scripted motion of one object; subclasses give :meth:`transform`."""

    object: int
    kind: str

    @abstractmethod
    def transform(self, t: float, centroid: np.ndarray, base: np.ndarray) -> Transform:
        """``(R, pivot, d)`` at time ``t`` given the object's current ``centroid`` [3] and
        ``base`` [3] (its lowest point along up, below the centroid)."""


_I3 = np.eye(3)
_Z3 = np.zeros(3)


@dataclass(frozen=True)
class PathMotion(Motion):
    waypoints: np.ndarray  # [M, 3] displacements
    times_s: np.ndarray  # [M]
    interp: str = "linear"
    loop: bool = False

    def position(self, t: float) -> np.ndarray:
        """Displacement [3] at time ``t``."""
        p, ts = self.waypoints, self.times_s
        if self.loop and ts[-1] > 0:
            t = math.fmod(t, float(ts[-1]))
        if len(ts) == 1 or t <= ts[0]:
            return p[0].copy()
        if t >= ts[-1]:
            return p[-1].copy()
        i = int(np.searchsorted(ts, t, side="right")) - 1  # ts[i] <= t < ts[i+1]
        u = (t - ts[i]) / (ts[i + 1] - ts[i])
        if self.interp == "linear":
            return (1 - u) * p[i] + u * p[i + 1]
        p0 = p[max(i - 1, 0)]
        p1, p2 = p[i], p[i + 1]
        p3 = p[min(i + 2, len(p) - 1)]
        # Uniform Catmull-Rom on segment i (passes through p1 at u=0 and p2 at u=1).
        return 0.5 * (
            2 * p1
            + (p2 - p0) * u
            + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u * u
            + (3 * p1 - p0 - 3 * p2 + p3) * u * u * u
        )

    def transform(self, t: float, centroid: np.ndarray, base: np.ndarray) -> Transform:
        return _I3, centroid, self.position(t)


@dataclass(frozen=True)
class SpinMotion(Motion):
    axis: np.ndarray  # [3] unit
    period_s: float
    phase_deg: float = 0.0

    def transform(self, t: float, centroid: np.ndarray, base: np.ndarray) -> Transform:
        a = 2 * math.pi * t / self.period_s + math.radians(self.phase_deg)
        return axis_angle_matrix(self.axis, a), centroid, _Z3


@dataclass(frozen=True)
class BounceMotion(Motion):
    height: float
    period_s: float
    up: np.ndarray  # [3] unit
    phase: float = 0.0

    def transform(self, t: float, centroid: np.ndarray, base: np.ndarray) -> Transform:
        u = (t / self.period_s + self.phase) % 1.0
        return _I3, centroid, self.up * (4.0 * self.height * u * (1.0 - u))


@dataclass(frozen=True)
class OrbitMotion(Motion):
    center: np.ndarray  # [3]
    axis: np.ndarray  # [3] unit
    period_s: float
    phase_deg: float = 0.0
    turn: bool = True

    def transform(self, t: float, centroid: np.ndarray, base: np.ndarray) -> Transform:
        a = 2 * math.pi * t / self.period_s + math.radians(self.phase_deg)
        r = axis_angle_matrix(self.axis, a)
        # Rotation about the line through `center`, written about the centroid:
        # R (x - c) + c = R (x - p) + p + [R (p - c) + c - p].
        d = r @ (centroid - self.center) + self.center - centroid
        return (r if self.turn else _I3), centroid, d


@dataclass(frozen=True)
class SwayMotion(Motion):
    period_s: float
    amplitude: float = 0.0  # world units (translation) ...
    amplitude_deg: float = 0.0  # ... or degrees (rocking); exactly one is non-zero
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [3] unit, translation
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [3] unit, rocking
    phase_deg: float = 0.0

    def transform(self, t: float, centroid: np.ndarray, base: np.ndarray) -> Transform:
        s = math.sin(2 * math.pi * t / self.period_s + math.radians(self.phase_deg))
        if self.amplitude_deg:
            return axis_angle_matrix(self.axis, math.radians(self.amplitude_deg) * s), base, _Z3
        return _I3, centroid, self.direction * (self.amplitude * s)


# -- parsing -----------------------------------------------------------------------------
class _Params:
    """Typed access to one motion's ``params`` table, with one-line errors."""

    def __init__(self, params: dict[str, Any], key: str, where: str | None) -> None:
        self.params = dict(params)
        self.key = key
        self.where = where
        self.used: set[str] = set()

    def fail(self, name: str, what: str) -> UserError:
        return UserError(f"{self.key}.params.{name}: {what}", where=self.where)

    def has(self, name: str) -> bool:
        return name in self.params

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        lo: float | None = None,
        lo_open: bool = False,
        hi: float | None = None,
        hi_open: bool = False,
    ) -> float:
        self.used.add(name)
        if name not in self.params:
            if default is None:
                raise self.fail(name, "required (a number)")
            return default
        v = self.params[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(name, f"expected a finite number (got {v!r})")
        v = float(v)
        if abs(v) > MAX_PARAM:
            raise self.fail(name, f"expected a number within ±{MAX_PARAM:g} (got {v:g})")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            op = ">" if lo_open else ">="
            raise self.fail(name, f"expected a number {op} {lo:g} (got {v:g})")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            op = "<" if hi_open else "<="
            raise self.fail(name, f"expected a number {op} {hi:g} (got {v:g})")
        return v

    def vector(
        self, name: str, default: ArrayLike | None = None, *, unit: bool = False
    ) -> np.ndarray:
        self.used.add(name)
        if name not in self.params:
            if default is None:
                raise self.fail(name, "required ([x, y, z])")
            v = np.asarray(default, np.float64)
        else:
            got = self.params[name]
            vec = _vec3(got)
            if vec is None:
                raise self.fail(
                    name,
                    f"expected [x, y, z] of finite numbers within ±{MAX_PARAM:g} (got {got!r})",
                )
            v = vec
        if unit:
            norm = float(np.linalg.norm(v))
            if norm == 0:
                raise self.fail(name, "must not be the zero vector")
            v = v / norm
        return v

    def boolean(self, name: str, default: bool) -> bool:
        self.used.add(name)
        v = self.params.get(name, default)
        if not isinstance(v, bool):
            raise self.fail(name, f"expected true or false (got {v!r})")
        return v

    def choice(self, name: str, default: str, options: tuple[str, ...]) -> str:
        self.used.add(name)
        v = self.params.get(name, default)
        if v not in options:
            raise self.fail(name, f"expected one of {', '.join(options)} (got {v!r})")
        return v

    def check_unknown(self) -> None:
        extra = sorted(set(self.params) - self.used)
        if extra:
            raise self.fail(extra[0], f"unknown key (expected {', '.join(sorted(self.used))})")


def _vec3(v: Any) -> np.ndarray | None:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        return None
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
        return None
    a = np.asarray(v, np.float64)
    return a if np.isfinite(a).all() and np.abs(a).max() <= MAX_PARAM else None


def horizontal_axis(up: np.ndarray) -> np.ndarray:
    """A unit axis perpendicular to ``up`` (x when possible, else z): the default sway axis."""
    for cand in ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)):
        c = np.asarray(cand)
        h = c - up * float(c @ up)
        if np.linalg.norm(h) > 1e-6:
            return h / np.linalg.norm(h)
    raise AssertionError("unreachable: up is a unit vector")


def _path(p: _Params, oid: int) -> Motion:
    p.used.update({"waypoints", "times_s"})
    pts = p.params.get("waypoints")
    if not isinstance(pts, (list, tuple)) or not pts:
        raise p.fail("waypoints", "required: a non-empty list of [x, y, z] displacements")
    wp = []
    for j, v in enumerate(pts):
        a = _vec3(v)
        if a is None:
            raise p.fail(
                f"waypoints[{j}]",
                f"expected [x, y, z] of finite numbers within ±{MAX_PARAM:g} (got {v!r})",
            )
        wp.append(a)
    ts = p.params.get("times_s")
    if not (
        isinstance(ts, (list, tuple))
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in ts)
        and len(ts) == len(wp)
    ):
        raise p.fail("times_s", f"required: a list of {len(wp)} numbers, one per waypoint")
    times = np.asarray(ts, np.float64)
    if (
        not np.isfinite(times).all()
        or times[0] < 0
        or (np.diff(times) <= 0).any()
        or times[-1] > MAX_PARAM
    ):
        raise p.fail(
            "times_s",
            f"expected finite, >= 0, strictly increasing times up to {MAX_PARAM:g} s (got {list(ts)})",
        )
    interp = p.choice("interp", "linear", ("linear", "catmull-rom"))
    loop = p.boolean("loop", False)
    return PathMotion(oid, "path", np.stack(wp), times, interp, loop)


def parse_motion(
    spec: Any,
    index: int,
    *,
    up: np.ndarray,
    centre: np.ndarray,
    where: str | None = None,
) -> Motion:
    """A :class:`Motion` from a :class:`vegasim.scenario_tables.MotionSpec` (``object``, ``kind``,
    ``params``); ``up`` [3] unit and ``centre`` [3] give the defaults. Errors name
    ``scene.motions[index]`` and the key."""
    key = f"scene.motions[{index}]"
    p = _Params(spec.params or {}, key, where)
    oid = int(spec.object)
    kind = spec.kind

    def period() -> float:
        return p.number("period_s", lo=0, lo_open=True)

    def phase_deg() -> float:
        return p.number("phase_deg", 0.0)

    if kind == "path":
        m: Motion = _path(p, oid)
    elif kind == "spin":
        m = SpinMotion(oid, kind, p.vector("axis", up, unit=True), period(), phase_deg())
    elif kind == "bounce":
        height = p.number("height", lo=0, lo_open=True)
        m = BounceMotion(
            oid, kind, height, period(), p.vector("up", up, unit=True),
            p.number("phase", 0.0, lo=0, hi=1, hi_open=True),
        )  # fmt: skip
    elif kind == "orbit":
        m = OrbitMotion(
            oid, kind, p.vector("center", centre), p.vector("axis", up, unit=True),
            period(), phase_deg(), p.boolean("turn", True),
        )  # fmt: skip
    elif kind == "sway":
        has_lin, has_ang = p.has("amplitude"), p.has("amplitude_deg")
        if has_lin == has_ang:
            p.used.update({"amplitude", "amplitude_deg"})
            raise p.fail(
                "amplitude", "give exactly one of amplitude (world units) or amplitude_deg"
            )
        h = horizontal_axis(up)
        if has_lin:
            amp = p.number("amplitude", lo=0, lo_open=True)
            d = p.vector("direction", h, unit=True)
            m = SwayMotion(oid, kind, period(), amplitude=amp, direction=d, phase_deg=phase_deg())
        else:
            deg = p.number("amplitude_deg", lo=0, lo_open=True, hi=90)
            ax = p.vector("axis", h, unit=True)
            m = SwayMotion(oid, kind, period(), amplitude_deg=deg, axis=ax, phase_deg=phase_deg())
    else:  # the scenario schema already restricts kinds; keep a clear message anyway
        raise UserError(f"{key}.kind: unknown motion kind {kind!r}", where=where)
    p.check_unknown()
    return m


# -- composition -------------------------------------------------------------------------
def compose(
    motions: Sequence[Motion], t: float, centroid: np.ndarray, base: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The object's rigid transform ``(R [3, 3], t [3])`` (``x' = R x + t``) at time ``t``,
    the motions applied in order, each about the pivot as the earlier ones moved it."""
    rot = np.eye(3)
    tr = np.zeros(3)
    for m in motions:
        c = rot @ centroid + tr
        b = rot @ base + tr
        rk, pivot, d = m.transform(t, c, b)
        rot = rk @ rot
        tr = rk @ (tr - pivot) + pivot + d
    return rot, tr


def apply_rigid(
    means: np.ndarray, quats: np.ndarray, rot: np.ndarray, tr: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Move Gaussians rigidly: means [M, 3] -> ``means @ R.T + t``, quats [M, 4] (wxyz) ->
    ``q_R ⊗ q``; float32 out, computed in float64."""
    m = (np.asarray(means, np.float64) @ rot.T + tr).astype(np.float32)
    q = quat_mul(rotmat_to_quat(rot), quats).astype(np.float32)
    return m, q
