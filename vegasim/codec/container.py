"""The Vega stream on disk: a versioned folder of per-GOV chunks plus a JSON manifest.

Layout (docs/stream-format.md is the full reference, written so that the stream can be read
without vegasim)::

    NAME/
      manifest.json          format, version, codec, settings, objects, boxes, GOVs, sizes
      manifest.sha256        the manifest's own sha256 (sha256sum format)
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
that looks like a stream; of several writers of one stream at once, the first to finish
wins and the others discard their copies. Reading is bounded by one GOV and trusts nothing
(:mod:`vegasim.codec.integrity`): :class:`StreamReader` checks the manifest's digest and
values on opening, :meth:`StreamReader.load_gov` reads one chunk, checks its size, sha256
and tensors against the manifest and returns a :class:`~vegasim.codec.gov_data.GovData`.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import time
import uuid
from collections.abc import Iterable, Mapping
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..cache import discard, remove_stale_temps
from ..errors import UserError
from . import integrity as I
from .gov_data import GovData, colour_spec_of  # noqa: F401  (re-exported)
from .manifest import (  # noqa: F401  (re-exported: the container is the format's one entry point)
    ATTR_DIMS,
    ATTRS,
    CODEC_COLOUR,
    CODECS,
    DIGEST,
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
    part_of,
    sh_key,
)
from .manifest_parse import colour_spec_from, format_version, parse_manifest  # noqa: F401
from .quantize import INT16_LEVELS, SCALE_FLOOR, decode_attr, encode_attr  # noqa: F401

__all__ = [
    "ATTRS", "ATTR_DIMS", "CODECS", "CODEC_COLOUR", "DIGEST", "FORMAT_NAME", "FORMAT_VERSION", "INT16_LEVELS", "MANIFEST",
    "SCALE_FLOOR", "SUPPORTED_VERSIONS", "FrameEntry", "GovData", "GovEntry", "Manifest",
    "ObjectEntry", "StreamReader", "StreamWriter", "build_manifest", "colour_prefix", "verified_manifest",
    "colour_spec_from", "colour_spec_of", "decode_attr", "dump_manifest", "encode_attr", "geom_key",
    "parse_manifest", "part_of", "sh_key", "sha256_bytes",
]  # fmt: skip


# -- writing -------------------------------------------------------------------------------
def sha256_bytes(blob: bytes) -> str:
    return hashlib.sha256(blob).hexdigest()


_VERIFIED: dict[tuple[int, ...], str] = {}
"""Chunk files whose bytes this process has hashed and found as their manifest says, by the
file's identity and state (device, inode, size, modification and change times, the same before
and after the read) -> the sha256 found. A run reads each chunk up to three times (the
encoder's cache check, the player's check before playing, the GOV's load); a file still in the
state it was verified in is not hashed again. Any later write changes its times, and so
hashes it again: only a file last modified over :data:`_SETTLED_NS` before it was hashed is
remembered, so that a write within the file system's timestamp granularity of the read
(git's "racily clean" entries) cannot leave its modification time as it was."""

_SETTLED_NS = 2_000_000_000


def _file_state(st: os.stat_result) -> tuple[int, ...]:
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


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
        remove_stale_temps(self.path.parent, self.path.name)
        # What commit() may replace: the stream that is there now (force), and nothing that
        # another writer puts there meanwhile.
        self._replaces = _identity(self.path)
        # Hidden and unique, so neither a reader nor a concurrent writer mistakes it.
        self.tmp = self.path.parent / f".{self.path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.tmp.mkdir()
        self.govs: list[GovEntry] = []
        self.frames: list[FrameEntry] = []
        self._committed = False

    def __enter__(self) -> StreamWriter:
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
        """Write (or rewrite) the manifest and its digest inside the temporary folder."""
        parse_manifest(json.loads(json.dumps(data)), where=MANIFEST)  # refuse to write junk
        blob = dump_manifest(data).encode()
        (self.tmp / MANIFEST).write_bytes(blob)
        (self.tmp / DIGEST).write_text(I.digest_text(blob))

    def commit(self) -> Path:
        """Rename the finished stream into place.

        With ``force``, the stream that was at the path when this writer started is replaced.
        A stream that appeared there meanwhile comes from a concurrent writer of the same
        stream (the cache names entries by their inputs): that one wins, this writer deletes
        its copy, and readers of the winner never see it change under them."""
        if not (self.tmp / MANIFEST).exists():
            raise RuntimeError("commit() before write_manifest()")
        now = _identity(self.path)
        if now is not None and now == self._replaces:
            trash = self.path.parent / f".{self.path.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}"
            try:
                self.path.rename(trash)
            except FileNotFoundError:
                pass  # a concurrent writer moved it first
            else:
                shutil.rmtree(trash, ignore_errors=True)
        try:
            self.tmp.rename(self.path)
        except OSError as e:
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR, errno.ENOTDIR):
                raise
            self.abort()  # lost the race: the other writer's stream stays
        self._committed = True
        return self.path

    def abort(self) -> None:
        """Delete the temporary folder."""
        shutil.rmtree(self.tmp, ignore_errors=True)


def _identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of what is at ``path`` now, or None."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino


# -- reading -------------------------------------------------------------------------------
class StreamReader:
    """Reads a stream's manifest on construction and one GOV at a time on demand.

    ``reader.manifest`` is the parsed manifest; ``gov_of(frame)`` the GOV holding a frame;
    ``load_gov(g)`` reads and checks one chunk; ``verify()`` checks every chunk. Nothing else
    is held in memory. Opening checks the manifest (its digest, then every value); a chunk is
    checked when it is read (:mod:`vegasim.codec.integrity`), so that a damaged chunk is that
    chunk's error (the player stops at it or conceals it) and not the whole stream's.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        mpath = self.path / MANIFEST
        if not self.path.is_dir():
            what = "not a stream folder" + (" (a file)" if self.path.exists() else "")
            raise UserError(what, where=str(self.path))
        if not mpath.exists() and not mpath.is_symlink():
            raise UserError(
                f"no {MANIFEST}: not a finished stream (an interrupted encode?)",
                where=str(self.path),
            )
        blob, data = I.load_manifest_json(self.path)
        version = format_version(data, where=str(mpath))
        self.digest_verified = I.check_digest(self.path, blob, version)
        """True when the manifest matched ``manifest.sha256`` (False: a format-1 stream)."""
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
        return colour_spec_from(self.manifest.settings, str(self.path / MANIFEST))

    # -- chunks ----------------------------------------------------------------------------
    def _chunk_file(self, g: int) -> tuple[Path, int]:
        """(path, size) of GOV ``g``'s chunk: inside the stream, a regular file, of the size
        the manifest says (checked before anything is read, so no file is read unbounded)."""
        entry = self.manifest.govs[g]
        p, size = I.chunk_file(self.path, entry.chunk)
        if size != entry.nbytes:
            raise UserError(
                f"size mismatch: {size:,} bytes, govs[{g}].nbytes says {entry.nbytes:,} "
                "(truncated, or not this stream's chunk)",
                where=str(p),
            )
        return p, size

    def read_chunk_bytes(self, g: int) -> bytes:
        """The raw bytes of GOV ``g``'s chunk after checking them (its place, size and sha256,
        then its tensors against the manifest); anything wrong is a one-line
        :class:`UserError` naming the chunk."""
        entry = self.manifest.govs[g]
        p, _ = self._chunk_file(g)
        try:
            with open(p, "rb") as f:
                before = _file_state(os.fstat(f.fileno()))
                blob = f.read(entry.nbytes + 1)
                state = _file_state(os.fstat(f.fileno()))
        except OSError as e:
            raise UserError(f"cannot read chunk ({e.strerror})", where=str(p)) from None
        # Trusted unhashed only if the file stayed in one known-good state through the read.
        if state != before or _VERIFIED.get(state) != entry.sha256:
            found = sha256_bytes(blob)
            if found != entry.sha256:
                raise UserError(
                    f"checksum mismatch (expected sha256 {entry.sha256}, found {found}; "
                    f"{len(blob)} of {entry.nbytes} bytes)",
                    where=str(p),
                )
            settled = time.time_ns() - state[3] > _SETTLED_NS
            if state == before and settled:  # unchanged while read: these bytes are the file's
                if len(_VERIFIED) >= 4096:
                    _VERIFIED.clear()
                _VERIFIED[state] = found
        tensors, meta = I.parse_header(blob, str(p))
        spec = self.colour_spec if self.manifest.colour == "hash" else None
        I.check_chunk(self.manifest, entry, tensors, meta, str(p), spec)
        return blob

    def verify_chunk(self, g: int) -> None:
        """Check GOV ``g``'s chunk as :meth:`read_chunk_bytes` does, without keeping its bytes.

        A chunk file that this process has hashed already and that is, by its identity and
        state, unchanged since (:data:`_VERIFIED`) has only its place, size and header checked
        again, so a run's preflight of a chunk the encoder's cache check read a moment before
        reads a few kilobytes, not the chunk. :meth:`load_gov` takes its bytes from a read of
        its own, which is checked against the file's state at that read."""
        entry = self.manifest.govs[g]
        p, _ = self._chunk_file(g)
        try:
            state = _file_state(os.stat(p))
        except OSError:
            state = None  # read_chunk_bytes says why in its own words
        if state is not None and _VERIFIED.get(state) == entry.sha256:
            self._check_header(g)
        else:
            self.read_chunk_bytes(g)

    def verify(self) -> list[str]:
        """Check every chunk (:meth:`verify_chunk`); one line per bad chunk (empty when all
        are good). The manifest itself was checked on opening."""
        bad = []
        for g in range(self.n_govs):
            try:
                self.verify_chunk(g)
            except UserError as e:
                bad.append(str(e))
        return bad

    def _check_header(self, g: int) -> None:
        """GOV ``g``'s chunk's place, size and header against the manifest."""
        p, size = self._chunk_file(g)
        try:
            head = I.read_header(p, size, str(p))
        except OSError as e:
            raise UserError(f"cannot read chunk ({e.strerror})", where=str(p)) from None
        tensors, meta = I.parse_header(head, str(p), size)
        spec = self.colour_spec if self.manifest.colour == "hash" else None
        I.check_chunk(self.manifest, self.manifest.govs[g], tensors, meta, str(p), spec)

    def check_headers(self) -> list[str]:
        """:meth:`verify` without reading the tensor data: every chunk's place, size and
        header against the manifest (what ``stream info`` checks before it reports them);
        one line per bad chunk."""
        bad = []
        for g in range(self.n_govs):
            try:
                self._check_header(g)
            except UserError as e:
                bad.append(str(e))
        return bad

    def check(self) -> None:
        """:meth:`verify`, raising the first bad chunk's line as a :class:`UserError`."""
        bad = self.verify()
        if bad:
            raise UserError(first_problem(bad))

    def load_gov(self, g: int) -> GovData:
        """Read GOV ``g`` (checksum verified) into memory."""
        from safetensors.numpy import load

        if not 0 <= g < self.n_govs:
            raise IndexError(f"GOV {g} out of range 0..{self.n_govs - 1}")
        blob = self.read_chunk_bytes(g)
        try:
            tensors = load(blob)
        except Exception as e:  # safetensors raises its own error types
            raise UserError(
                f"not a safetensors chunk ({e})", where=str(self.chunk_path(g))
            ) from None
        return GovData(self.manifest, self.manifest.govs[g], tensors, self)


def first_problem(bad: list[str]) -> str:
    """The first of several problem lines, saying how many more there are."""
    more = len(bad) - 1
    return bad[0] + (f" (and {more} more bad chunk{'s' if more > 1 else ''})" if more else "")


def verified_manifest(
    path: Path, cache_key: str | None = None, *, discard_damaged: bool = False
) -> Manifest | None:
    """The manifest of the finished, intact stream at ``path`` (manifest and every chunk
    checked, :meth:`StreamReader.check`) whose summary records ``cache_key``; None when there
    is none, it is another entry, or it is damaged. A damaged one is deleted with one warning
    line when ``discard_damaged`` (a cache entry: it is rebuilt rather than trusted, and never
    fails every later run). This is what a cache hit costs: reading and hashing the stream
    once (docs/reliability.md has the figures)."""
    if not (path / MANIFEST).exists() and not (path / MANIFEST).is_symlink():
        return None
    try:
        r = StreamReader(path)
        if cache_key is not None and r.manifest.summary.get("cache_key") != cache_key:
            return None
        r.check()
    except UserError as e:
        if discard_damaged:
            discard(path, str(e))
        return None
    return r.manifest
