"""Depth sort of one object's Gaussians (the paper's sorting task).

Keys are view-space depths (``z`` in OpenCV camera axes) of the object's *current* means,
as float32; the order is ascending (front to back), stable. The sort needs geometry only,
not colour, so it never waits for the MLP (docs/player.md, "A frame"). A reused object
keeps the order and keys it was last sorted with; the raster merges every object's list by
those keys (:func:`vegasim.tasks.raster.merge_order`).
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..soc.latency import n_log2_n


def sort_features(n_gaussians: int) -> dict[str, float]:
    """Cost features of sorting ``n_gaussians``: the count (a GPU radix sort) and
    ``n·log2 n`` (the CPU quicksort); each latency model reads the one it was fitted on."""
    return {"gaussians": float(n_gaussians), "gaussians_log2": n_log2_n(n_gaussians)}


def depth_keys(means: np.ndarray, camera: Camera) -> np.ndarray:
    """View depths [N] float32 of world-space means [N, 3]."""
    means = np.asarray(means)
    assert means.ndim == 2 and means.shape[1] == 3, f"means: [N, 3], got {means.shape}"
    fwd = camera.rotation[:, 2]
    return ((means.astype(np.float64) - camera.position) @ fwd).astype(np.float32)


def depth_sort(means: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Front-to-back order of an object's Gaussians.

    :param means: [N, 3] world-space means of the object's Gaussians.
    :returns: ``(order [N] int32 local indices, keys [N] float32 depths in that order)``.
    """
    keys = depth_keys(means, camera)
    order = stable_argsort(keys)
    return order, keys[order]


def stable_argsort(keys: np.ndarray) -> np.ndarray:
    """``np.argsort(keys, kind="stable")`` of float32 keys [N] as int32, about 5x faster at
    the player's object sizes: each key's bits, mapped to an unsigned integer that orders as
    the float does, go above its index in one uint64, and those sort unstably (numpy's SIMD
    sort) to the stable order, since no two are equal. -0.0 is taken as +0.0 and every NaN as
    one NaN, after +inf, as argsort has them; the result is argsort's to the element."""
    k = np.asarray(keys, np.float32).reshape(-1)
    n = k.shape[0]
    assert n < 2**32, "indices must fit the low 32 bits"
    k = np.where(np.isnan(k), np.float32(np.nan), k + np.float32(0.0))  # one NaN, +0.0
    bits = k.view(np.uint32)
    bits = np.where(bits >> np.uint32(31), ~bits, bits | np.uint32(0x80000000))
    packed = (bits.astype(np.uint64) << np.uint64(32)) | np.arange(n, dtype=np.uint64)
    packed.sort()
    return (packed & np.uint64(0xFFFFFFFF)).astype(np.int32)
