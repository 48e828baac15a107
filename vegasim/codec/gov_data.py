"""One GOV of a Vega stream in memory: :class:`GovData`, what
:meth:`~vegasim.codec.container.StreamReader.load_gov` returns once the chunk's bytes, size and
tensors have been checked against the manifest.

Geometry is decoded on demand, per frame and object, and what a residual frame does not store
is the key frame's (a static object reuses the key frame without a special case); the key
frame's decoded attributes are kept for the GOV's life, since every residual frame falls back
to them. Colour parts are built from the chunk's tensors with the stream's colour spec.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import UserError
from .manifest import ATTRS, MANIFEST, GovEntry, Manifest, colour_prefix, geom_key, sh_key
from .manifest_parse import colour_spec_from
from .quantize import decode_attr

if TYPE_CHECKING:
    from .container import StreamReader

__all__ = ["GovData", "colour_spec_of"]


class GovData:
    """One GOV in memory: geometry per frame and object, and its colour parts.

    ``geometry(frame, obj)`` gives the object's non-colour attributes at that frame (stored
    ones from a residual frame, the rest from the key frame). Colour is either decoded
    (``colour == "hash"``: ``key_colour``, ``big_colour(frame)``, ``residual_colour(frame)``)
    or explicit (``colour == "sh"``: ``sh(frame, obj)``).
    """

    def __init__(
        self,
        manifest: Manifest,
        entry: GovEntry,
        tensors: dict[str, np.ndarray],
        reader: StreamReader | None = None,
    ) -> None:
        self.manifest = manifest
        self.entry = entry
        self.tensors = tensors
        self._reader = reader
        self._cache: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}
        # The key frame's decoded attributes by (object, attribute), kept for the GOV's
        # life: every residual frame falls back to them for what it does not store (a static
        # object's every attribute), so each is dequantized and checked once, not per frame.
        self._key: dict[tuple[int, str], np.ndarray | None] = {}
        # Key colours by the frame that stores them: the player's, the quality pass's and
        # the fresh images' decoders of one GOV share one (and its float32 table).
        self._key_colours: dict[int, Any] = {}

    @property
    def index(self) -> int:
        return self.entry.index

    @property
    def _where(self) -> str:
        """The chunk, for error messages."""
        return (
            str(self._reader.chunk_path(self.index))
            if self._reader is not None
            else self.entry.chunk
        )

    @property
    def key_frame(self) -> int:
        return self.entry.key_frame

    @property
    def frames(self) -> tuple[int, ...]:
        return self.entry.frames

    @property
    def colour(self) -> str:
        return self.manifest.colour

    @property
    def nbytes(self) -> int:
        """Chunk file size in bytes."""
        return self.entry.nbytes

    def _check(self, frame: int, obj: int | None = None) -> None:
        if frame not in self.entry.frames:
            raise KeyError(
                f"frame {frame} is not in GOV {self.index} (frames {self.frames[0]}..{self.frames[-1]})"
            )
        if obj is not None and obj not in self.manifest.object_ids:
            raise KeyError(f"no object {obj} in this stream")

    def stored_objects(self, frame: int) -> tuple[int, ...]:
        """Object ids whose attributes ``frame`` stores itself."""
        self._check(frame)
        return self.manifest.frames[frame].stored_objects

    def _attr(self, frame: int, obj: int, attr: str) -> np.ndarray | None:
        """``attr`` of ``obj`` as ``frame`` stores it, float32 and read-only (None: not
        stored there)."""
        if frame == self.key_frame:
            k = (obj, attr)
            if k not in self._key:
                self._key[k] = self._decode(frame, obj, attr)
            return self._key[k]
        return self._decode(frame, obj, attr)

    def _decode(self, frame: int, obj: int, attr: str) -> np.ndarray | None:
        name = geom_key(frame, obj, attr)
        if name not in self.tensors:
            return None
        rng = self.tensors.get(name + ".range")
        with np.errstate(over="ignore", invalid="ignore"):
            v = decode_attr(attr, self.tensors[name], rng)
        if not np.isfinite(v).all() or (rng is not None and not np.isfinite(rng).all()):
            raise UserError(f"tensor {name!r} holds values that are not finite", where=self._where)
        v.flags.writeable = False
        return v

    def geometry(
        self, frame: int, obj: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(means [n,3], quats [n,4], scales [n,3], opacities [n]) of ``obj`` at ``frame``,
        float32; what a residual frame does not store is the key frame's."""
        self._check(frame, obj)
        hit = self._cache.get((frame, obj))
        if hit is not None:
            return hit  # type: ignore[return-value]
        out = []
        for attr in ATTRS:
            v = self._attr(frame, obj, attr) if frame != self.key_frame else None
            if v is None:
                v = self._attr(self.key_frame, obj, attr)
            if v is None:
                raise UserError(
                    f"GOV {self.index} lacks {geom_key(self.key_frame, obj, attr)}",
                    where=self._where,
                )
            out.append(v.reshape(-1) if attr == "opacities" else v)
        res = tuple(out)
        if len(self._cache) > 4 * max(1, len(self.manifest.objects)):
            self._cache.clear()  # bound the cache to a few frames' worth
        self._cache[(frame, obj)] = res
        return res  # type: ignore[return-value]

    def key_positions(self, obj: int) -> np.ndarray:
        """Key-frame means [n, 3] of ``obj``: where its colours are looked up."""
        return self.geometry(self.key_frame, obj)[0]

    def sh(self, frame: int, obj: int) -> np.ndarray:
        """Explicit SH [n, K, 3] of ``obj`` at ``frame`` (``colour == "sh"`` streams)."""
        self._check(frame, obj)
        for f in (frame, self.key_frame):
            t = self.tensors.get(sh_key(f, obj))
            if t is not None:
                return t
        raise KeyError(f"GOV {self.index} holds no SH for object {obj} (colour = {self.colour!r})")

    def colour_tensors(self, frame: int, part: str) -> dict[str, np.ndarray] | None:
        """The raw tensors of a frame's ``key`` or ``residual`` colour (None if absent)."""
        self._check(frame)
        pre = colour_prefix(frame, part)
        d = {k[len(pre) :]: v for k, v in self.tensors.items() if k.startswith(pre)}
        return d or None

    @property
    def key_colour(self) -> Any:
        """The key frame's :class:`~vegasim.codec.colour.KeyColour` (big hash + MLP)."""
        return self.big_colour(self.key_frame)

    def big_colour(self, frame: int) -> Any:
        """The KeyColour that ``frame`` decodes with: its own where it stores one (the
        ablation's +big stores one per frame), else the key frame's."""
        from .colour_spec import KeyColour

        self._check(frame)
        src = self.manifest.key_colour_frame(frame)
        if src is not None and src in self._key_colours:
            return self._key_colours[src]
        d = None if src is None else self.colour_tensors(src, "key")
        if src is None or d is None:
            raise KeyError(f"GOV {self.index} holds no key colour (colour = {self.colour!r})")
        self._key_colours[src] = KeyColour.from_tensors(self.spec, d)
        return self._key_colours[src]

    def residual_colour(self, frame: int) -> Any:
        """The :class:`~vegasim.codec.colour.ResidualColour` (tiny hash) of ``frame``, or
        None (key frames; codecs without tiny hashes)."""
        from .colour_spec import ResidualColour

        d = self.colour_tensors(frame, "residual")
        return None if d is None else ResidualColour.from_tensors(self.spec, d)

    @cached_property
    def spec(self) -> Any:
        """The stream's ColourSpec (from the manifest's encoder settings)."""
        if self._reader is not None:
            return self._reader.colour_spec
        return colour_spec_of(self.manifest)


def colour_spec_of(manifest: Manifest) -> Any:
    """The :class:`~vegasim.codec.colour.ColourSpec` a stream was encoded with."""
    if manifest.settings.get("encoder") is None:
        raise KeyError("the manifest's settings hold no encoder settings")
    return colour_spec_from(manifest.settings, MANIFEST)
