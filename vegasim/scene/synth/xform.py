"""Vectorised rotation helpers for the synthetic generator.

Quaternions are (w, x, y, z), as in :mod:`vegasim.gaussians`; rotation matrices rotate column
vectors (``R @ p``), so a row array of points transforms as ``P @ R.T``.
:mod:`vegasim.camera` has the scalar conversions; these are the batched ones the generator
needs once per Gaussian at build time and once per bone per frame.
"""

from __future__ import annotations

import math

import numpy as np


def rot_x(a: float) -> np.ndarray:
    """Rotation by ``a`` radians about +x (3x3, float64)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` radians about +y (3x3, float64)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by ``a`` radians about +z (3x3, float64)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def axis_angle(axis: np.ndarray, a: float) -> np.ndarray:
    """Rotation by ``a`` radians about ``axis`` [3] (Rodrigues; 3x3, float64)."""
    k = np.asarray(axis, np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * (kx @ kx)


def frame_from_normal(n: np.ndarray) -> np.ndarray:
    """A rotation (3x3) whose third column is the unit vector ``n`` [3] (first two arbitrary
    but deterministic): maps a local +z to ``n``."""
    n = np.asarray(n, np.float64)
    n = n / np.linalg.norm(n)
    helper = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(n, u), n], axis=1)


def rotmats_to_quats(r: np.ndarray) -> np.ndarray:
    """Rotation matrices [N, 3, 3] -> unit quaternions [N, 4] (w, x, y, z), w >= 0.

    Shepperd's method, branch-free over the batch: each row uses the largest of the four
    candidate denominators, which keeps the division well conditioned."""
    r = np.asarray(r, np.float64)
    m00, m11, m22 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        axis=1,
    )
    which = np.argmax(cand, axis=1)
    s = np.sqrt(np.maximum(cand[np.arange(len(r)), which], 1e-12)) * 2  # = 4·|component|
    q = np.empty((len(r), 4))
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s01, s02, s12 = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    rows = [
        (0.25 * s, d21 / s, d02 / s, d10 / s),
        (d21 / s, 0.25 * s, s01 / s, s02 / s),
        (d02 / s, s01 / s, 0.25 * s, s12 / s),
        (d10 / s, s02 / s, s12 / s, 0.25 * s),
    ]
    for k, comps in enumerate(rows):
        sel = which == k
        for c in range(4):
            q[sel, c] = comps[c][sel]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    return q


def rotmat_to_quat(r: np.ndarray) -> np.ndarray:
    """One rotation matrix [3, 3] -> unit quaternion [4] (w, x, y, z)."""
    return rotmats_to_quats(np.asarray(r)[None])[0]


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions [..., 4] (broadcasting): the rotation ``b``
    followed by ``a``."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_mul_left(q: np.ndarray, qs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``q ⊗ qs`` for one quaternion ``q`` [4] and many ``qs`` [N, 4], as a 4x4 matrix
    product (the per-frame hot path: one BLAS call instead of sixteen array ops)."""
    w, x, y, z = (float(v) for v in q)
    left = np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]], dtype=qs.dtype)
    return np.matmul(qs, left.T, out=out)
