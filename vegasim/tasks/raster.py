"""The final raster (on the GPU, after every other task of the frame): its cost features,
a cheap estimate of its Gaussian-tile pairs, and the blending order it uses.

**Tile-pair estimate.** The raster's cost depends on how many (Gaussian, 16×16 tile) pairs it
blends. The timeline must not depend on the real rendering (``--no-render`` gives the same
timeline), so the player estimates the pairs per visible object from what the stream's
manifest says about it: its Gaussian count ``N``, mean linear scale ``s`` (the mean over its
Gaussians of their largest axis) and bounding box. With ``d`` the distance from the camera to
the box centre (at least half the box's half-diagonal, and at least the rasterizer's 0.2 near
limit) and ``f`` the focal length in pixels, a Gaussian's screen standard deviation is
``σ = f·s/d``; the rasterizer's radius is ``r = 3·sqrt(σ² + 0.3)`` (its 0.3 px low-pass added to
the 2D covariance) and the square of half-side ``r`` touches on average
``((2r + 15)/16)²`` tiles (the expected span of ``getRect`` at a uniformly random position).
Only the part of the object on screen counts: ``v``, the fraction of the box's projected
rectangle inside the image, or, when the camera is inside or right next to the box (a room
around the viewer), the frustum's solid angle over 4π. So::

    tile_pairs ≈ N · v · ((2r + 15)/16)²

It ignores occlusion and the spread of scales, so it over-counts large, nearby, anisotropic
objects; frames.csv reports it next to the renderer's real count (``tile_pairs_est`` and
``tile_pairs_real``) so that the gap can be read off any run.

**Blending order.** Each drawn object contributes the order and depth keys of the last time
it was sorted (stale for a reused object); the raster merges those sorted lists by their keys
(:func:`merge_order`), as a GPU merge of per-object sorted runs would.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..camera import Camera
from ..gaussians import row_norms

TILE = 16
NEAR_Z = 0.2
COV2D_BLUR = 0.3


def raster_features(
    n_gaussians: int, tile_pairs: float, pixels: int, n_objects: int
) -> dict[str, float]:
    """Cost features of one raster of the frame's drawn objects."""
    return {
        "gaussians": float(n_gaussians),
        "tile_pairs": float(tile_pairs),
        "pixels": float(pixels),
        "objects": float(n_objects),
    }


def frustum_solid_angle_fraction(camera: Camera) -> float:
    """The camera frustum's solid angle over 4π (a rectangular pyramid:
    ``Ω = 4·asin(sin α · sin β)`` with half-angles α, β)."""
    a, b = camera.fov_x / 2, camera.fov_y / 2
    return 4.0 * math.asin(math.sin(a) * math.sin(b)) / (4.0 * math.pi)


# A box's 8 corners: corner c takes axis a from boxes[:, _CORNER[c, a], a] (low 0, high 1).
_CORNER = np.array([[i, j, m] for i in (0, 1) for j in (0, 1) for m in (0, 1)])  # [8, 3]
_AXIS = np.arange(3)[None, :]  # [1, 3]


_all, _min, _max = np.logical_and.reduce, np.minimum.reduce, np.maximum.reduce


def screen_fraction(boxes: np.ndarray, camera: Camera) -> np.ndarray:
    """Fraction [K] of each box's projected rectangle that lies inside the image; boxes with a
    corner at view depth <= 0.2 (the camera inside or beside them) get the frustum's solid
    angle fraction instead."""
    # Called once per frame on a few objects, so numpy's per-call overhead is the cost: the
    # ufuncs are called directly (np.clip(x, lo, hi) is maximum then minimum, bit for bit).
    boxes = np.asarray(boxes, np.float64)
    k = boxes.shape[0]
    corners = boxes[:, _CORNER, _AXIS]  # [K, 8, 3]
    v = (corners - camera.position) @ camera.rotation  # [K, 8, 3] view space
    z = v[..., 2]
    out = np.full(k, frustum_solid_angle_fraction(camera))
    front = _all(z > NEAR_Z, axis=1)
    if front.any():
        vf, zf = v[front], z[front]
        u = camera.fx * vf[..., 0] / zf + camera.width / 2
        w = camera.fy * vf[..., 1] / zf + camera.height / 2
        u0, u1, w0, w1 = _min(u, 1), _max(u, 1), _min(w, 1), _max(w, 1)
        area = np.maximum(u1 - u0, 1e-9) * np.maximum(w1 - w0, 1e-9)
        iu = np.maximum(np.minimum(u1, camera.width) - np.maximum(u0, 0), 0)
        iw = np.maximum(np.minimum(w1, camera.height) - np.maximum(w0, 0), 0)
        out[front] = np.minimum(np.maximum(iu * iw / area, 0.0), 1.0)
    return out


def estimate_tile_pairs(
    gaussians: np.ndarray, mean_scale: np.ndarray, boxes: np.ndarray, camera: Camera
) -> np.ndarray:
    """Estimated Gaussian-tile pairs [V] of visible objects (see the module docstring).

    :param gaussians: [V] Gaussian counts. :param mean_scale: [V] mean largest linear scale.
    :param boxes: [V, 2, 3] bounding boxes (lo, hi) at the frame.
    """
    boxes = np.asarray(boxes, np.float64)
    n = np.asarray(gaussians, np.float64)
    s = np.asarray(mean_scale, np.float64)
    assert boxes.shape == (n.shape[0], 2, 3), f"boxes: [V, 2, 3], got {boxes.shape}"
    centre = 0.5 * (boxes[:, 0] + boxes[:, 1])
    half_diag = 0.5 * row_norms(boxes[:, 1] - boxes[:, 0])
    d = row_norms(centre - camera.position)
    d = np.maximum(np.maximum(d, 0.5 * half_diag), NEAR_Z)
    sigma = 0.5 * (camera.fx + camera.fy) * s / d
    r = 3.0 * np.sqrt(sigma * sigma + COV2D_BLUR)
    span = (2.0 * r + TILE - 1) / TILE
    return n * screen_fraction(boxes, camera) * span * span


def merge_order(
    offsets: Sequence[int] | np.ndarray, orders: Sequence[np.ndarray], keys: Sequence[np.ndarray]
) -> np.ndarray:
    """One front-to-back sequence from per-object sorted lists.

    :param offsets: where each object's Gaussians start in the concatenated frame.
    :param orders: per object, [n_i] int local indices in its (possibly stale) sorted order.
    :param keys: per object, [n_i] float32 depth keys in that order (ascending).
    :returns: [Σ n_i] int64 global indices, merged by key (stable: ties keep object order).
    """
    if not orders:
        return np.zeros(0, np.int64)
    idx = np.concatenate([np.asarray(o, np.int64) + off for off, o in zip(offsets, orders)])
    return idx[merge_sequence(keys)]


def merge_sequence(keys: Sequence[np.ndarray]) -> np.ndarray:
    """The merge of :func:`merge_order` as positions in the concatenated lists: a stable
    sort of the float32 keys (ties keep object order)."""
    k = np.concatenate([np.asarray(x, np.float32) for x in keys])
    return np.argsort(k, kind="stable")
