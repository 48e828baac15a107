"""Priority of an object (paper Eq. 8): ``prio = dyn + prox + δ·age``, δ = 0.05.

* ``dyn`` is the stream's normalised dynamicity of the object in the current GOV (Eq. 3-4,
  in [0, 1]).
* ``prox`` is proximity normalised to [0, 1] over the visible objects of the frame:
  ``prox = 1 − (d − d_min) / (d_max − d_min)``, where ``d`` is the mean Euclidean distance
  from the camera centre to the object's Gaussians ("how close the Gaussians forming an
  object are to the viewpoint", §6.3), estimated from a fixed sample of them
  (:meth:`vegasim.playback.layout.StreamLayout.distance`). The nearest visible object gets
  1, the farthest 0; when every visible object is at the same distance each gets 1. (The
  mean, not the nearest point: a room's walls around the viewer are near at one point and
  far on average, and it is the average that says how much of the image they fill at what
  resolution.)
* ``age`` is the number of shown frames since the object was last computed,
  ``age = frame − last_computed_frame`` (1 for an object computed in the previous frame; the
  start-up pre-roll counts as frame −1). An object with no results yet has age 0 and is
  marked ``fresh``: every policy takes fresh objects first.
"""

from __future__ import annotations

import numpy as np

DELTA = 0.05  # the paper's aging coefficient δ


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
