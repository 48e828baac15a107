"""Hash lookup and MLP inference: the two colour tasks of a Vega stream (paper §5.2, §6.3).

The real computation goes through the codec's :class:`vegasim.codec.decode.ColourDecoder`
(numba hash lookup, onnxruntime MLP): the hash embeds each Gaussian at its **key-frame**
position (the big table, plus the frame's tiny table in a residual frame; DESIGN.md "Hash
positions"), the MLP maps the embedding and the **current** view direction (camera centre to
the Gaussian's current mean) to RGB. Where the MLP runs on the NPU the player decodes with
the int8 model, elsewhere with fp32, as the phone would.

Explicit-SH streams (per-frame 3DGS, the ``base`` ablation) have nothing to decode: their
colour is the SH evaluated along the same view direction (:func:`sh_colours`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..camera import Camera


def hash_features(n_gaussians: int) -> dict[str, float]:
    """Cost features of one object's hash lookup."""
    return {"gaussians": float(n_gaussians)}


def mlp_features(n_gaussians: int) -> dict[str, float]:
    """Cost features of one object's MLP inference."""
    return {"gaussians": float(n_gaussians)}


def view_dirs(means: np.ndarray, camera: Camera) -> np.ndarray:
    """Unit directions [N, 3] float32 from the camera centre to each mean [N, 3]."""
    d = np.asarray(means, np.float64) - camera.position
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return (d / np.where(n > 0, n, 1.0)).astype(np.float32)


def decode_colours(decoder: Any, key_positions: np.ndarray, residual: Any, means: np.ndarray,
                   camera: Camera) -> np.ndarray:
    """RGB [N, 3] float32 of one object: hash at ``key_positions`` [N, 3] (+ ``residual``'s
    tiny table), MLP along the view directions to the current ``means`` [N, 3]."""
    emb = decoder.embed(key_positions, residual)
    return decoder.mlp(emb, view_dirs(means, camera))


def sh_colours(sh: np.ndarray, means: np.ndarray, camera: Camera) -> np.ndarray:
    """RGB [N, 3] float32 from explicit SH [N, K, 3] along the current view directions, as
    the 3DGS rasterizer colours a Gaussian: ``max(SH·basis + 0.5, 0)``."""
    from ..render.common import eval_sh_numpy

    rgb = eval_sh_numpy(np.asarray(sh, np.float32), view_dirs(means, camera)) + 0.5
    return np.maximum(rgb, 0.0).astype(np.float32)
