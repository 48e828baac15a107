"""Procedural textures and materials.

An albedo function maps object-local points [N, 3] (metres) and surface coordinates
[N, 2] (metres along the surface) to RGB [N, 3] in [0, 1], deterministically from an
integer seed. Solid textures (wood, noise) read the 3-D point so that grain runs on across
a box's edges; printed patterns (tiles, lines, plaid) read the surface coordinates.

The noise is hashed value noise (integer lattice, smoothstep-trilinear), vectorised in
numpy: no global random state, the same seed gives the same texture on every machine.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .surfaces import FLAT_RATIO

Albedo = Callable[[np.ndarray, np.ndarray, int], np.ndarray]
RGB = Sequence[float]

_M32 = np.uint64(0xFFFFFFFF)


def _hash(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """Lattice hash -> [0, 1) (a murmur-style integer mix of the cell and the seed)."""
    h = (
        ix.astype(np.int64).astype(np.uint64) * np.uint64(0x8DA6B343)
        + iy.astype(np.int64).astype(np.uint64) * np.uint64(0xD8163841)
        + iz.astype(np.int64).astype(np.uint64) * np.uint64(0xCB1AB31F)
        + np.uint64((seed * 0x165667B1 + 0x27D4EB2F) & 0xFFFFFFFF)
    ) & _M32
    h ^= h >> np.uint64(13)
    h = (h * np.uint64(0x5BD1E995)) & _M32
    h ^= h >> np.uint64(15)
    return h.astype(np.float64) / 4294967296.0


def value_noise(p: np.ndarray, freq: float, seed: int) -> np.ndarray:
    """Smooth value noise in [0, 1] at points ``p`` [N, 3] with ``freq`` cells per metre."""
    q = np.asarray(p, np.float64) * freq
    i = np.floor(q)
    f = q - i
    f = f * f * (3 - 2 * f)
    i = i.astype(np.int64)
    out = np.zeros(len(q))
    for dx in (0, 1):
        wx = f[:, 0] if dx else 1 - f[:, 0]
        for dy in (0, 1):
            wy = f[:, 1] if dy else 1 - f[:, 1]
            for dz in (0, 1):
                wz = f[:, 2] if dz else 1 - f[:, 2]
                out += wx * wy * wz * _hash(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz, seed)
    return out


def fbm(p: np.ndarray, freq: float, seed: int, octaves: int = 4) -> np.ndarray:
    """Fractal sum of :func:`value_noise` octaves, normalised to [0, 1]."""
    total, amp, norm = np.zeros(len(p)), 1.0, 0.0
    for o in range(octaves):
        total += amp * value_noise(p, freq * 2**o, seed + 7919 * o)
        norm += amp
        amp *= 0.5
    return total / norm


def _mix(a: RGB, b: RGB, t: np.ndarray) -> np.ndarray:
    a_, b_ = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a_ + (b_ - a_) * np.clip(t, 0, 1)[:, None]


def _uv3(uv: np.ndarray) -> np.ndarray:
    return np.concatenate([uv, np.zeros((len(uv), 1))], axis=1)


# -- albedo factories ------------------------------------------------------------------------
def solid(rgb: RGB, var: float = 0.06, freq: float = 8.0) -> Albedo:
    """A colour with gentle low-frequency variation (paint, plastic, plaster)."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        n = fbm(p, freq, seed, 3) - 0.5
        return np.asarray(rgb, np.float64) * (1 + 2 * var * n)[:, None]

    return f


def wood(
    light: RGB = (0.62, 0.42, 0.24),
    dark: RGB = (0.40, 0.24, 0.12),
    ring_m: float = 0.012,
    grain_axis: int = 0,
) -> Albedo:
    """Wood: growth rings around an axis along ``grain_axis``, warped by noise, with fine
    streaks along the grain."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        a, b = [k for k in range(3) if k != grain_axis]
        warp = fbm(p * np.where(np.arange(3) == grain_axis, 0.15, 1.0), 3.0, seed, 3)
        r = np.hypot(p[:, a] + 0.37, p[:, b] - 0.53) / ring_m + 6 * warp
        ring = 0.5 + 0.5 * np.sin(2 * math.pi * r)
        streak = value_noise(p * np.where(np.arange(3) == grain_axis, 2.0, 60.0), 1.0, seed + 3)
        return _mix(light, dark, 0.75 * ring**3 + 0.25 * streak)

    return f


def tiles(
    c1: RGB,
    c2: RGB | None = None,
    grout: RGB = (0.75, 0.74, 0.70),
    size_m: float = 0.3,
    grout_m: float = 0.012,
    var: float = 0.08,
) -> Albedo:
    """Square tiles on the surface coordinates, a checker when ``c2`` is given, grout lines
    between them and a per-tile tint so the floor does not look printed."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        cell = np.floor(uv / size_m)
        fr = uv / size_m - cell
        parity = (cell[:, 0] + cell[:, 1]) % 2
        base = _mix(c1, c2 if c2 is not None else c1, parity)
        tint = value_noise(_uv3(cell + 0.5), 1.0, seed) - 0.5
        base = base * (1 + 2 * var * tint)[:, None]
        base = base * (1 + 0.08 * (fbm(p, 12.0, seed + 1, 2) - 0.5))[:, None]
        edge = np.minimum(np.minimum(fr, 1 - fr).min(axis=1) * size_m / max(grout_m, 1e-9), 1.0)
        g = np.asarray(grout, np.float64)[None]
        return g * (1 - edge[:, None]) + base * edge[:, None]

    return f


def checker(c1: RGB, c2: RGB, size_m: float = 0.2) -> Albedo:
    """A plain checkerboard (no grout)."""
    return tiles(c1, c2, size_m=size_m, grout_m=0.0, var=0.03)


def fabric(
    rgb: RGB, stripe: RGB | None = None, period_m: float = 0.08, weave_m: float = 0.01
) -> Albedo:
    """Cloth: a soft weave ripple and noise; with ``stripe`` a plaid of two colours."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        weave = 0.5 + 0.25 * (
            np.sin(2 * math.pi * uv[:, 0] / weave_m) + np.sin(2 * math.pi * uv[:, 1] / weave_m)
        )
        noise = fbm(p, 20.0, seed, 3)
        base = np.asarray(rgb, np.float64)[None].repeat(len(p), 0)
        if stripe is not None:
            band = ((np.floor(uv / period_m) % 3) == 0).astype(float)
            t = np.clip(0.55 * band[:, 0] + 0.55 * band[:, 1], 0, 1)
            base = _mix(rgb, stripe, t)
        return base * (0.88 + 0.12 * weave + 0.15 * (noise - 0.5))[:, None]

    return f


def skin(tone: RGB = (0.80, 0.60, 0.48)) -> Albedo:
    """Skin: a tone with reddish low-frequency blotches and fine pores."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        blotch = fbm(p, 10.0, seed, 3) - 0.5
        pores = value_noise(p, 120.0, seed + 1) - 0.5
        c = np.asarray(tone, np.float64)[None] * (1 + 0.10 * blotch + 0.04 * pores)[:, None]
        c[:, 0] *= 1 + 0.06 * blotch
        return c

    return f


def metal(rgb: RGB = (0.72, 0.73, 0.75), brush_axis: int = 0) -> Albedo:
    """Brushed metal: streaks along ``brush_axis`` (noise stretched along it)."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        stretch = np.where(np.arange(3) == brush_axis, 2.0, 150.0)
        streak = value_noise(p * stretch, 1.0, seed) - 0.5
        broad = fbm(p, 4.0, seed + 2, 2) - 0.5
        return np.asarray(rgb, np.float64) * (1 + 0.10 * streak + 0.10 * broad)[:, None]

    return f


def foliage(light: RGB = (0.35, 0.58, 0.22), dark: RGB = (0.10, 0.28, 0.08)) -> Albedo:
    """Leaves: large clumps of light and dark green."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        t = fbm(p, 25.0, seed, 3)
        return _mix(dark, light, (t - 0.25) * 1.8)

    return f


def stripes(c1: RGB, c2: RGB, period_m: float, axis: int = 1, duty: float = 0.5) -> Albedo:
    """Bands across the object-local ``axis`` (a beach ball, a striped towel, a shirt)."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        t = (p[:, axis] / period_m) % 1.0 < duty
        return _mix(c1, c2, t.astype(float)) * (1 + 0.05 * (fbm(p, 10, seed, 2) - 0.5))[:, None]

    return f


def lines(
    base: Albedo,
    line: RGB,
    segments: Sequence[tuple[float, float, float, float]] = (),
    circles: Sequence[tuple[float, float, float]] = (),
    width_m: float = 0.05,
) -> Albedo:
    """Painted lines over another albedo, in surface coordinates: straight ``segments``
    (u0, v0, u1, v1) and ``circles`` (u, v, radius) of ``width_m`` (court markings)."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        c = base(p, uv, seed)
        dist = np.full(len(p), np.inf)
        for u0, v0, u1, v1 in segments:
            a, b = np.array([u0, v0]), np.array([u1, v1])
            t = np.clip(((uv - a) @ (b - a)) / max(float((b - a) @ (b - a)), 1e-12), 0, 1)
            dist = np.minimum(dist, np.linalg.norm(uv - a - t[:, None] * (b - a), axis=1))
        for cu, cv, r in circles:
            dist = np.minimum(dist, np.abs(np.hypot(uv[:, 0] - cu, uv[:, 1] - cv) - r))
        on = np.clip(1.5 - dist / (width_m / 2), 0, 1)
        return c * (1 - on[:, None]) + np.asarray(line, np.float64) * on[:, None]

    return f


def gradient(bottom: RGB, top: RGB, y0: float, y1: float, var: float = 0.03) -> Albedo:
    """A vertical blend (sky through a window, a dome's light falloff)."""

    def f(p: np.ndarray, uv: np.ndarray, seed: int) -> np.ndarray:
        t = (p[:, 1] - y0) / (y1 - y0)
        return _mix(bottom, top, t) * (1 + 2 * var * (fbm(p, 2.0, seed, 2) - 0.5))[:, None]

    return f


def panels(c: RGB, seam: RGB, size_m: float = 0.9, seam_m: float = 0.03) -> Albedo:
    """Panelled walls (the Panoptic dome's hexagon-ish panels, seen as a grid)."""
    return tiles(c, None, grout=seam, size_m=size_m, grout_m=seam_m, var=0.05)


# -- materials -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Material:
    """How a part looks: its albedo, how glossy it is, how opaque.

    ``gloss`` is the amplitude of the specular lobe projected into the SH bands 1-3 (0 is
    matte); ``emissive`` parts ignore the lighting (flames, a window's sky); ``flat_ratio``
    is how many times thinner the Gaussians are along the normal than across it."""

    albedo: Albedo
    gloss: float = 0.04
    shininess: float = 6.0
    opacity: float = 0.97
    emissive: bool = False
    flat_ratio: float = FLAT_RATIO
    spec_tint: float = 0.0  # 0: white highlights (dielectric); 1: albedo-tinted (metal)


def matte(rgb: RGB, var: float = 0.06) -> Material:
    """A matte painted surface."""
    return Material(solid(rgb, var), gloss=0.03)


def ceramic(rgb: RGB) -> Material:
    """Glazed ceramic: plain colour, strong white highlights."""
    return Material(solid(rgb, 0.03), gloss=0.28, shininess=10.0)


def steel(rgb: RGB = (0.70, 0.71, 0.73)) -> Material:
    """Brushed steel: tinted, very glossy."""
    return Material(metal(rgb), gloss=0.40, shininess=8.0, spec_tint=0.7)
