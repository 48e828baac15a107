"""Objects of a synthetic scene: parts, motions and the one-time canonical build.

An :class:`ObjectSpec` lists the parts of one object (a shape, a material, where it sits in
the object's frame and which bone carries it) and its motion. :func:`build_object` samples
every part once into canonical Gaussians (``CanonObject``): in world space for static
objects, in bone-local frames for moving ones, sorted by bone so that each bone's Gaussians
are one contiguous slice the per-frame transform can work on in place.

A :class:`Motion` gives, at time ``t``, one rigid transform per bone (bone-local -> world)
and, optionally, a deformation of the local means/scales (a flame's flicker) and new DC
colours (a flame's emission, a steak browning): what residual colour has to carry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..base import Role
from .shading import Lighting, object_sh
from .surfaces import Shape, Surfels, surfel_geometry
from .textures import Material
from .xform import quat_mul, rotmat_to_quat

MIN_PART_GAUSSIANS = 12  # even a tiny part (a rim, an ear) needs a few to be seen


class Motion(ABC):
    """How an object moves. Subclasses override :meth:`bones` and optionally the rest."""

    n_bones: int = 1
    deforms: bool = False  # :meth:`deform` changes local means / scales
    recolours: bool = False  # :meth:`recolour` changes DC colours

    @abstractmethod
    def bones(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Per-bone rotations [B, 3, 3] and translations [B, 3] (local -> world) at ``t`` s."""

    def deform(
        self,
        t: float,
        means: np.ndarray,
        scales: np.ndarray,  # [n, 3], [n, 3]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Local means and scales at ``t`` from the canonical ones (default: unchanged)."""
        return means, scales

    def recolour(self, t: float, dc: np.ndarray, means: np.ndarray) -> np.ndarray:
        """DC SH coefficients [n, 3] at ``t`` from the canonical ones (default: unchanged)."""
        return dc


@dataclass(frozen=True, eq=False)
class Part:
    """One sampled surface of an object, placed in its bone's frame:
    ``p -> rot @ (scale * p) + pos``."""

    shape: Shape
    material: Material
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rot: np.ndarray = field(default_factory=lambda: np.eye(3))  # [3, 3]
    scale: tuple[float, float, float] | None = None
    bone: int = 0
    weight: float = 1.0  # point density relative to the object's other parts

    @property
    def area(self) -> float:
        s = 1.0 if self.scale is None else float(np.prod(self.scale)) ** (2 / 3)
        return self.shape.area * s * self.weight


@dataclass(frozen=True, eq=False)
class ObjectSpec:
    """An object to build: ``n`` Gaussians (at scale 1) over its parts. Static objects are
    placed in the world with ``rot``/``pos``; moving ones are placed by their motion."""

    name: str
    role: Role
    parts: Sequence[Part]
    n: int
    motion: Motion | None = None
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rot: np.ndarray = field(default_factory=lambda: np.eye(3))  # [3, 3]


@dataclass(frozen=True, eq=False)
class CanonObject:
    """One object's canonical Gaussians (see the module docstring)."""

    means: np.ndarray  # [n, 3] float32
    quats: np.ndarray  # [n, 4] float32
    scales: np.ndarray  # [n, 3] float32
    opacities: np.ndarray  # [n] float32
    sh: np.ndarray  # [n, 16, 3] float32
    bone_slices: tuple[tuple[int, int], ...]  # (start, stop) per bone, local indices

    @property
    def n(self) -> int:
        return int(self.means.shape[0])


def part_counts(parts: Sequence[Part], n: int) -> list[int]:
    """Split ``n`` Gaussians over parts by (weighted) area: a uniform density."""
    areas = np.array([p.area for p in parts])
    share = areas / areas.sum()
    return [max(MIN_PART_GAUSSIANS, int(round(n * s))) for s in share]


def build_object(
    spec: ObjectSpec, n: int, rng: np.random.Generator, lighting: Lighting
) -> CanonObject:
    """Sample, texture and shade an object's parts once (see the module docstring)."""
    place_r = np.asarray(spec.rot, np.float64)
    static = spec.motion is None
    chunks: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    for _k, (part, m) in enumerate(zip(spec.parts, part_counts(spec.parts, n))):
        s: Surfels = part.shape.sample(m, rng).transformed(part.rot, part.pos, part.scale)
        tex_seed = int(rng.integers(0, 2**31 - 1))
        albedo = part.material.albedo(s.points, s.uv, tex_seed)
        quats, scales = surfel_geometry(s, rng, flat_ratio=part.material.flat_ratio)
        means = s.points
        normals = s.normals
        if static:
            # Bake the world placement now: a static object costs nothing per frame.
            means = means @ place_r.T + np.asarray(spec.pos, np.float64)
            normals = normals @ place_r.T
            quats = quat_mul(rotmat_to_quat(place_r)[None], quats)
        sh = object_sh(albedo, normals, part.material, lighting, rng)
        op = part.material.opacity * rng.uniform(0.95, 1.0, s.n)
        chunks.append((part.bone, means, quats, scales, op, sh))
    n_bones = 1 if spec.motion is None else spec.motion.n_bones
    chunks.sort(key=lambda c: c[0])  # stable: parts keep their order within a bone
    slices, start = [], 0
    for b in range(n_bones):
        size = sum(len(c[1]) for c in chunks if c[0] == b)
        slices.append((start, start + size))
        start += size
    cat = lambda i: np.concatenate([c[i] for c in chunks]).astype(np.float32)  # noqa: E731
    return CanonObject(cat(1), cat(2), cat(3), cat(4), cat(5), tuple(slices))
