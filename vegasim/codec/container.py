"""The Vega stream on disk: a versioned folder of per-GOV chunks plus a JSON manifest.

Layout (docs/stream-format.md is the full reference, written so that the stream can be read
without vegasim)::

    NAME/
      manifest.json          format, version, codec, settings, objects, boxes, GOVs, sizes
      gov_0000.safetensors   one chunk per GOV: every tensor of its frames
      gov_0001.safetensors
      ...

A chunk is a safetensors file (no pickle) whose tensor names say what they are:

- ``geom/{frame}/{obj}/{attr}``: non-colour attributes (``attr`` in :data:`ATTRS`). The key
  frame stores every object; a residual frame stores only the objects (and, of those, only
  the attributes) that changed. float32, or float16, or int16 with a companion
  ``geom/{frame}/{obj}/{attr}.range`` float32 [2, D] giving the code domain's (lo, hi) per
  component (scales are quantised as their natural log; quaternions are renormalised).
- ``sh/{frame}/{obj}``: explicit SH [n, K, 3] float32 (``3dgs`` and the ablation's ``base``).
- ``colour/{frame}/key/{name}``: a key colour (big hash + MLP) trained at that frame.
- ``colour/{frame}/residual/{name}``: a residual colour (tiny hash) of that frame.

Anything the reader does not find in a residual frame it takes from the GOV's key frame, so
"static objects reuse the key frame" needs no special case.

Writing is atomic: :class:`StreamWriter` builds the stream under a hidden temporary name
beside the target and renames it when complete, so an interrupted encode leaves no folder
that looks like a stream. Reading is bounded by one GOV: :meth:`StreamReader.load_gov`
reads one chunk, checks its sha256 and returns a :class:`GovData`.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import UserError
from .manifest import (  # noqa: F401  (re-exported: the container is the format's one entry point)
    ATTR_DIMS,
    ATTRS,
    CODECS,
    FORMAT_NAME,
    FORMAT_VERSION,
    MANIFEST,
    SUPPORTED_VERSIONS,
    FrameEntry,
    GovEntry,
    Manifest,
    ObjectEntry,
    build_manifest,
    colour_prefix,
    dump_manifest,
    geom_key,
    parse_manifest,
    part_of,
    sh_key,
)
from .quantize import INT16_LEVELS, SCALE_FLOOR, decode_attr, encode_attr  # noqa: F401

__all__ = [
    "ATTRS", "ATTR_DIMS", "CODECS", "FORMAT_NAME", "FORMAT_VERSION", "INT16_LEVELS", "MANIFEST",
    "SCALE_FLOOR", "SUPPORTED_VERSIONS", "FrameEntry", "GovData", "GovEntry", "Manifest",
    "ObjectEntry", "StreamReader", "StreamWriter", "build_manifest", "colour_prefix",
    "colour_spec_of", "decode_attr", "dump_manifest", "encode_attr", "geom_key",
    "parse_manifest", "part_of", "sh_key", "sha256_bytes",
]  # fmt: skip

# -- writing -------------------------------------------------------------------------------
def sha256_bytes(blob: bytes) -> str:
    return hashlib.sha256(blob).hexdigest()


class StreamWriter:
    """Builds a stream under a temporary name and renames it into place on :meth:`commit`.

    Use as a context manager: leaving the block by an exception (or never committing)
    deletes the temporary folder, so only complete streams ever carry the final name::

        with StreamWriter(path) as w:
            w.write_gov(0, key_frame=0, residual_frames=[1, 2], tensors=..., ...)
            w.write_manifest(build_manifest(..., govs=w.govs, frames=w.frames, ...))
            w.commit()
    """

    def __init__(self, path: str | Path, *, force: bool = False) -> None:
        self.path = Path(path)
        if self.path.exists() and not force:
            raise UserError("already exists (use --force to overwrite)", where=str(self.path))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_temps(self.path)
        # Hidden and unique, so neither a reader nor a concurrent writer mistakes it.
        self.tmp = self.path.parent / f".{self.path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.tmp.mkdir()
        self.govs: list[GovEntry] = []
        self.frames: list[FrameEntry] = []
        self._committed = False

    def __enter__(self) -> "StreamWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._committed:
            self.abort()

    def write_gov(
        self,
        index: int,
        *,
        key_frame: int,
        residual_frames: Iterable[int],
        tensors: Mapping[str, np.ndarray],
        stored_objects: Mapping[int, Iterable[int]],
        dynamicity: Iterable[float] | None = None,
        dynamic_objects: Iterable[int] = (),
    ) -> GovEntry:
        """Write one GOV's chunk now (memory is bounded by the GOV) and record its entries.

        :param tensors: every tensor of the GOV, named as the module docstring says.
        :param stored_objects: frame -> object ids that frame stores (key frame: all).
        """
        from safetensors.numpy import save

        if index != len(self.govs):
            raise ValueError(f"GOV {index} written out of order (expected {len(self.govs)})")
        res = tuple(int(f) for f in residual_frames)
        frames = (int(key_frame), *res)
        by_frame: dict[int, dict[str, int]] = {f: {} for f in frames}
        for name, arr in tensors.items():
            f, part = part_of(name)
            if f not in by_frame:
                raise ValueError(f"tensor {name!r} is not of a frame of GOV {index}")
            by_frame[f][part] = by_frame[f].get(part, 0) + int(np.asarray(arr).nbytes)
        blob = save(
            {k: np.ascontiguousarray(v) for k, v in tensors.items()},
            # One key only: safetensors keeps metadata in a hash map whose order varies
            # between runs, and the chunk bytes must not.
            metadata={"vegasim": f"{FORMAT_NAME} {FORMAT_VERSION} gov {index}"},
        )
        chunk = f"gov_{index:04d}.safetensors"
        (self.tmp / chunk).write_bytes(blob)
        gov_parts: dict[str, int] = {}
        for f in frames:
            parts = dict(sorted(by_frame[f].items()))
            for k, v in parts.items():
                gov_parts[k] = gov_parts.get(k, 0) + v
            self.frames.append(
                FrameEntry(
                    index=f,
                    gov=index,
                    kind="key" if f == key_frame else "residual",
                    stored_objects=tuple(int(o) for o in stored_objects.get(f, ())),
                    nbytes=sum(parts.values()),
                    parts=parts,
                )
            )
        entry = GovEntry(
            index=index,
            chunk=chunk,
            sha256=sha256_bytes(blob),
            nbytes=len(blob),
            key_frame=int(key_frame),
            residual_frames=res,
            dynamicity=None if dynamicity is None else tuple(float(x) for x in dynamicity),
            dynamic_objects=tuple(int(o) for o in dynamic_objects),
            parts=dict(sorted(gov_parts.items())),
        )
        self.govs.append(entry)
        return entry

    def write_manifest(self, data: Mapping[str, Any]) -> None:
        """Write (or rewrite) the manifest inside the temporary folder."""
        parse_manifest(json.loads(json.dumps(data)), where=MANIFEST)  # refuse to write junk
        (self.tmp / MANIFEST).write_text(dump_manifest(data))

    def commit(self) -> Path:
        """Rename the finished stream into place (replacing an older one when forced)."""
        if not (self.tmp / MANIFEST).exists():
            raise RuntimeError("commit() before write_manifest()")
        if self.path.exists():
            trash = self.path.parent / f".{self.path.name}.old-{uuid.uuid4().hex[:8]}"
            self.path.rename(trash)
            shutil.rmtree(trash, ignore_errors=True)
        self.tmp.rename(self.path)
        self._committed = True
        return self.path

    def abort(self) -> None:
        """Delete the temporary folder."""
        shutil.rmtree(self.tmp, ignore_errors=True)


def _remove_stale_temps(path: Path) -> None:
    """Delete temporary folders a killed writer of ``path`` left behind (its process gone)."""
    for tmp in path.parent.glob(f".{path.name}.tmp-*"):
        try:
            pid = int(tmp.name.rsplit(".tmp-", 1)[1].split("-")[0])
        except (IndexError, ValueError):
            continue
        if pid == os.getpid() or _alive(pid):
            continue
        shutil.rmtree(tmp, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# -- reading -------------------------------------------------------------------------------
class StreamReader:
    """Reads a stream's manifest on construction and one GOV at a time on demand.

    ``reader.manifest`` is the parsed manifest; ``gov_of(frame)`` the GOV holding a frame;
    ``load_gov(g)`` reads and checks one chunk. Nothing else is held in memory.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        mpath = self.path / MANIFEST
        if not self.path.is_dir():
            raise UserError("not a stream folder", where=str(self.path))
        if not mpath.exists():
            raise UserError(
                f"no {MANIFEST}: not a finished stream (an interrupted encode?)",
                where=str(self.path),
            )
        try:
            data = json.loads(mpath.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise UserError(f"not JSON ({e})", where=str(mpath)) from None
        self.manifest = parse_manifest(data, where=str(mpath))
        self._gov_of = np.array([f.gov for f in self.manifest.frames], np.int64)

    # -- index -----------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return self.manifest.n_frames

    @property
    def n_govs(self) -> int:
        return len(self.manifest.govs)

    def gov_of(self, frame: int) -> int:
        """Index of the GOV that holds ``frame``."""
        if not 0 <= frame < self.n_frames:
            raise IndexError(f"frame {frame} out of range 0..{self.n_frames - 1}")
        return int(self._gov_of[frame])

    def chunk_path(self, g: int) -> Path:
        return self.path / self.manifest.govs[g].chunk

    def chunk_nbytes(self, g: int) -> int:
        """Bytes of GOV ``g``'s chunk (what the network delivers)."""
        return self.manifest.govs[g].nbytes

    @cached_property
    def colour_spec(self) -> Any:
        """The :class:`~vegasim.codec.colour.ColourSpec` of a ``hash``-colour stream."""
        return colour_spec_of(self.manifest)

    # -- chunks ----------------------------------------------------------------------------
    def read_chunk_bytes(self, g: int) -> bytes:
        """The raw bytes of GOV ``g``'s chunk after checking them against the manifest's
        sha256; a missing or damaged chunk is a one-line :class:`UserError` naming it."""
        entry = self.manifest.govs[g]
        p = self.path / entry.chunk
        try:
            blob = p.read_bytes()
        except FileNotFoundError:
            raise UserError("chunk file missing", where=str(p)) from None
        found = sha256_bytes(blob)
        if found != entry.sha256:
            raise UserError(
                f"checksum mismatch (expected sha256 {entry.sha256}, found {found}; "
                f"{len(blob)} of {entry.nbytes} bytes)",
                where=str(p),
            )
        return blob

    def verify(self) -> list[str]:
        """Check every chunk; one line per bad chunk (empty when all are good)."""
        bad = []
        for g in range(self.n_govs):
            try:
                self.read_chunk_bytes(g)
            except UserError as e:
                bad.append(str(e))
        return bad

    def load_gov(self, g: int) -> "GovData":
        """Read GOV ``g`` (checksum verified) into memory."""
        from safetensors.numpy import load

        if not 0 <= g < self.n_govs:
            raise IndexError(f"GOV {g} out of range 0..{self.n_govs - 1}")
        blob = self.read_chunk_bytes(g)
        try:
            tensors = load(blob)
        except Exception as e:  # safetensors raises its own error types
            raise UserError(f"not a safetensors chunk ({e})", where=str(self.chunk_path(g))) from None
        return GovData(self.manifest, self.manifest.govs[g], tensors, self)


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

    @property
    def index(self) -> int:
        return self.entry.index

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
            raise KeyError(f"frame {frame} is not in GOV {self.index} (frames {self.frames[0]}..{self.frames[-1]})")
        if obj is not None and obj not in self.manifest.object_ids:
            raise KeyError(f"no object {obj} in this stream")

    def stored_objects(self, frame: int) -> tuple[int, ...]:
        """Object ids whose attributes ``frame`` stores itself."""
        self._check(frame)
        return self.manifest.frames[frame].stored_objects

    def _attr(self, frame: int, obj: int, attr: str) -> np.ndarray | None:
        name = geom_key(frame, obj, attr)
        if name not in self.tensors:
            return None
        return decode_attr(attr, self.tensors[name], self.tensors.get(name + ".range"))

    def geometry(self, frame: int, obj: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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
                    where=self.entry.chunk,
                )
            if attr == "opacities":
                v = v.reshape(-1)
            v.flags.writeable = False
            out.append(v)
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
        d = {k[len(pre):]: v for k, v in self.tensors.items() if k.startswith(pre)}
        return d or None

    @property
    def key_colour(self) -> Any:
        """The key frame's :class:`~vegasim.codec.colour.KeyColour` (big hash + MLP)."""
        return self.big_colour(self.key_frame)

    def big_colour(self, frame: int) -> Any:
        """The KeyColour that ``frame`` decodes with: its own where it stores one (the
        ablation's +big stores one per frame), else the key frame's."""
        from .colour import KeyColour

        d = self.colour_tensors(frame, "key") or self.colour_tensors(self.key_frame, "key")
        if d is None:
            raise KeyError(f"GOV {self.index} holds no key colour (colour = {self.colour!r})")
        return KeyColour.from_tensors(self.spec, d)

    def residual_colour(self, frame: int) -> Any:
        """The :class:`~vegasim.codec.colour.ResidualColour` (tiny hash) of ``frame``, or
        None (key frames; codecs without tiny hashes)."""
        from .colour import ResidualColour

        d = self.colour_tensors(frame, "residual")
        return None if d is None else ResidualColour.from_tensors(self.spec, d)

    @cached_property
    def spec(self) -> Any:
        """The stream's ColourSpec (from the manifest's encoder settings)."""
        return colour_spec_of(self.manifest)


def colour_spec_of(manifest: Manifest) -> Any:
    """The :class:`~vegasim.codec.colour.ColourSpec` a stream was encoded with."""
    from ..scenario import EncoderConfig
    from .colour import ColourSpec

    enc = manifest.settings.get("encoder")
    if enc is None:
        raise KeyError("the manifest's settings hold no encoder settings")
    return ColourSpec.from_config(EncoderConfig.model_validate(enc))
