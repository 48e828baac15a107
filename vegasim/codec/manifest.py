"""A stream's manifest: tensor names, the typed records of ``manifest.json``, and its
reading and writing (docs/stream-format.md is the reference)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import UserError

FORMAT_NAME = "vegasim-stream"
FORMAT_VERSION = 1
SUPPORTED_VERSIONS = (1,)
MANIFEST = "manifest.json"
ATTRS = ("means", "quats", "scales", "opacities")
ATTR_DIMS = {"means": 3, "quats": 4, "scales": 3, "opacities": 1}
CODECS = ("vega", "3dgs", "base", "big", "tiny")
"""Codec kinds: Vega; per-frame 3DGS; the ablation rungs of Fig. 11 (base, +big, +tiny)."""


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
                "dynamicity": None if g.dynamicity is None else [_f32(x) for x in g.dynamicity],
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
        "bboxes": [[[[_f32(x) for x in c] for c in o] for o in fr] for fr in b],
        "summary": dict(summary or {}),
    }


def _f32(x: float) -> float:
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


def parse_manifest(data: Any, where: str) -> Manifest:
    """Validate manifest JSON; anything missing or malformed is a one-line :class:`UserError`
    naming the file and key."""
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise UserError(f"not a vegasim stream manifest (format != {FORMAT_NAME!r})", where=where)
    version = data.get("version")
    if version not in SUPPORTED_VERSIONS:
        known = ", ".join(map(str, SUPPORTED_VERSIONS))
        raise UserError(
            f"stream format version {version!r} is not supported (this vegasim reads {known}); "
            "re-encode the stream or upgrade vegasim",
            where=where,
        )
    try:
        objects = tuple(
            ObjectEntry(int(o["id"]), str(o["name"]), int(o["n_gaussians"]))
            for o in data["objects"]
        )
        govs = tuple(
            GovEntry(
                index=int(g["index"]),
                chunk=str(g["chunk"]),
                sha256=str(g["sha256"]),
                nbytes=int(g["nbytes"]),
                key_frame=int(g["key_frame"]),
                residual_frames=tuple(int(x) for x in g["residual_frames"]),
                dynamicity=None if g["dynamicity"] is None else tuple(map(float, g["dynamicity"])),
                dynamic_objects=tuple(int(x) for x in g["dynamic_objects"]),
                parts={str(k): int(v) for k, v in g["parts"].items()},
            )
            for g in data["govs"]
        )
        frames = tuple(
            FrameEntry(
                index=int(f["index"]),
                gov=int(f["gov"]),
                kind=str(f["kind"]),
                stored_objects=tuple(int(x) for x in f["stored_objects"]),
                nbytes=int(f["nbytes"]),
                parts={str(k): int(v) for k, v in f["parts"].items()},
            )
            for f in data["frames"]
        )
        bboxes = np.asarray(data["bboxes"], np.float32).reshape(len(frames), len(objects), 2, 3)
        m = Manifest(
            version=int(version),
            codec=str(data["codec"]),
            colour=str(data["colour"]),
            settings=dict(data["settings"]),
            scene=dict(data["scene"]),
            objects=objects,
            govs=govs,
            frames=frames,
            bboxes=bboxes,
            summary=dict(data.get("summary") or {}),
            data=data,
        )
    except KeyError as e:
        raise UserError(f"missing key {e.args[0]!r}", where=where) from None
    except (TypeError, ValueError, AttributeError) as e:
        raise UserError(f"malformed manifest ({e})", where=where) from None
    if m.codec not in CODECS:
        raise UserError(f"codec: unknown codec {m.codec!r} (known: {', '.join(CODECS)})", where=where)
    if [f.index for f in frames] != list(range(len(frames))):
        raise UserError("frames: indices must run 0..F-1", where=where)
    for g in govs:
        for fr in g.frames:
            if not 0 <= fr < len(frames) or frames[fr].gov != g.index:
                raise UserError(f"govs[{g.index}]: frame {fr} does not belong to it", where=where)
    return m
