"""Quantisation of non-colour attributes in a stream's residual frames.

``encode_attr`` gives the tensors that store one attribute: float32 (``none``), float16
(``fp16``), or int16 with a ``.range`` companion (``int16``): per component, the values' (lo,
hi) in the attribute's code domain, which is the value itself for means, quaternions and
opacities and the natural log for scales (their precision is relative). ``decode_attr``
inverts it: quaternions are renormalised, opacities clamped to [0, 1]. docs/stream-format.md
gives the formulas for readers without vegasim.
"""

from __future__ import annotations

import numpy as np

from ..gaussians import row_norms

SCALE_FLOOR = 1e-8  # scales are quantised as log(max(s, SCALE_FLOOR))
INT16_LEVELS = 65535.0


def encode_attr(attr: str, values: np.ndarray, mode: str) -> dict[str, np.ndarray]:
    """The tensors that store one attribute [n, D] (or [n]) in ``mode`` (``none``, ``fp16``,
    ``int16``), keyed by suffix (``""`` and, for int16, ``".range"``)."""
    v = np.asarray(values, np.float32)
    if mode == "none":
        return {"": v}
    if mode == "fp16":
        return {"": v.astype(np.float16)}
    if mode != "int16":
        raise ValueError(f"unknown quantisation {mode!r}")
    code = _to_code(attr, v).astype(np.float64)
    flat = code.reshape(code.shape[0], -1)
    if flat.shape[0]:
        lo, hi = flat.min(axis=0), flat.max(axis=0)
    else:
        lo = hi = np.zeros(flat.shape[1])
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.rint((flat - lo) / span * INT16_LEVELS) - 32768.0
    q = np.clip(q, -32768, 32767).astype(np.int16).reshape(code.shape)
    rng = np.stack([lo, hi]).astype(np.float32)  # [2, D]
    return {"": q, ".range": rng}


def decode_attr(attr: str, stored: np.ndarray, rng: np.ndarray | None) -> np.ndarray:
    """Inverse of :func:`encode_attr`: float32 values of the attribute."""
    if stored.dtype == np.int16:
        if rng is None:
            raise ValueError(f"int16 {attr} without its .range tensor")
        lo, hi = rng[0].astype(np.float64), rng[1].astype(np.float64)
        flat = stored.reshape(stored.shape[0], -1).astype(np.float64)
        code = lo + (flat + 32768.0) / INT16_LEVELS * (hi - lo)
        return _from_code(attr, code.reshape(stored.shape).astype(np.float32))
    v = stored.astype(np.float32)
    if attr == "quats" and stored.dtype != np.float32:
        v = _unit(v)
    return v


def _to_code(attr: str, v: np.ndarray) -> np.ndarray:
    return np.log(np.maximum(v, SCALE_FLOOR)) if attr == "scales" else v


def _from_code(attr: str, c: np.ndarray) -> np.ndarray:
    if attr == "scales":
        return np.exp(c).astype(np.float32)
    if attr == "quats":
        return _unit(c)
    if attr == "opacities":
        return np.clip(c, 0.0, 1.0)
    return c


def _unit(q: np.ndarray) -> np.ndarray:  # [n, 4]
    n = row_norms(q)[:, None]
    return (q / np.where(n > 0, n, 1.0)).astype(np.float32)
