"""Reconstruction of an object's non-colour attributes for the current frame (paper §6.2).

At a key frame, or on entering a GOV, every object is rebuilt from the key frame; in a
residual frame only the objects whose attributes the residual carries (the dynamic ones,
dyn > threshold) change. The cost is one ``reconstruct`` task per changed object; the real
computation asks the stream's GOV for the object's geometry at the frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def reconstruct_features(n_gaussians: int) -> dict[str, float]:
    """Cost features of rebuilding one object of ``n_gaussians``."""
    return {"gaussians": float(n_gaussians), "objects": 1.0}


def changed_objects(entering_gov: bool, dynamic: np.ndarray) -> np.ndarray:
    """Which objects' attributes must be rebuilt: all of them on entering a GOV (its key
    frame, or the first frame the player shows of it), else the dynamic ones.

    :param dynamic: [K] bool, objects whose attributes the GOV's residual frames carry.
    :returns: [K] bool.
    """
    dynamic = np.asarray(dynamic, bool)
    return np.ones_like(dynamic) if entering_gov else dynamic.copy()


def gov_switch_features(nbytes: int) -> dict[str, float]:
    """Cost features of loading a new GOV's big hash and MLP (``nbytes``)."""
    return {"bytes": float(nbytes)}


def reconstruct(gov: Any, frame: int, obj: int):
    """The object's non-colour attributes at ``frame`` from a loaded GOV (the codec's
    ``GovData.geometry``): a :class:`vegasim.gaussians.Gaussians` without meaningful SH."""
    return gov.geometry(frame, obj)
