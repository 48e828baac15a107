"""Surface samplers: where a synthetic object's Gaussians sit and how they are oriented.

Trained 3DGS scenes put flat, anisotropic Gaussians on surfaces: the smallest axis along the
surface normal, the two in-plane axes about as long as the spacing to the neighbours so the
surface is closed. The samplers here place points at a near-uniform spacing ``d`` (jittered
grids on rectangles, rings of points on surfaces of revolution) and return, with each point,
its normal, its in-plane tangent and the local spacings along the two tangents; the object
builder turns those into Gaussian scales (see :func:`surfel_geometry`).

Two shape families cover every prop and actor:

- :class:`Rect` and :class:`Box` (flat faces: walls, floors, table tops, cabinets);
- :class:`Lathe`, a surface of revolution about local +y from an (r, y) profile: spheres,
  capsules, cylinders, cones, tori, bowls, plates, pots, bottles, heads and limbs.

:class:`Blob` fills a volume instead (a flame is not a surface).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .xform import rotmats_to_quats

# In-plane Gaussian std-dev as a fraction of the point spacing. With the ±0.3-cell jitter
# and ~0.95 opacity, 0.8 keeps every point of a surface seen head-on at least 97% opaque
# (tests/test_synth_surfaces.py measures it): closed, no holes, as a trained scene.
INPLANE_FRACTION = 0.8
# Normal-axis std-dev = in-plane / FLAT_RATIO ("a few times smaller", as trained 3DGS).
FLAT_RATIO = 4.0


@dataclass(frozen=True, eq=False)
class Surfels:
    """Points on a surface with their local frames (all arrays have N rows)."""

    points: np.ndarray  # [N, 3]
    normals: np.ndarray  # [N, 3] unit
    tangents: np.ndarray  # [N, 3] unit, orthogonal to normals
    spacing: np.ndarray  # [N, 2] point spacing along tangent and bitangent (metres)
    uv: np.ndarray  # [N, 2] surface coordinates in metres (for 2-D textures)

    @property
    def n(self) -> int:
        return int(self.points.shape[0])

    def transformed(
        self, rot: ArrayLike, trans: ArrayLike, scale: ArrayLike | None = None
    ) -> Surfels:
        """Apply ``p -> rot @ (scale * p) + trans`` (``scale`` [3] diagonal, optional);
        normals follow the inverse transpose, spacings stretch with the tangents."""
        p, nrm, tan, sp = self.points, self.normals, self.tangents, self.spacing
        if scale is not None and not np.allclose(scale, 1.0):
            s = np.asarray(scale, np.float64)
            bit = np.cross(nrm, tan)
            tan_s, bit_s = tan * s, bit * s
            p = p * s
            nrm = nrm / s
            nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
            sp = sp * np.stack(
                [np.linalg.norm(tan_s, axis=1), np.linalg.norm(bit_s, axis=1)], axis=1
            )
            tan = tan_s - (tan_s * nrm).sum(1, keepdims=True) * nrm
            tan = tan / np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
        rot = np.asarray(rot, np.float64)
        return Surfels(
            p @ rot.T + np.asarray(trans, np.float64), nrm @ rot.T, tan @ rot.T, sp, self.uv
        )

    @staticmethod
    def concat(parts: list[Surfels]) -> Surfels:
        return Surfels(
            *(
                np.concatenate([getattr(s, f) for s in parts])
                for f in ("points", "normals", "tangents", "spacing", "uv")
            )
        )


class Shape(ABC):
    """A surface that can be sampled with about ``n`` points."""

    @property
    @abstractmethod
    def area(self) -> float:
        """m² (for a Blob: the equivalent area that sets its share of points)."""

    @abstractmethod
    def sample(self, n: int, rng: np.random.Generator) -> Surfels:
        """About ``n`` surfels on the surface."""


# -- flat faces ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Rect(Shape):
    """A rectangle ``size_u × size_v`` centred at the origin in the local x-y plane, normal
    +z (place it with the part's transform)."""

    size_u: float
    size_v: float

    @property
    def area(self) -> float:
        return self.size_u * self.size_v

    def sample(self, n: int, rng: np.random.Generator) -> Surfels:
        d = math.sqrt(self.area / max(n, 1))
        nu = max(1, round(self.size_u / d))
        nv = max(1, round(self.size_v / d))
        du, dv = self.size_u / nu, self.size_v / nv
        iu, iv = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
        # Jitter within the cell (±0.3): regular enough to stay closed, irregular enough
        # not to alias like a printed grid.
        ju = rng.uniform(-0.3, 0.3, iu.size)
        jv = rng.uniform(-0.3, 0.3, iv.size)
        u = (iu.ravel() + 0.5 + ju) * du
        v = (iv.ravel() + 0.5 + jv) * dv
        m = u.size
        pts = np.stack([u - self.size_u / 2, v - self.size_v / 2, np.zeros(m)], axis=1)
        return Surfels(
            pts,
            np.tile([0.0, 0.0, 1.0], (m, 1)),
            np.tile([1.0, 0.0, 0.0], (m, 1)),
            np.tile([du, dv], (m, 1)),
            np.stack([u, v], axis=1),
        )


# Each box face: (rotation taking local +z to the face normal, its two sizes' axis indices).
_BOX_FACES = {
    "+x": (np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float), (2, 1)),
    "-x": (np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float), (2, 1)),
    "+y": (np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float), (0, 2)),
    "-y": (np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float), (0, 2)),
    "+z": (np.eye(3), (0, 1)),
    "-z": (np.array([[-1, 0, 0], [0, 1, 0], [0, 0, -1]], float), (0, 1)),
}


@dataclass(frozen=True)
class Box(Shape):
    """An axis-aligned box of ``size`` (x, y, z) centred at the origin; ``skip`` names faces
    never seen (``"-y"`` for a cabinet standing on the floor) so no points are wasted."""

    size: tuple[float, float, float]
    skip: tuple[str, ...] = ()
    inward: bool = False  # normals point inside (a room seen from within)

    def _faces(self) -> list[tuple[str, float, float]]:
        out = []
        for name, (_, (a, b)) in _BOX_FACES.items():
            if name not in self.skip:
                out.append((name, self.size[a], self.size[b]))
        return out

    @property
    def area(self) -> float:
        return sum(w * h for _, w, h in self._faces())

    def sample(self, n: int, rng: np.random.Generator) -> Surfels:
        d2 = self.area / max(n, 1)
        parts = []
        for name, w, h in self._faces():
            rot, _ = _BOX_FACES[name]
            axis = "xyz".index(name[1])
            off = np.zeros(3)
            off[axis] = (1 if name[0] == "+" else -1) * self.size[axis] / 2
            face = Rect(w, h).sample(max(1, round(w * h / d2)), rng)
            face = face.transformed(rot, off)
            if self.inward:
                face = Surfels(face.points, -face.normals, face.tangents, face.spacing, face.uv)
            parts.append(face)
        return Surfels.concat(parts)


# -- surfaces of revolution ---------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Lathe(Shape):
    """A surface of revolution about local +y.

    ``profile`` [P, 2] lists (r, y) from bottom to top, so the outward normal of a segment
    is (dy, -dr) in the (r, y) half-plane; ``normals`` [P, 2] (optional) gives smooth vertex
    normals (spheres), else each segment is flat (cylinders, cones). ``flip`` turns normals
    inward (a dome seen from inside). Points are laid on rings one spacing apart along the
    profile, each ring holding as many points as its circumference allows: an isotropic
    spacing everywhere, poles included.
    """

    profile: np.ndarray  # [P, 2]
    normals: np.ndarray | None = None  # [P, 2]
    flip: bool = False
    _seg: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        pr = np.asarray(self.profile, np.float64)
        d = np.diff(pr, axis=0)
        length = np.linalg.norm(d, axis=1)
        area = math.pi * (pr[:-1, 0] + pr[1:, 0]) * length
        self._seg.update(pr=pr, d=d, length=length, area=float(area.sum()))

    @property
    def area(self) -> float:
        return self._seg["area"]

    def sample(self, n: int, rng: np.random.Generator) -> Surfels:
        pr, d, length = self._seg["pr"], self._seg["d"], self._seg["length"]
        spacing = math.sqrt(self.area / max(n, 1))
        total = float(length.sum())
        n_rings = max(1, round(total / spacing))
        ds = total / n_rings
        s = (np.arange(n_rings) + 0.5) * ds
        cum = np.concatenate([[0.0], np.cumsum(length)])
        seg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(length) - 1)
        frac = (s - cum[seg]) / np.maximum(length[seg], 1e-12)
        ry = pr[seg] + frac[:, None] * d[seg]  # ring (r, y)
        tdir = d[seg] / np.maximum(length[seg], 1e-12)[:, None]  # profile direction
        if self.normals is not None:
            nv = np.asarray(self.normals, np.float64)
            nr = nv[seg] * (1 - frac[:, None]) + nv[seg + 1] * frac[:, None]
            nr /= np.maximum(np.linalg.norm(nr, axis=1, keepdims=True), 1e-12)
        else:
            nr = np.stack([tdir[:, 1], -tdir[:, 0]], axis=1)
        counts = np.maximum(1, np.round(2 * math.pi * ry[:, 0] / spacing)).astype(int)
        ring = np.repeat(np.arange(n_rings), counts)
        j = np.arange(ring.size) - np.repeat(np.cumsum(counts) - counts, counts)
        offset = rng.uniform(0, 1, n_rings)[ring] + rng.uniform(-0.3, 0.3, ring.size)
        theta = 2 * math.pi * (j + offset) / counts[ring]
        c, sn = np.cos(theta), np.sin(theta)
        r, y = ry[ring, 0], ry[ring, 1]
        # Jitter along the profile too, within the ring's band.
        s_j = rng.uniform(-0.3, 0.3, ring.size) * ds
        r = np.maximum(r + s_j * tdir[ring, 0], 0.0)
        y = y + s_j * tdir[ring, 1]
        pts = np.stack([r * c, y, r * sn], axis=1)
        radial = np.stack([c, np.zeros_like(c), sn], axis=1)
        nrm = nr[ring, 0:1] * radial + nr[ring, 1:2] * np.array([0.0, 1.0, 0.0])
        if self.flip:
            nrm = -nrm
        tan = np.stack([-sn, np.zeros_like(c), c], axis=1)
        circ = 2 * math.pi * np.maximum(ry[ring, 0], spacing / (2 * math.pi)) / counts[ring]
        sp = np.stack([np.maximum(circ, 0.5 * spacing), np.full(ring.size, ds)], axis=1)
        rmax = max(float(pr[:, 0].max()), 1e-6)
        uv = np.stack([theta * rmax, s[ring] + s_j], axis=1)
        return Surfels(pts, nrm, tan, sp, uv)


def _arc(r: float, a0: float, a1: float, k: int, cx: float = 0.0, cy: float = 0.0):
    """Points and outward normals of a circular arc in the (r, y) plane; angles from -y."""
    a = np.linspace(a0, a1, k)
    nrm = np.stack([np.sin(a), -np.cos(a)], axis=1)
    return np.stack([cx + r * nrm[:, 0], cy + r * nrm[:, 1]], axis=1), nrm


def sphere(radius: float, *, flip: bool = False, y0: float = -1.0, y1: float = 1.0) -> Lathe:
    """A sphere about the origin; ``y0``/``y1`` in [-1, 1] cut it to a zone (a hemisphere
    dome is ``y0=0``)."""
    a0, a1 = math.acos(-y0), math.acos(-y1)
    pts, nrm = _arc(radius, a0, a1, 33)
    return Lathe(pts, nrm, flip=flip)


def capsule(radius: float, length: float) -> Lathe:
    """A capsule along +y from y=0 to y=``length`` (end-cap centres), closed."""
    p0, n0 = _arc(radius, 0.0, math.pi / 2, 12)
    p1, n1 = _arc(radius, math.pi / 2, math.pi, 12, cy=length)
    return Lathe(np.concatenate([p0, p1]), np.concatenate([n0, n1]))


def cylinder(radius: float, height: float, *, bottom: bool = True, top: bool = True) -> Lathe:
    """A cylinder along +y from 0 to ``height``, with optional flat caps."""
    prof = ([[0.0, 0.0]] if bottom else []) + [[radius, 0.0], [radius, height]]
    prof += [[0.0, height]] if top else []
    return Lathe(np.array(prof))


def cone(r0: float, r1: float, height: float, *, bottom: bool = True, top: bool = False) -> Lathe:
    """A truncated cone along +y: radius ``r0`` at 0, ``r1`` at ``height``."""
    prof = ([[0.0, 0.0]] if bottom else []) + [[r0, 0.0], [r1, height]]
    prof += [[0.0, height]] if top else []
    return Lathe(np.array(prof))


def torus(major: float, minor: float) -> Lathe:
    """A torus about +y: tube of radius ``minor`` around a circle of radius ``major``."""
    pts, nrm = _arc(minor, 0.0, 2 * math.pi, 49, cx=major)
    return Lathe(pts, nrm)


def disk(radius: float) -> Lathe:
    """A flat disk of ``radius`` in the x-z plane, normal +y."""
    return Lathe(np.array([[radius, 0.0], [0.0, 0.0]]))


# -- volumes --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Blob(Shape):
    """A teardrop volume along +y (height ``height``, widest radius ``radius``) filled with
    small Gaussians elongated along y: a flame, smoke, a bush's foliage."""

    radius: float
    height: float

    @property
    def area(self) -> float:
        return 2 * math.pi * self.radius * self.height  # share of points ~ its side area

    def sample(self, n: int, rng: np.random.Generator) -> Surfels:
        h = rng.uniform(0, 1, n) ** 0.8
        prof = self.radius * np.sin(math.pi * np.minimum(h * 1.15, 1.0)) ** 0.7 + 1e-4
        rad = prof * np.sqrt(rng.uniform(0, 1, n))
        th = rng.uniform(0, 2 * math.pi, n)
        pts = np.stack([rad * np.cos(th), h * self.height, rad * np.sin(th)], axis=1)
        spacing = (math.pi * self.radius**2 * self.height / 2 / max(n, 1)) ** (1 / 3)
        # Blobs are elongated along y (the tangent); the "normal" is radial and the
        # material makes them only mildly flat (Material.flat_ratio).
        nrm = np.stack([np.cos(th), np.zeros(n), np.sin(th)], axis=1)
        tan = np.tile([0.0, 1.0, 0.0], (n, 1))
        sp = np.tile([3.0 * spacing, 1.5 * spacing], (n, 1))
        return Surfels(pts, nrm, tan, sp, np.stack([th, h], axis=1))


# -- Gaussian geometry ----------------------------------------------------------------------
def surfel_geometry(
    s: Surfels, rng: np.random.Generator, *, flat_ratio: float = FLAT_RATIO
) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions [N, 4] and linear scales [N, 3] for surfels: local axes (tangent,
    bitangent, normal), in-plane scales from the spacing (so neighbours overlap), the
    normal scale ``flat_ratio`` times smaller than the smaller in-plane one. A mild
    log-normal size jitter mimics the spread of a trained scene."""
    bit = np.cross(s.normals, s.tangents)
    rot = np.stack([s.tangents, bit, s.normals], axis=2)  # columns: u, v, n
    quats = rotmats_to_quats(rot)
    jitter = np.exp(rng.normal(0.0, 0.12, (s.n, 1)))
    inplane = INPLANE_FRACTION * s.spacing * jitter
    normal = inplane.min(axis=1, keepdims=True) / flat_ratio
    return quats, np.concatenate([inplane, normal], axis=1)
