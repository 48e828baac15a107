"""The Gaussians record: the arrays of one frame of a 3DGS scene.

Conventions (those of the original 3DGS code once its activations are applied):

- ``means``      [N, 3] float32, world space.
- ``quats``      [N, 4] float32, unit quaternions in w, x, y, z order.
- ``scales``     [N, 3] float32, linear (the PLY stores their log).
- ``opacities``  [N]    float32 in [0, 1] (the PLY stores their logit).
- ``sh``         [N, K, 3] float32, K = (degree + 1)^2 in {1, 4, 9, 16}; ``sh[:, 0]`` is the
  DC term, and the colour is ``SH · basis + 0.5`` clamped at 0, as in 3DGS.
- ``object_ids`` [N] int32, the object each Gaussian belongs to.

The record is frozen and validated on construction; arrays are made read-only so that a
frame handed to a policy or cached between runs cannot be changed behind anyone's back.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np


def row_norms(a: np.ndarray) -> np.ndarray:
    """Euclidean length of each row of ``a`` [n, d] (d small), in ``a``'s float dtype.

    The bits of ``np.linalg.norm(a, axis=1)``: a row's squares added in column order and the
    square root of the sum. numpy's reduction over the short axis does exactly that, and is
    the cheaper call for a few rows (a frame's object boxes: 3 µs against 6 for 8 rows); over
    many rows adding the columns as whole arrays is (2.7x faster for 1M rows of 3 or 4)."""
    if a.shape[0] < 256:
        return np.sqrt(np.add.reduce(a * a, axis=1))
    acc = a[:, 0] * a[:, 0]
    for j in range(1, a.shape[1]):
        acc = acc + a[:, j] * a[:, j]
    return np.sqrt(acc)


SH_COUNTS = {1: 0, 4: 1, 9: 2, 16: 3}  # K -> degree


def sh_degree_of(k: int) -> int:
    """SH degree for K coefficients per channel; raises ``ValueError`` for other K."""
    if k not in SH_COUNTS:
        raise ValueError(f"SH coefficient count {k} is not (degree+1)^2 for degree 0..3")
    return SH_COUNTS[k]


def _ro(a: np.ndarray, dtype) -> np.ndarray:
    """A contiguous read-only view (no copy when the dtype and layout already fit)."""
    a = np.ascontiguousarray(a, dtype=dtype)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Gaussians:
    """One frame's Gaussians (see the module docstring for units and layouts)."""

    means: np.ndarray  # [N, 3]
    quats: np.ndarray  # [N, 4] wxyz, unit
    scales: np.ndarray  # [N, 3] linear
    opacities: np.ndarray  # [N] in [0, 1]
    sh: np.ndarray  # [N, K, 3]
    object_ids: np.ndarray  # [N] int32

    @classmethod
    def _prechecked(
        cls,
        means: np.ndarray,
        quats: np.ndarray,
        scales: np.ndarray,
        opacities: np.ndarray,
        sh: np.ndarray,
        object_ids: np.ndarray,
    ) -> Gaussians:
        """The record without ``__post_init__``'s checks, for a reader that has made them all
        itself (vegasim.scene.ply's decode kernel: shapes, finite values, unit quaternions,
        scales >= 0, opacities in [0, 1]); they cost a 250K-Gaussian PLY read a quarter of its
        time. The arrays must already have their dtypes; they are made read-only here."""
        g = object.__new__(cls)
        for name, a in (
            ("means", means),
            ("quats", quats),
            ("scales", scales),
            ("opacities", opacities),
            ("sh", sh),
            ("object_ids", object_ids),
        ):
            object.__setattr__(g, name, _ro(a, a.dtype))
        return g

    def __post_init__(self) -> None:
        f32 = np.float32
        object.__setattr__(self, "means", _ro(self.means, f32))
        object.__setattr__(self, "quats", _ro(self.quats, f32))
        object.__setattr__(self, "scales", _ro(self.scales, f32))
        object.__setattr__(self, "opacities", _ro(self.opacities, f32))
        object.__setattr__(self, "sh", _ro(self.sh, f32))
        object.__setattr__(self, "object_ids", _ro(self.object_ids, np.int32))
        n = self.means.shape[0]
        expect = {
            "means": (n, 3),
            "quats": (n, 4),
            "scales": (n, 3),
            "opacities": (n,),
            "object_ids": (n,),
        }
        for name, shape in expect.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(f"Gaussians.{name} has shape {got}, expected {shape}")
        if self.sh.ndim != 3 or self.sh.shape[0] != n or self.sh.shape[2] != 3:
            raise ValueError(f"Gaussians.sh has shape {self.sh.shape}, expected ({n}, K, 3)")
        sh_degree_of(self.sh.shape[1])
        for name in ("means", "quats", "scales", "opacities", "sh"):
            a = getattr(self, name)
            if a.size and not np.isfinite(a).all():
                bad = int(np.argwhere(~np.isfinite(a.reshape(n, -1)).all(axis=1))[0, 0])
                raise ValueError(f"Gaussians.{name} is not finite (first at Gaussian {bad})")
        if n:
            qn = row_norms(self.quats)
            if np.abs(qn - 1.0).max() > 1e-3:
                raise ValueError("Gaussians.quats must be unit quaternions (normalise on load)")
            if self.scales.min() < 0:
                raise ValueError("Gaussians.scales must be non-negative (linear, not log)")
            if self.opacities.min() < 0 or self.opacities.max() > 1:
                raise ValueError("Gaussians.opacities must lie in [0, 1] (activated, not logit)")

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of Gaussians."""
        return int(self.means.shape[0])

    def __len__(self) -> int:
        return self.n

    @property
    def sh_degree(self) -> int:
        """SH degree (0..3) from the coefficient count."""
        return sh_degree_of(self.sh.shape[1])

    # -- slicing -------------------------------------------------------------------------
    def take(self, index: np.ndarray | slice) -> Gaussians:
        """The Gaussians at ``index`` (an integer array, a boolean mask or a slice)."""
        return Gaussians(
            self.means[index],
            self.quats[index],
            self.scales[index],
            self.opacities[index],
            self.sh[index],
            self.object_ids[index],
        )

    @cached_property
    def object_index(self) -> dict[int, np.ndarray]:
        """Object id -> indices of its Gaussians (ascending), computed once."""
        order = np.argsort(self.object_ids, kind="stable")
        ids, starts = np.unique(self.object_ids[order], return_index=True)
        bounds = list(starts[1:]) + [self.n]
        return {int(i): order[s:e] for i, s, e in zip(ids, starts, bounds)}

    @property
    def objects(self) -> list[int]:
        """Sorted object ids present in this frame."""
        return sorted(self.object_index)

    def select_objects(self, ids: Iterable[int]) -> Gaussians:
        """The Gaussians of the given objects, concatenated in the order given."""
        parts = [self.object_index[int(i)] for i in ids if int(i) in self.object_index]
        idx = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
        return self.take(idx)

    def with_(self, **changes: np.ndarray) -> Gaussians:
        """A copy with some arrays replaced (validated again)."""
        return replace(self, **changes)

    def with_sh_degree(self, degree: int) -> Gaussians:
        """A copy truncated or zero-padded to SH ``degree``."""
        k = (degree + 1) ** 2
        sh = self.sh[:, :k]
        if sh.shape[1] < k:
            sh = np.concatenate([sh, np.zeros((self.n, k - sh.shape[1], 3), np.float32)], 1)
        return self.with_(sh=sh)

    # -- building ------------------------------------------------------------------------
    @staticmethod
    def concat(parts: Sequence[Gaussians]) -> Gaussians:
        """Concatenate frames or objects; SH is padded to the highest degree present."""
        if not parts:
            return Gaussians.empty()
        k = max(p.sh.shape[1] for p in parts)
        parts = [p if p.sh.shape[1] == k else p.with_sh_degree(sh_degree_of(k)) for p in parts]
        return Gaussians(
            np.concatenate([p.means for p in parts]),
            np.concatenate([p.quats for p in parts]),
            np.concatenate([p.scales for p in parts]),
            np.concatenate([p.opacities for p in parts]),
            np.concatenate([p.sh for p in parts]),
            np.concatenate([p.object_ids for p in parts]),
        )

    @staticmethod
    def empty(sh_degree: int = 3) -> Gaussians:
        """A record with no Gaussians."""
        k = (sh_degree + 1) ** 2
        z = np.zeros
        return Gaussians(z((0, 3)), z((0, 4)), z((0, 3)), z(0), z((0, k, 3)), z(0, np.int32))

    @property
    def nbytes_3dgs(self) -> int:
        """Size of this frame as per-frame 3DGS counts it: 59 float32 per Gaussian (paper)."""
        return self.n * 59 * 4


def normalize_quats(q: np.ndarray) -> np.ndarray:
    """Normalise quaternions [N, 4]; raises ``ValueError`` naming the first zero one."""
    q = np.asarray(q, dtype=np.float32)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if q.shape[0] and (norm <= 0).any():
        raise ValueError(f"zero quaternion at Gaussian {int(np.argmax(norm[:, 0] <= 0))}")
    return q / norm


def rgb_to_sh_dc(rgb: np.ndarray) -> np.ndarray:
    """DC SH coefficient giving colour ``rgb`` (the 3DGS RGB2SH: (rgb - 0.5) / C0)."""
    return (np.asarray(rgb, np.float32) - 0.5) / np.float32(0.28209479177387814)
