"""Moving things: an articulated humanoid, a dog, balls, a flame and rigid props.

Articulated actors are rigid bodies per bone (capsules and ellipsoids), posed by forward
kinematics from periodic joint angles; every Gaussian follows exactly one bone ("rigidly
skinned"), which is how Gaussians of a real dynamic 3DGS capture of a person move too,
to first order. Bodies are built facing +z, y up, feet on y = 0; the root transform puts
them in the world (a path and a heading).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...gaussians import rgb_to_sh_dc
from .objects import Motion, Part
from .shading import C0
from .surfaces import Blob, Box, capsule, cylinder, sphere
from .textures import Material, fabric, gradient, skin, solid, stripes
from .xform import axis_angle, rot_x, rot_y, rot_z

Path = Callable[[float], tuple[np.ndarray, float]]  # t -> (root position [3], yaw rad)
DOWN = rot_x(math.pi)  # turns a +y capsule into one hanging down from its joint


def _deg(a: float) -> float:
    return math.radians(a)


# -- root paths -----------------------------------------------------------------------------
def ellipse_path(
    center: tuple[float, float],
    rx: float,
    rz: float,
    period_s: float,
    phase: float = 0.0,
    height: float = 0.0,
    clockwise: bool = False,
) -> Path:
    """Walk around an ellipse in the x-z plane, facing the direction of travel."""
    sgn = -1.0 if clockwise else 1.0

    def f(t: float) -> tuple[np.ndarray, float]:
        a = sgn * 2 * math.pi * t / period_s + phase
        pos = np.array([center[0] + rx * math.cos(a), height, center[1] + rz * math.sin(a)])
        vx, vz = -rx * math.sin(a) * sgn, rz * math.cos(a) * sgn
        return pos, math.atan2(vx, vz)

    return f


def standing(
    pos: tuple[float, float, float], yaw_deg: float, sway_deg: float = 0.0, period_s: float = 6.0
) -> Path:
    """Stand at ``pos`` facing ``yaw_deg`` (0 faces +z), turning gently by ``sway_deg``."""

    def f(t: float) -> tuple[np.ndarray, float]:
        return np.asarray(pos, float), _deg(
            yaw_deg + sway_deg * math.sin(2 * math.pi * t / period_s)
        )

    return f


# -- skeletal motion ------------------------------------------------------------------------
@dataclass(eq=False)
class Skeletal(Motion):
    """Forward kinematics over a bone tree; ``pose(t)`` gives per-bone local rotations and a
    root height offset, ``path(t)`` the root's ground position and heading."""

    parents: tuple[int, ...]
    offsets: np.ndarray  # [B, 3] joint position in the parent's frame
    pose: Callable[[float], tuple[list[np.ndarray], float]]
    path: Path
    root_height: float

    def __post_init__(self) -> None:
        self.n_bones = len(self.parents)

    def bones(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        local, dy = self.pose(t)
        pos, yaw = self.path(t)
        rw = np.empty((self.n_bones, 3, 3))
        tw = np.empty((self.n_bones, 3))
        rw[0] = rot_y(yaw) @ local[0]
        tw[0] = pos + np.array([0.0, self.root_height + dy, 0.0])
        for b in range(1, self.n_bones):
            p = self.parents[b]
            tw[b] = tw[p] + rw[p] @ self.offsets[b]
            rw[b] = rw[p] @ local[b]
        return rw, tw


# -- humanoid --------------------------------------------------------------------------------
HUMAN_BONES = (
    # name, parent, joint offset in the parent's frame (metres; the body faces +z, +x left)
    ("pelvis", -1, (0.0, 0.0, 0.0)),
    ("spine", 0, (0.0, 0.05, 0.0)),
    ("head", 1, (0.0, 0.50, 0.0)),
    ("upper_arm_l", 1, (0.20, 0.44, 0.0)),
    ("forearm_l", 3, (0.0, -0.29, 0.0)),
    ("hand_l", 4, (0.0, -0.25, 0.0)),
    ("upper_arm_r", 1, (-0.20, 0.44, 0.0)),
    ("forearm_r", 6, (0.0, -0.29, 0.0)),
    ("hand_r", 7, (0.0, -0.25, 0.0)),
    ("thigh_l", 0, (0.10, -0.03, 0.0)),
    ("shin_l", 9, (0.0, -0.43, 0.0)),
    ("foot_l", 10, (0.0, -0.43, 0.0)),
    ("thigh_r", 0, (-0.10, -0.03, 0.0)),
    ("shin_r", 12, (0.0, -0.43, 0.0)),
    ("foot_r", 13, (0.0, -0.43, 0.0)),
)
HIP_HEIGHT = 0.95


@dataclass(frozen=True)
class Outfit:
    """Colours of a person."""

    shirt: tuple = (0.20, 0.35, 0.60)
    stripe: tuple | None = None
    trousers: tuple = (0.18, 0.18, 0.22)
    skin: tuple = (0.80, 0.60, 0.48)
    hair: tuple = (0.12, 0.08, 0.05)
    shoes: tuple = (0.10, 0.10, 0.10)
    apron: tuple | None = None  # a cook's apron over the shirt
    short_sleeves: bool = False


def humanoid_parts(o: Outfit) -> list[Part]:
    """The body's parts on the :data:`HUMAN_BONES` skeleton."""
    shirt = Material(fabric(o.shirt, o.stripe, 0.06), gloss=0.02)
    pants = Material(fabric(o.trousers, None), gloss=0.02)
    sk = Material(skin(o.skin), gloss=0.07, shininess=5)
    hair = Material(solid(o.hair, 0.15, 40), gloss=0.08)
    shoe = Material(solid(o.shoes, 0.05), gloss=0.15)
    dark = Material(solid((0.05, 0.04, 0.04), 0.0), gloss=0.3)
    parts = [
        Part(sphere(1.0), pants, (0, 0, 0), scale=(0.17, 0.13, 0.12), bone=0),
        Part(capsule(0.15, 0.30), shirt, (0, 0.06, 0), scale=(1.15, 1.0, 0.72), bone=1),
        # Shoulders bridge the torso and the upper arms.
        Part(sphere(0.068), shirt, (0.185, 0.425, 0), bone=1),
        Part(sphere(0.068), shirt, (-0.185, 0.425, 0), bone=1),
        Part(cylinder(0.05, 0.12, bottom=False, top=False), sk, (0, -0.02, 0), bone=2),
        Part(sphere(1.0), sk, (0, 0.19, 0.01), scale=(0.095, 0.115, 0.105), bone=2, weight=1.5),
        Part(
            sphere(1.0, y0=-0.05),
            hair,
            (0, 0.20, -0.008),
            scale=(0.102, 0.122, 0.112),
            bone=2,
            weight=1.5,
        ),
        # The back of the head: a hair shell shifted back, hidden inside the face at the front.
        Part(
            sphere(1.0, y0=-0.7, y1=0.2), hair, (0, 0.185, -0.025), scale=(0.1, 0.118, 0.1), bone=2
        ),
        Part(sphere(0.011), dark, (0.033, 0.21, 0.1), bone=2, weight=3),
        Part(sphere(0.011), dark, (-0.033, 0.21, 0.1), bone=2, weight=3),
        Part(sphere(1.0), sk, (0, 0.17, 0.11), scale=(0.018, 0.03, 0.02), bone=2, weight=2),
    ]
    if o.apron is not None:
        apron = Material(fabric(o.apron, None), gloss=0.02)
        parts.append(Part(Box((0.30, 0.70, 0.01), skip=("-z",)), apron, (0, -0.02, 0.118), bone=1))
    for _side, (ua, fa, hd, th, sh_, ft) in {
        1: (3, 4, 5, 9, 10, 11),
        -1: (6, 7, 8, 12, 13, 14),
    }.items():
        parts += [
            Part(capsule(0.05, 0.26), shirt, rot=DOWN, bone=ua),
            Part(capsule(0.042, 0.23), sk if o.short_sleeves else shirt, rot=DOWN, bone=fa),
            Part(sphere(1.0), sk, (0, -0.07, 0), scale=(0.03, 0.075, 0.045), bone=hd, weight=1.3),
            Part(capsule(0.07, 0.40), pants, rot=DOWN, bone=th),
            Part(capsule(0.055, 0.40), pants, rot=DOWN, bone=sh_),
            Part(Box((0.095, 0.07, 0.25), skip=("-y",)), shoe, (0, -0.035, 0.06), bone=ft),
        ]
    return parts


def _arm(swing: float, abduct: float, side: int) -> np.ndarray:
    """Shoulder rotation: ``swing`` forward and ``abduct`` sideways (degrees)."""
    return rot_z(side * _deg(abduct)) @ rot_x(-_deg(swing))


def human_pose(
    style: str, freq_hz: float = 1.0, phase: float = 0.0
) -> Callable[[float], tuple[list[np.ndarray], float]]:
    """Periodic joint angles for ``style``: walk, run, wave, cook, seated_wave or dribble."""
    eye = np.eye(3)

    def pose(t: float) -> tuple[list[np.ndarray], float]:
        ph = 2 * math.pi * freq_hz * t + phase
        s, c = math.sin(ph), math.cos(ph)
        r = [eye] * len(HUMAN_BONES)
        dy = 0.0
        if style in ("walk", "run", "dribble"):
            run = style != "walk"
            hip, knee, arm, elbow = (38, 75, 35, 80) if run else (24, 40, 20, 18)
            r[0] = rot_y(_deg(5 * s))
            r[1] = rot_x(_deg(10 if run else 2)) @ rot_y(_deg(-7 * s))
            r[9] = rot_x(-_deg(hip * s))
            r[12] = rot_x(_deg(hip * s))
            r[10] = rot_x(_deg(5 + knee * max(0.0, c)))
            r[13] = rot_x(_deg(5 + knee * max(0.0, -c)))
            r[11] = rot_x(_deg(-8 * s))
            r[14] = rot_x(_deg(8 * s))
            r[3] = _arm(-arm * s, 6, 1)
            r[6] = _arm(arm * s, 6, -1)
            r[4] = rot_x(-_deg(elbow + 10 * max(0.0, -s)))
            r[7] = rot_x(-_deg(elbow + 10 * max(0.0, s)))
            dy = (0.05 if run else 0.025) * (abs(c) - 0.6)
            if style == "dribble":
                d = math.sin(4 * math.pi * freq_hz * t + phase)
                r[6] = _arm(35 + 10 * d, 12, -1)
                r[7] = rot_x(-_deg(45 + 25 * d))
                r[8] = rot_x(_deg(25 * d))
        elif style == "wave":
            w = math.sin(2 * math.pi * 1.6 * t + phase)
            r[0] = rot_y(_deg(4 * math.sin(ph * 0.3)))
            r[2] = rot_y(_deg(12 * math.sin(ph * 0.5))) @ rot_x(_deg(-4))
            r[6] = _arm(15, 150, -1)
            r[7] = rot_z(_deg(-25 - 30 * w)) @ rot_x(-_deg(15))
            r[3] = _arm(5 * s, 8, 1)
            r[4] = rot_x(-_deg(12))
            r[9] = rot_z(_deg(3))
            r[12] = rot_z(_deg(-3))
        elif style == "cook":
            stir_s, stir_c = math.sin(2 * math.pi * 1.1 * t), math.cos(2 * math.pi * 1.1 * t)
            r[1] = rot_x(_deg(12)) @ rot_z(_deg(3 * math.sin(ph * 0.25)))
            r[2] = rot_x(_deg(22 + 6 * math.sin(ph * 0.4))) @ rot_y(_deg(15 * math.sin(ph * 0.17)))
            r[6] = _arm(50 + 10 * stir_s, 12 + 8 * stir_c, -1)
            r[7] = rot_x(-_deg(65 + 12 * stir_c))
            r[8] = rot_z(_deg(-20 * stir_s))
            shake = math.sin(2 * math.pi * 1.2 * t)
            r[3] = _arm(42 + 6 * shake, 14, 1)
            r[4] = rot_x(-_deg(50 + 8 * shake))
            r[9] = rot_z(_deg(4))
            r[12] = rot_z(_deg(-4))
        elif style == "seated_wave":
            w = math.sin(2 * math.pi * 1.4 * t + phase)
            raise_ = 0.5 + 0.5 * math.sin(2 * math.pi * 0.2 * t + phase)  # waves, then rests
            r[9] = rot_x(-_deg(88))
            r[12] = rot_x(-_deg(88))
            r[10] = rot_x(_deg(88))
            r[13] = rot_x(_deg(88))
            r[2] = rot_y(_deg(20 * math.sin(ph * 0.2)))
            r[6] = _arm(20 + 20 * raise_, 20 + 120 * raise_, -1)
            r[7] = rot_z(_deg((-20 - 30 * w) * raise_)) @ rot_x(-_deg(40 * (1 - raise_)))
            r[3] = _arm(40, 8, 1)
            r[4] = rot_x(-_deg(50))
        else:
            raise ValueError(f"unknown humanoid style {style!r}")
        return r, dy

    return pose


def humanoid(
    style: str,
    path: Path,
    *,
    freq_hz: float = 1.0,
    phase: float = 0.0,
    seat_height: float | None = None,
) -> Skeletal:
    """A humanoid motion: ``style`` joint angles, ``path`` for the root (``seat_height``
    lowers the pelvis to sit)."""
    parents = tuple(p for _, p, _ in HUMAN_BONES)
    offsets = np.array([o for _, _, o in HUMAN_BONES], float)
    h = HIP_HEIGHT if seat_height is None else seat_height + 0.08
    return Skeletal(parents, offsets, human_pose(style, freq_hz, phase), path, h)


# -- dog --------------------------------------------------------------------------------------
DOG_BONES = (
    ("body", -1, (0.0, 0.0, 0.0)),
    ("head", 0, (0.0, 0.10, 0.30)),
    ("leg_fl", 0, (0.08, -0.06, 0.22)),
    ("leg_fr", 0, (-0.08, -0.06, 0.22)),
    ("leg_bl", 0, (0.08, -0.06, -0.22)),
    ("leg_br", 0, (-0.08, -0.06, -0.22)),
    ("tail", 0, (0.0, 0.08, -0.30)),
)
DOG_HEIGHT = 0.42


def dog_parts(coat=(0.62, 0.42, 0.20), belly=(0.85, 0.75, 0.60)) -> list[Part]:
    """A medium dog on :data:`DOG_BONES`."""
    fur = Material(solid(coat, 0.16, 30.0), gloss=0.05)
    light = Material(solid(belly, 0.12, 30.0), gloss=0.05)
    dark = Material(solid((0.04, 0.03, 0.03), 0.0), gloss=0.35)
    dark_fur = Material(solid(tuple(0.6 * np.asarray(coat)), 0.16, 30.0), gloss=0.05)
    parts = [
        Part(sphere(1.0), fur, (0, 0.0, 0), scale=(0.14, 0.15, 0.33), bone=0),
        Part(sphere(1.0), light, (0, -0.07, 0.02), scale=(0.10, 0.08, 0.24), bone=0),
        Part(sphere(1.0), fur, (0, 0.05, 0.04), scale=(0.09, 0.09, 0.11), bone=1, weight=1.4),
        Part(sphere(1.0), light, (0, 0.015, 0.14), scale=(0.05, 0.045, 0.08), bone=1, weight=1.4),
        Part(sphere(0.022), dark, (0, 0.035, 0.22), bone=1, weight=3),
        Part(sphere(0.012), dark, (0.04, 0.09, 0.12), bone=1, weight=3),
        Part(sphere(0.012), dark, (-0.04, 0.09, 0.12), bone=1, weight=3),
        # Floppy ears hanging at the sides of the head.
        Part(
            sphere(1.0),
            dark_fur,
            (0.085, 0.06, 0.02),
            rot=rot_z(_deg(20)),
            scale=(0.018, 0.075, 0.04),
            bone=1,
        ),
        Part(
            sphere(1.0),
            dark_fur,
            (-0.085, 0.06, 0.02),
            rot=rot_z(_deg(-20)),
            scale=(0.018, 0.075, 0.04),
            bone=1,
        ),
        Part(capsule(0.025, 0.22), fur, rot=rot_x(-1.0), bone=6),
    ]
    for b in (2, 3, 4, 5):
        parts += [
            Part(capsule(0.042, 0.30), fur, rot=DOWN, bone=b),
            Part(sphere(1.0), light, (0, -0.33, 0.02), scale=(0.045, 0.03, 0.06), bone=b),
        ]
    return parts


def dog(style: str, path: Path, *, freq_hz: float = 1.6) -> Skeletal:
    """A dog that ``walk`` s (trot, tail wagging) or ``wag`` s (standing, tail and head)."""

    def pose(t: float) -> tuple[list[np.ndarray], float]:
        ph = 2 * math.pi * freq_hz * t
        wag = rot_y(_deg(35 * math.sin(2 * math.pi * 3.2 * t)))
        r = [np.eye(3)] * len(DOG_BONES)
        r[6] = wag
        if style == "walk":
            a = _deg(24 * math.sin(ph))
            r[2], r[5] = rot_x(-a), rot_x(-a)  # diagonal pairs move together (a trot)
            r[3], r[4] = rot_x(a), rot_x(a)
            r[1] = rot_x(_deg(4 * math.sin(2 * ph)))
            return r, 0.015 * abs(math.cos(ph))
        if style == "wag":
            r[1] = rot_y(_deg(20 * math.sin(2 * math.pi * 0.3 * t))) @ rot_x(_deg(-8))
            r[0] = rot_z(_deg(3 * math.sin(2 * math.pi * 3.2 * t)))  # the wag shakes the hips
            return r, 0.005 * math.sin(2 * math.pi * 0.5 * t)
        raise ValueError(f"unknown dog style {style!r}")

    parents = tuple(p for _, p, _ in DOG_BONES)
    offsets = np.array([o for _, _, o in DOG_BONES], float)
    return Skeletal(parents, offsets, pose, path, DOG_HEIGHT)


# -- rigid motions ------------------------------------------------------------------------------
@dataclass(eq=False)
class Rigid(Motion):
    """One rigid body following ``fn(t) -> (R [3,3], T [3])``, optionally recoloured by
    ``colour(t, dc, means) -> dc``."""

    fn: Callable[[float], tuple[np.ndarray, np.ndarray]]
    colour: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        self.recolours = self.colour is not None

    def bones(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        r, tr = self.fn(t)
        return np.asarray(r, float)[None], np.asarray(tr, float)[None]

    def recolour(self, t: float, dc: np.ndarray, means: np.ndarray) -> np.ndarray:
        return dc if self.colour is None else self.colour(t, dc, means)


def bouncing(
    start: tuple[float, float],
    end: tuple[float, float],
    radius: float,
    height: float,
    bounce_s: float,
    travel_s: float,
    base_y: float = 0.0,
) -> Rigid:
    """A ball bouncing (``height`` > 0) or rolling (0) back and forth between two points
    (x, z) of a surface at ``base_y``, spinning as it rolls (angle = distance / radius)."""
    a = np.array([start[0], base_y, start[1]], float)
    b = np.array([end[0], base_y, end[1]], float)
    axis_dir = (b - a) / max(np.linalg.norm(b - a), 1e-9)
    roll_axis = np.cross([0.0, 1.0, 0.0], axis_dir)
    half = 0.5 * np.linalg.norm(b - a)

    def fn(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = half * math.sin(2 * math.pi * t / travel_s)  # signed distance from the middle
        u = (t / bounce_s) % 1.0
        y = radius + height * 4 * u * (1 - u)
        return axis_angle(roll_axis, float(s / radius)), (a + b) / 2 + axis_dir * s + [0, y, 0]

    return Rigid(fn)


def shaking(
    pos: tuple[float, float, float],
    amp_m: float = 0.03,
    freq_hz: float = 1.2,
    tilt_deg: float = 4.0,
    offset=(0.0, 0.0, 0.0),
    colour=None,
) -> Rigid:
    """A pan shaken back and forth on the hob (``offset``: a passenger's place in it)."""
    p0, off = np.asarray(pos, float), np.asarray(offset, float)

    def fn(t: float) -> tuple[np.ndarray, np.ndarray]:
        w = math.sin(2 * math.pi * freq_hz * t)
        r = rot_x(_deg(tilt_deg * w))
        return r, p0 + np.array([0.0, 0.0, amp_m * w]) + r @ off

    return Rigid(fn, colour)


def swinging(pivot: tuple[float, float, float], amp_deg: float, period_s: float) -> Rigid:
    """A pendulum hanging from ``pivot`` (local -y hangs down), swinging about z."""
    p = np.asarray(pivot, float)
    return Rigid(lambda t: (rot_z(_deg(amp_deg * math.sin(2 * math.pi * t / period_s))), p))


def spinning(pos: tuple[float, float, float], axis_rot: np.ndarray, period_s: float) -> Rigid:
    """Rotating about the local z axis once per ``period_s`` (a clock hand)."""
    p, base = np.asarray(pos, float), np.asarray(axis_rot, float)
    return Rigid(lambda t: (base @ rot_z(-2 * math.pi * t / period_s), p))


def browning(
    rate_per_s: float, start=(0.75, 0.30, 0.28), end=(0.35, 0.20, 0.12)
) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
    """A recolouring that cooks a steak from raw red to brown (residual colour)."""
    s_, e_ = np.asarray(start), np.asarray(end)

    def f(t: float, dc: np.ndarray, means: np.ndarray) -> np.ndarray:
        k = 1 - math.exp(-rate_per_s * t)
        rgb0 = dc * C0 + 0.5  # canonical (raw) colour with its texture
        rgb = rgb0 * ((1 - k) + k * (e_ / s_))[None]
        return rgb_to_sh_dc(np.clip(rgb, 0, 1))

    return f


# -- flame ----------------------------------------------------------------------------------------
@dataclass(eq=False)
class Flame(Motion):
    """A flickering flame at ``pos``: the body sways and stretches (non-colour change) and
    its emitted colour flickers with height and time (residual colour)."""

    pos: tuple[float, float, float]
    height: float
    seed: int = 0
    phases: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.deforms = True
        self.recolours = True
        self.phases = np.random.default_rng(self.seed).uniform(0, 2 * math.pi, 6)

    def bones(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.eye(3)[None], np.asarray(self.pos, float)[None]

    def _wave(self, t: float, k: int, f: float) -> float:
        return math.sin(2 * math.pi * f * t + self.phases[k])

    def deform(self, t, means, scales):
        h = np.clip(means[:, 1] / self.height, 0, 1)
        stretch = 1 + 0.12 * self._wave(t, 0, 2.3) + 0.06 * self._wave(t, 1, 5.7)
        out = means.copy()
        out[:, 1] *= stretch
        sway = h * h * self.height * 0.18
        out[:, 0] += sway * (self._wave(t, 2, 1.7) + 0.4 * np.sin(7 * h + 9 * t))
        out[:, 2] += sway * self._wave(t, 3, 2.1)
        sc = scales.copy()
        sc[:, 0] *= stretch  # the tangent axis is the flame's vertical
        return out, sc

    def recolour(self, t, dc, means):
        h = np.clip(means[:, 1] / self.height, 0, 1)
        flick = (
            0.85 + 0.12 * self._wave(t, 4, 9.0) + 0.08 * np.sin(13 * h - 17 * t + self.phases[5])
        )
        rgb = dc * C0 + 0.5
        rgb = rgb * flick[:, None]
        rgb[:, 1] *= 1 - 0.25 * h * (0.5 + 0.5 * self._wave(t, 5, 3.1))  # tips redden
        return ((rgb - 0.5) / C0).astype(np.float32)


def flame_parts(height: float = 0.22, radius: float = 0.06) -> list[Part]:
    """A flame's body: a teardrop of elongated, emissive, semi-transparent blobs."""
    glow = Material(
        gradient((1.0, 0.95, 0.55), (1.0, 0.40, 0.08), 0.0, height, 0.05),
        gloss=0.0,
        opacity=0.55,
        emissive=True,
        flat_ratio=1.5,
    )
    core = Material(
        gradient((0.55, 0.75, 1.0), (1.0, 0.9, 0.6), 0.0, height * 0.3, 0.02),
        gloss=0.0,
        opacity=0.6,
        emissive=True,
        flat_ratio=1.5,
    )
    return [
        Part(Blob(radius, height), glow),
        Part(Blob(radius * 0.45, height * 0.35), core, weight=0.6),
    ]


def ball_parts(
    radius: float, c1=(0.85, 0.35, 0.10), c2=(0.10, 0.08, 0.06), period_m: float | None = None
) -> list[Part]:
    """A ball: a basketball-like seam pattern (``c2`` bands) over ``c1``."""
    period = period_m or radius * 0.9
    return [Part(sphere(radius), Material(stripes(c2, c1, period, axis=0, duty=0.12), gloss=0.12))]


__all__ = [
    "Outfit",
    "humanoid",
    "humanoid_parts",
    "dog",
    "dog_parts",
    "bouncing",
    "shaking",
    "swinging",
    "spinning",
    "browning",
    "Flame",
    "flame_parts",
    "ball_parts",
    "ellipse_path",
    "standing",
    "Rigid",
    "Skeletal",
]
