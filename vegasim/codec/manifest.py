"""A stream's manifest: its format constants, tensor names, the typed records of
``manifest.json`` and writing it (docs/stream-format.md is the reference).

Reading one back is :mod:`vegasim.codec.manifest_parse`: a stream may come from anywhere,
so the parser checks every value before it builds these records. The bounds it checks
against (``MAX_*``, chunk names) live here, beside the records they bound.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

FORMAT_NAME = "vegasim-stream"
FORMAT_VERSION = 2
"""2: the manifest's own sha256 in ``manifest.sha256`` beside it. Version 1 (no digest) is
still read, with every other check."""
SUPPORTED_VERSIONS = (1, 2)
MANIFEST = "manifest.json"
DIGEST = "manifest.sha256"
ATTRS = ("means", "quats", "scales", "opacities")
ATTR_DIMS = {"means": 3, "quats": 4, "scales": 3, "opacities": 1}
CODECS = ("vega", "3dgs", "base", "big", "tiny")
"""Codec kinds: Vega; per-frame 3DGS; the ablation rungs of Fig. 11 (base, +big, +tiny)."""
CODEC_COLOUR = {"vega": "hash", "tiny": "hash", "big": "hash", "base": "sh", "3dgs": "sh"}
"""How each codec stores colour (as :data:`vegasim.codec.framecoder.MODES` encodes it)."""
PARTS = ("means", "quats", "scales", "opacities", "sh", "big_hash", "mlp", "tiny_hash")
"""The size parts a frame's bytes are split into (:func:`part_of`)."""

# What the code can represent (object maps and counts are int32; sizes stay far below 2^63).
MAX_ID = 2**31 - 1
MAX_GAUSSIANS = 2**31 - 1
MAX_FRAMES = 10_000_000
MAX_OBJECTS = 65_536
MAX_CHUNK_BYTES = 2**40
MAX_FPS = 1000.0
MAX_NAME = 256
CHUNK_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,127}")
"""A chunk is one plain file name inside the stream folder: no separator, no leading dot (so
no ``..``, no absolute path, no hidden file)."""
RESERVED = frozenset({MANIFEST, DIGEST, "timings.json"})
SHA256 = re.compile(r"[0-9a-f]{64}")


# -- tensor names --------------------------------------------------------------------------
def geom_key(frame: int, obj: int, attr: str) -> str:
    """Tensor name of one object's non-colour attribute at ``frame``."""
    return f"geom/{frame}/{obj}/{attr}"


def sh_key(frame: int, obj: int) -> str:
    """Tensor name of one object's explicit SH at ``frame``."""
    return f"sh/{frame}/{obj}"


def colour_prefix(frame: int, part: str) -> str:
    """Name prefix of a frame's colour tensors; ``part`` is ``key`` or ``residual``."""
    return f"colour/{frame}/{part}/"


def part_of(name: str) -> tuple[int, str]:
    """(frame, size part) of a chunk tensor name. Parts: the four attributes, ``sh``,
    ``big_hash``, ``mlp`` (a key colour's tensors, split by name) and ``tiny_hash``."""
    bits = name.split("/")
    try:
        frame = int(bits[1])
    except (IndexError, ValueError):
        raise ValueError(f"not a stream tensor name: {name!r}") from None
    if bits[0] == "geom" and len(bits) == 4:
        return frame, bits[3].split(".")[0]
    if bits[0] == "sh" and len(bits) == 3:
        return frame, "sh"
    if bits[0] == "colour" and len(bits) >= 4:
        if bits[2] == "residual":
            return frame, "tiny_hash"
        if bits[2] == "key":
            return frame, "mlp" if "mlp" in "/".join(bits[3:]).lower() else "big_hash"
    raise ValueError(f"not a stream tensor name: {name!r}")


# -- manifest records ----------------------------------------------------------------------
@dataclass(frozen=True)
class ObjectEntry:
    """One object of the stream: id (the scene's label), name, Gaussian count."""

    id: int
    name: str
    n_gaussians: int


@dataclass(frozen=True)
class FrameEntry:
    """One frame: its GOV, ``key`` or ``residual``, the objects it stores (all for a key
    frame), payload bytes (tensor data, no chunk header) and those bytes by part."""

    index: int
    gov: int
    kind: str
    stored_objects: tuple[int, ...]
    nbytes: int
    parts: dict[str, int]


@dataclass(frozen=True)
class GovEntry:
    """One GOV: its chunk file, frames, dynamicity and sizes."""

    index: int
    chunk: str
    sha256: str
    nbytes: int
    """Size of the chunk file in bytes (what the network carries)."""
    key_frame: int
    residual_frames: tuple[int, ...]
    dynamicity: tuple[float, ...] | None
    """dyn(O) per object in manifest order (None where the codec measures none)."""
    dynamic_objects: tuple[int, ...]
    """Object ids whose non-colour attributes the residual frames store."""
    parts: dict[str, int]

    @property
    def frames(self) -> tuple[int, ...]:
        """Every frame of the GOV, key first."""
        return (self.key_frame, *self.residual_frames)


@dataclass(frozen=True)
class Manifest:
    """The parsed ``manifest.json`` (docs/stream-format.md). ``data`` keeps the raw JSON."""

    version: int
    codec: str
    colour: str
    """``hash`` (key/residual colours to decode) or ``sh`` (explicit SH)."""
    settings: dict[str, Any]
    scene: dict[str, Any]
    objects: tuple[ObjectEntry, ...]
    govs: tuple[GovEntry, ...]
    frames: tuple[FrameEntry, ...]
    bboxes: np.ndarray  # [F, O, 2, 3] float32
    summary: dict[str, Any]
    data: dict[str, Any] = field(repr=False)

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def object_ids(self) -> tuple[int, ...]:
        return tuple(o.id for o in self.objects)

    @property
    def fps(self) -> float:
        return float(self.scene.get("fps", 30.0))

    @property
    def n_gaussians(self) -> int:
        return sum(o.n_gaussians for o in self.objects)

    def key_colour_frame(self, frame: int) -> int | None:
        """The frame whose key colour (big hash + MLP) ``frame`` decodes with: its own where
        it stores one (the ablation's +big stores one per frame), else its GOV's key frame's;
        None where neither stores one (``sh`` streams). This is the rule's one owner: the
        stream reader (:meth:`~vegasim.codec.gov_data.GovData.big_colour`), the encoder's
        quality check (:class:`~vegasim.codec.stream.FrameDecoder`) and the player's layout
        (``StreamLayout.colour_key``) all ask it."""
        for f in (frame, self.govs[self.frames[frame].gov].key_frame):
            parts = self.frames[f].parts
            if parts.get("big_hash", 0) > 0 or parts.get("mlp", 0) > 0:
                return f
        return None


def build_manifest(
    *,
    codec: str,
    colour: str,
    settings: Mapping[str, Any],
    scene: Mapping[str, Any],
    objects: Iterable[ObjectEntry],
    govs: Iterable[GovEntry],
    frames: Iterable[FrameEntry],
    bboxes: np.ndarray,  # [F, O, 2, 3]
    summary: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The manifest as JSON-able data (the writer adds nothing else)."""
    if codec not in CODECS:
        raise ValueError(f"unknown codec {codec!r}")
    objs = list(objects)
    frs = sorted(frames, key=lambda f: f.index)
    b = np.asarray(bboxes, np.float32)
    if b.shape != (len(frs), len(objs), 2, 3):
        raise ValueError(f"bboxes has shape {b.shape}, expected ({len(frs)}, {len(objs)}, 2, 3)")
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "codec": codec,
        "colour": colour,
        "settings": dict(settings),
        "scene": dict(scene),
        "objects": [{"id": o.id, "name": o.name, "n_gaussians": o.n_gaussians} for o in objs],
        "govs": [
            {
                "index": g.index,
                "chunk": g.chunk,
                "sha256": g.sha256,
                "nbytes": g.nbytes,
                "key_frame": g.key_frame,
                "residual_frames": list(g.residual_frames),
                "dynamicity": None if g.dynamicity is None else [json_f32(x) for x in g.dynamicity],
                "dynamic_objects": list(g.dynamic_objects),
                "parts": dict(g.parts),
            }
            for g in govs
        ],
        "frames": [
            {
                "index": f.index,
                "gov": f.gov,
                "kind": f.kind,
                "stored_objects": list(f.stored_objects),
                "nbytes": f.nbytes,
                "parts": dict(f.parts),
            }
            for f in frs
        ],
        "bboxes": [[[[json_f32(x) for x in c] for c in o] for o in fr] for fr in b],
        "summary": dict(summary or {}),
    }


def json_f32(x: float) -> float:
    """A float32 value as the double whose repr is its shortest float32 string (so the JSON
    is short and reads back to the same float32)."""
    return float(np.format_float_positional(np.float32(x), unique=True, trim="0"))


def dump_manifest(data: Mapping[str, Any]) -> str:
    """The manifest text: one top-level key per line, long lists one entry per line (the
    boxes of one frame per line), so that it diffs and greps well and stays compact."""
    lines = ["{"]
    items = list(data.items())
    for i, (k, v) in enumerate(items):
        end = "," if i < len(items) - 1 else ""
        if isinstance(v, list) and v and isinstance(v[0], (dict, list)):
            lines.append(f"  {json.dumps(k)}: [")
            for j, e in enumerate(v):
                sep = "," if j < len(v) - 1 else ""
                lines.append(f"    {json.dumps(e, separators=(',', ':'))}{sep}")
            lines.append(f"  ]{end}")
        else:
            lines.append(f"  {json.dumps(k)}: {json.dumps(v, separators=(', ', ': '))}{end}")
    lines.append("}")
    return "\n".join(lines) + "\n"
