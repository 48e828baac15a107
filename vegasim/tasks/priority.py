"""Priority of an object (paper Eq. 8): ``prio = dyn + prox + δ·age``, δ = 0.05.

* ``dyn`` is the stream's normalised dynamicity of the object in the current GOV (Eq. 3-4,
  in [0, 1]).
* ``prox`` is proximity normalised to [0, 1] over the visible objects of the frame:
  ``prox = 1 − (d − d_min) / (d_max − d_min)``, where ``d`` is the Euclidean distance from
  the camera centre to the closest point of the object's bounding box (0 when the camera is
  inside it). The nearest visible object gets 1, the farthest 0; when every visible object is
  at the same distance (one object, or the camera inside all boxes) each gets 1.
* ``age`` is the number of shown frames since the object was last computed,
  ``age = frame − last_computed_frame`` (1 for an object computed in the previous frame; the
  start-up pre-roll counts as frame −1). An object with no results yet has age 0 and is
  marked ``fresh``: every policy takes fresh objects first.
"""

from __future__ import annotations

import numpy as np

DELTA = 0.05  # the paper's aging coefficient δ


def box_distance(boxes: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Distance from ``point`` [3] to each box [K, 2, 3] (0 inside); returns [K] float64."""
    boxes = np.asarray(boxes, np.float64)
    p = np.asarray(point, np.float64).reshape(3)
    assert boxes.ndim == 3 and boxes.shape[1:] == (2, 3), f"boxes: [K, 2, 3], got {boxes.shape}"
    gap = np.maximum(np.maximum(boxes[:, 0] - p, p - boxes[:, 1]), 0.0)  # [K, 3]
    return np.sqrt((gap * gap).sum(axis=1))


def box_centre_distance(boxes: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Distance from ``point`` [3] to each box's centre [K, 2, 3] -> [K] float64."""
    boxes = np.asarray(boxes, np.float64)
    c = 0.5 * (boxes[:, 0] + boxes[:, 1])
    return np.linalg.norm(c - np.asarray(point, np.float64).reshape(1, 3), axis=1)


def proximity(distance: np.ndarray) -> np.ndarray:
    """Normalised proximity [V] in [0, 1] from distances [V] (see the module docstring)."""
    d = np.asarray(distance, np.float64)
    if d.size == 0:
        return d.copy()
    lo, hi = float(d.min()), float(d.max())
    if hi - lo <= 0.0:
        return np.ones_like(d)
    return 1.0 - (d - lo) / (hi - lo)


def priority(dyn: np.ndarray, prox: np.ndarray, age: np.ndarray, delta: float = DELTA) -> np.ndarray:
    """Eq. 8 elementwise: ``dyn + prox + delta·age`` (all [V])."""
    return np.asarray(dyn, np.float64) + np.asarray(prox, np.float64) + delta * np.asarray(age, np.float64)
