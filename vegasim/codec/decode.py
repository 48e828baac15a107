"""The player's colour decoder: numba hash lookup + onnxruntime MLP, per GOV.

A :class:`ColourDecoder` is built once per GOV (key frame): it converts the big table from
fp16 to fp32 once and keeps it (numba has no fp16 arithmetic; converting per lookup would
cost a full pass over the 24 MB table every frame, while the fp32 copy costs 49 MB per open
GOV), and builds the onnxruntime session of the fp32 or int8 MLP (its graph from a cache,
:mod:`.onnx_session`). A residual frame's tiny table (128 KiB) is converted per call, which
is negligible.

The two halves are the player's two simulated tasks and are callable apart, on any subset of
Gaussians: :meth:`ColourDecoder.embed` (the "hash" task) and :meth:`ColourDecoder.mlp` (the
"mlp" task); :meth:`ColourDecoder.colours` runs both.

Which Gaussians a residual frame's tiny table applies to is the stream's rule, not the
decoder's: :func:`tiny_applies` (an object the frame stores; every other object keeps the key
frame's colours exactly, so recomputing a static object can never make it worse).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from .._jit import default_threads, numba_threads
from . import colour_kernels as ck
from .colour_spec import ColourSpec, KeyColour, ResidualColour
from .onnx_session import OnnxMLP, graph_bytes

MlpKind = Literal["fp32", "int8"]
_DUMMY = np.zeros((1, 1), np.float32)  # the kernel's second table when there is none


def tiny_applies(gov: Any, frame: int, obj: int) -> bool:
    """Whether frame ``frame``'s tiny table adds to object ``obj``'s embedding.

    Only for the objects the residual frame stores (``frames[f].stored_objects``): the Vega
    encoder stores the GOV's dynamic objects and the objects whose colours it measured to
    change (and trains the tiny table on those alone), so an object that changed in neither
    decodes to exactly its key-frame colours. The tiny table is a hash over all space: applied
    everywhere, it would add noise trained for other objects to a static wall's colours, and
    a fresh decode of the wall would be worse than its reused key-frame result. False at a key
    frame. Format-1 streams were encoded with the table added to every Gaussian, and are read
    that way. ``gov``: a :class:`~vegasim.codec.gov_data.GovData`."""
    if frame == gov.key_frame:
        return False
    return gov.manifest.version < 2 or obj in gov.stored_objects(frame)


class ColourDecoder:
    """Decodes colours of one GOV (see the module docstring)."""

    def __init__(
        self,
        spec: ColourSpec,
        key: KeyColour,
        mlp: MlpKind = "fp32",
        threads: int | None = None,
    ) -> None:
        """``threads``: onnxruntime intra-op threads and numba threads for the lookup (None:
        :func:`~vegasim._jit.default_threads` at construction, i.e. all cores
        unless the machine is oversubscribed)."""
        if mlp not in ("fp32", "int8"):
            raise ValueError(f"mlp must be 'fp32' or 'int8', got {mlp!r}")
        self.spec = spec
        self.kind = mlp
        self.lo = np.ascontiguousarray(key.aabb[0], np.float32)
        self.ext = np.ascontiguousarray(key.aabb[1] - key.aabb[0], np.float32)
        self.table = key.table_f32  # [P, F], once per key colour
        self.big = spec.big.level_arrays()
        self.tiny = spec.tiny.level_arrays()
        model = graph_bytes(mlp, spec.mlp, key.mlp, key.act_range if mlp == "int8" else None)
        self.threads = threads or default_threads()
        self.net = OnnxMLP(model, self.threads)
        self._tiny_src: np.ndarray | None = None
        self._tiny_f32 = _DUMMY

    # -- the hash task -------------------------------------------------------------------
    def embed(
        self,
        positions: np.ndarray,  # [M, 3] key-frame positions
        residual: ResidualColour | None = None,
    ) -> np.ndarray:
        """Embeddings [M, L·F] float32: big table, plus the residual's tiny table if given."""
        pos = np.ascontiguousarray(positions, np.float32).reshape(-1, 3)
        out = np.empty((pos.shape[0], self.spec.big.embedding_dim), np.float32)
        tiny = self._tiny_table(residual)
        with numba_threads(self.threads):
            ck.embed(
                pos, self.lo, self.ext, self.big["res"],
                self.big["dense"], self.big["offset"], np.int64(self.spec.big.table_size - 1),
                self.table,
                self.tiny["dense"], self.tiny["offset"], np.int64(self.spec.tiny.table_size - 1),
                tiny, residual is not None, out,
            )  # fmt: skip
        return out

    def _tiny_table(self, residual: ResidualColour | None) -> np.ndarray:
        if residual is None:
            return _DUMMY
        if self._tiny_src is not residual.tiny_table:  # one conversion per residual frame
            self._tiny_src = residual.tiny_table
            self._tiny_f32 = np.ascontiguousarray(residual.tiny_table, np.float32)
        return self._tiny_f32

    # -- the MLP task --------------------------------------------------------------------
    def mlp(
        self,
        emb: np.ndarray,  # [M, L·F] float32
        view_dirs: np.ndarray,  # [M, 3] unit, camera centre -> Gaussian, world
    ) -> np.ndarray:
        """RGB [M, 3] float32 from embeddings and view directions."""
        d = np.ascontiguousarray(view_dirs, np.float32).reshape(-1, 3)
        if d.shape[0] != emb.shape[0]:
            raise ValueError(f"{emb.shape[0]} embeddings but {d.shape[0]} view directions")
        dsh = np.empty((d.shape[0], 16), np.float32)
        ck.sh_basis(d, dsh)
        return self.net(emb, dsh)

    def colours(
        self,
        positions: np.ndarray,  # [M, 3] key-frame positions
        view_dirs: np.ndarray,  # [M, 3] unit
        residual: ResidualColour | None = None,
    ) -> np.ndarray:
        """RGB [M, 3] float32: :meth:`embed` then :meth:`mlp`."""
        return self.mlp(self.embed(positions, residual), view_dirs)
