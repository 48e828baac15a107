"""Priority of an object (paper Eq. 8): ``prio = dyn + prox + δ·age``, δ = 0.05.

* ``dyn`` is the stream's normalised dynamicity of the object in the current GOV (Eq. 3-4,
  in [0, 1]).
* ``prox`` is proximity normalised to [0, 1] over the visible objects of the frame:
  ``prox = 1 − (d − d_min) / (d_max − d_min)``. ``d`` is, by ``player.proximity``, the
  Euclidean distance from the camera centre to the closest point of the object's bounding
  box (``box``, the default: 0 when the camera is inside it), or the mean distance to the
  object's Gaussians estimated from a fixed sample of them (``gaussians``:
  :meth:`vegasim.playback.layout.StreamLayout.distance`). The paper says both "how close the
  Gaussians forming an object are to the viewpoint" and "objects closer to the viewpoint
  have a greater impact on visual quality"; a room around the viewer is near by the second
  and far on average by the first. The nearest visible object gets 1, the farthest 0; when
  every visible object is at the same distance each gets 1.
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


def proximity(distance: np.ndarray) -> np.ndarray:
    """Normalised proximity [V] in [0, 1] from distances [V] (see the module docstring)."""
    d = np.asarray(distance, np.float64)
    if d.size == 0:
        return d.copy()
    lo, hi = float(d.min()), float(d.max())
    if hi - lo <= 0.0:
        return np.ones_like(d)
    return 1.0 - (d - lo) / (hi - lo)


def priority(
    dyn: np.ndarray, prox: np.ndarray, age: np.ndarray, delta: float = DELTA
) -> np.ndarray:
    """Eq. 8 elementwise: ``dyn + prox + delta·age`` (all [V])."""
    return (
        np.asarray(dyn, np.float64)
        + np.asarray(prox, np.float64)
        + delta * np.asarray(age, np.float64)
    )
