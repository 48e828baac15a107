"""Hash lookup and MLP inference: the two colour tasks of a Vega stream (paper §5.2, §6.3).

The real computation goes through the codec's :class:`vegasim.codec.decode.ColourDecoder`
(numba hash lookup, onnxruntime MLP): the hash embeds each Gaussian at its **key-frame**
position (the big table, plus the frame's tiny table in a residual frame; docs/architecture.md, "Hash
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
from ..codec.stream import unit_dirs


def decode_colours(
    decoder: Any, key_positions: np.ndarray, residual: Any, means: np.ndarray, camera: Camera
) -> np.ndarray:
    """RGB [N, 3] float32 of one object: hash at ``key_positions`` [N, 3] (+ ``residual``'s
    tiny table), MLP along the view directions to the current ``means`` [N, 3]."""
    emb = decoder.embed(key_positions, residual)
    return decoder.mlp(emb, unit_dirs(means, camera.position))


class EmbeddingCache:
    """Hash embeddings of one key colour, computed the cheap way on the host.

    An embedding is the big table's (fixed for the whole key colour: a GOV) plus the frame's
    tiny table's, both looked up at the same key-frame positions. So each object's big part is
    computed once per key colour and kept, and each frame looks up only the tiny table
    (128 KiB, cache-resident: about 8x faster than the big one's 49 MB). The sum equals the
    codec's one-pass ``ColourDecoder.embed`` to float rounding (the two tables' terms are added
    in another order: differences of about 1e-8). This is host arithmetic only: the simulated
    hash task costs what the device's latency model says.

    The sum is kept too, per object, while the frame's tiny table stays the same: the player
    shows more frames than the video has (46 against 30 a second on quickstart), so an object
    computed again at the same video frame has the same embedding, and only its view
    directions (the MLP's other input) changed.
    """

    def __init__(self, decoder: Any) -> None:
        self.decoder = decoder
        self.big: dict[int, np.ndarray] = {}  # object id -> [n, L·F] float32
        self._tiny_src: Any = None  # the tiny table (fp16) the sums below were made with
        self._tiny_f32: np.ndarray | None = None
        self._sums: dict[int, np.ndarray] = {}  # object id -> big + tiny [n, L·F] float32

    def embed(self, obj: int, key_positions: np.ndarray, residual: Any) -> np.ndarray:
        """Embeddings [n, L·F] float32 of object ``obj`` (positions [n, 3] at the key frame);
        the caller must not write into them (they are kept)."""
        big = self.big.get(obj)
        if big is None:
            big = self.big[obj] = self.decoder.embed(key_positions, None)
        if residual is None:
            return big
        if self._tiny_src is not residual.tiny_table:  # another frame's tiny table
            self._tiny_src = residual.tiny_table
            self._tiny_f32 = np.ascontiguousarray(residual.tiny_table, np.float32)
            self._sums = {}
        total = self._sums.get(obj)
        if total is None:
            total = self._sums[obj] = big + self._tiny(key_positions)
        return total

    def _tiny(self, positions: np.ndarray) -> np.ndarray:
        from ..codec import colour_kernels as ck

        dec = self.decoder
        assert self._tiny_f32 is not None  # set by embed() for this frame's table
        pos = np.ascontiguousarray(positions, np.float32).reshape(-1, 3)
        out = np.empty((pos.shape[0], dec.spec.tiny.embedding_dim), np.float32)
        mask = np.int64(dec.spec.tiny.table_size - 1)
        t = dec.tiny
        # The tiny grid as the kernel's only grid (the second one unused).
        ck.embed(
            pos,
            dec.lo,
            dec.ext,
            t["res"],
            t["dense"],
            t["offset"],
            mask,
            self._tiny_f32,
            t["dense"],
            t["offset"],
            mask,
            self._tiny_f32,
            False,
            out,
        )
        return out


def sh_colours(sh: np.ndarray, means: np.ndarray, camera: Camera) -> np.ndarray:
    """RGB [N, 3] float32 from explicit SH [N, K, 3] along the current view directions, as
    the 3DGS rasterizer colours a Gaussian: ``max(SH·basis + 0.5, 0)``."""
    from ..render.common import eval_sh

    rgb = eval_sh(np.asarray(sh, np.float32), unit_dirs(means, camera.position)) + 0.5
    return np.maximum(rgb, 0.0).astype(np.float32)
