"""Object-level early culling (paper §6.2): each object's axis-aligned bounding box against
the six frustum planes, before any hash work.

A box is culled when it lies wholly outside one plane: for a plane ``n·x + d >= 0`` (inward
normal), the box corner furthest along ``n`` (the "p-vertex": ``hi`` where ``n_i >= 0``, else
``lo``) is outside. This is the standard conservative test: a box that straddles two planes
near a frustum corner may be kept although it is outside, never the other way round.
"""

from __future__ import annotations

import numpy as np


def cull_features(n_objects: int) -> dict[str, float]:
    """Cost features of one culling pass over ``n_objects`` boxes."""
    return {"objects": float(n_objects)}


def visible_boxes(boxes: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Which boxes are (possibly) inside the frustum.

    :param boxes: [K, 2, 3] float, ``boxes[k, 0]`` the low corner and ``boxes[k, 1]`` the
        high corner of object ``k``'s box in world space.
    :param planes: [6, 4] float, ``(n, d)`` with inward unit normals
        (:meth:`vegasim.camera.Camera.frustum_planes`).
    :returns: [K] bool, True where the box is not wholly outside any plane.
    """
    boxes = np.asarray(boxes, np.float64)
    planes = np.asarray(planes, np.float64)
    assert boxes.ndim == 3 and boxes.shape[1:] == (2, 3), f"boxes: [K, 2, 3], got {boxes.shape}"
    assert planes.shape == (6, 4), f"planes: [6, 4], got {planes.shape}"
    n = planes[:, :3]  # [6, 3]
    lo, hi = boxes[:, 0], boxes[:, 1]  # [K, 3]
    # p-vertex per (box, plane): hi where the normal component is >= 0, else lo.
    pos = n >= 0  # [6, 3]
    pv = np.where(pos[None], hi[:, None], lo[:, None])  # [K, 6, 3]
    dist = np.einsum("kpi,pi->kp", pv, n) + planes[None, :, 3]  # [K, 6]
    return (dist >= 0).all(axis=1)
