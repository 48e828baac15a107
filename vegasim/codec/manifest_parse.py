"""Reading ``manifest.json`` back into the records of :mod:`vegasim.codec.manifest`.

A stream may come from anywhere (a download, a hand edit), so :func:`parse_manifest` trusts
nothing: every value is checked for its JSON type, finiteness and a range the code can
represent, and the records are checked against each other (frames against GOVs, parts
against sizes, the summary's size figures against the records they are computed from).
What it cannot see, the chunks, :mod:`vegasim.codec.integrity` checks against these records.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any, NoReturn

import numpy as np

from ..errors import UserError
from .manifest import (
    CHUNK_NAME,
    CODEC_COLOUR,
    CODECS,
    FORMAT_NAME,
    MAX_CHUNK_BYTES,
    MAX_FPS,
    MAX_FRAMES,
    MAX_GAUSSIANS,
    MAX_ID,
    MAX_NAME,
    MAX_OBJECTS,
    PARTS,
    RESERVED,
    SHA256,
    SUPPORTED_VERSIONS,
    FrameEntry,
    GovEntry,
    Manifest,
    ObjectEntry,
    json_f32,
)


def format_version(data: Any, where: str) -> int:
    """The format version of manifest JSON, checked first (before its digest and its values)
    so that a newer stream says "upgrade" rather than what this version finds wrong in it."""
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise UserError(f"not a vegasim stream manifest (format != {FORMAT_NAME!r})", where=where)
    version = data.get("version")
    if type(version) is not int or version not in SUPPORTED_VERSIONS:
        known = ", ".join(map(str, SUPPORTED_VERSIONS))
        if type(version) is not int:  # "1" or 1.0: the type is what is wrong, not the number
            got = (
                "no version key"
                if "version" not in data
                else f"{_kind(version)}, {json.dumps(version)}"
            )
            raise UserError(f"version: expected an integer ({known}), got {got}", where=where)
        raise UserError(
            f"stream format version {version!r} is not supported (this vegasim reads {known}); "
            "re-encode the stream or upgrade vegasim",
            where=where,
        )
    return version


def parse_manifest(data: Any, where: str) -> Manifest:
    """Validate manifest JSON into a :class:`Manifest`; anything missing, of the wrong type,
    out of range or inconsistent is a one-line :class:`UserError` naming the file and the key
    (``govs[2].nbytes: ...``)."""
    version = format_version(data, where)
    v = _Checker(where)
    codec = v.text(v.key(data, "codec", "codec"), "codec")
    if codec not in CODECS:
        raise UserError(f"codec: unknown codec {codec!r} (known: {', '.join(CODECS)})", where=where)
    colour = v.text(v.key(data, "colour", "colour"), "colour")
    if colour != CODEC_COLOUR[codec]:
        v.fail(
            "colour", f"{colour!r} does not fit codec {codec!r} (expected {CODEC_COLOUR[codec]!r})"
        )
    settings = v.mapping(v.key(data, "settings", "settings"), "settings")
    if colour == "hash" or "encoder" in settings:  # sh streams record theirs too (informational)
        colour_spec_from(settings, where)
    scene = v.mapping(v.key(data, "scene", "scene"), "scene")
    objects = _objects(v, v.key(data, "objects", "objects"))
    ids = {o.id for o in objects}
    raw_frames = v.seq(v.key(data, "frames", "frames"), "frames", 1, MAX_FRAMES)
    govs = _govs(v, v.key(data, "govs", "govs"), len(raw_frames), objects)
    frames = _frames(v, raw_frames, govs, ids)
    _scene(v, scene, len(frames))
    for g in govs:
        total: dict[str, int] = {}
        for f in g.frames:
            for k, n in frames[f].parts.items():
                total[k] = total.get(k, 0) + n
        if total != g.parts:
            v.fail(
                f"govs[{g.index}].parts", f"{g.parts} is not the sum of its frames' parts {total}"
            )
        payload = sum(frames[f].nbytes for f in g.frames)
        if payload > g.nbytes:
            v.fail(
                f"govs[{g.index}].nbytes",
                f"{g.nbytes} is less than its frames' {payload} bytes of tensor data",
            )
    bboxes = _bboxes(v, v.key(data, "bboxes", "bboxes"), len(frames), len(objects))
    summary = v.mapping(data.get("summary") or {}, "summary")
    m = Manifest(
        version=version, codec=codec, colour=colour, settings=settings, scene=scene,
        objects=objects, govs=govs, frames=frames, bboxes=bboxes, summary=summary, data=data,
    )  # fmt: skip
    _summary(v, m)
    return m


class _Checker:
    """Typed access to JSON values; every failure names the key path."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, key: str, msg: str) -> NoReturn:
        raise UserError(f"{key}: {msg}", where=self.where)

    def key(self, d: Mapping[str, Any], name: str, path: str) -> Any:
        if name not in d:
            if "." in path or "[" in path:
                self.fail(path.rsplit(".", 1)[0], f"missing key {name!r}")
            raise UserError(f"missing key {name!r}", where=self.where)
        return d[name]

    def mapping(self, x: Any, path: str) -> dict[str, Any]:
        if not isinstance(x, dict):
            self.fail(path, f"expected an object, got {_kind(x)}")
        return x

    def seq(self, x: Any, path: str, lo: int = 0, hi: int = MAX_FRAMES) -> list[Any]:
        if not isinstance(x, list):
            self.fail(path, f"expected a list, got {_kind(x)}")
        if not lo <= len(x) <= hi:
            self.fail(path, f"expected {lo}..{hi} entries, got {len(x)}")
        return x

    def integer(self, x: Any, path: str, lo: int = 0, hi: int = MAX_CHUNK_BYTES) -> int:
        if type(x) is not int:
            self.fail(path, f"expected an integer, got {_kind(x)}")
        if not lo <= x <= hi:
            self.fail(path, f"{x} is out of range {lo}..{hi}")
        return x

    def number(self, x: Any, path: str, lo: float, hi: float, *, nan: bool = False) -> float:
        if type(x) not in (int, float):
            self.fail(path, f"expected a number, got {_kind(x)}")
        f = float(x)
        if math.isnan(f) and nan:
            return f
        if not (math.isfinite(f) and lo <= f <= hi):
            self.fail(path, f"{x!r} is not a finite number in {lo:g}..{hi:g}")
        return f

    def text(self, x: Any, path: str, max_len: int = MAX_NAME) -> str:
        if not isinstance(x, str):
            self.fail(path, f"expected a string, got {_kind(x)}")
        if len(x) > max_len or not x.isprintable():
            self.fail(path, f"expected a printable string of at most {max_len} characters")
        return x

    def ids(self, x: Any, path: str, known: set[int], lo: int = 0) -> tuple[int, ...]:
        out = tuple(
            self.integer(o, f"{path}[{i}]", 0, MAX_ID)
            for i, o in enumerate(self.seq(x, path, lo, MAX_OBJECTS))
        )
        if len(set(out)) != len(out):
            self.fail(path, "lists an object twice")
        unknown = sorted(set(out) - known)
        if unknown:
            self.fail(path, f"object {unknown[0]} is not in objects")
        return out

    def parts(self, x: Any, path: str) -> dict[str, int]:
        d = self.mapping(x, path)
        for k in d:
            if k not in PARTS:
                self.fail(f"{path}.{k}", f"unknown part (known: {', '.join(PARTS)})")
        return {k: self.integer(n, f"{path}.{k}") for k, n in d.items()}


def _kind(x: Any) -> str:
    return {
        bool: "a boolean",
        type(None): "null",
        str: "a string",
        list: "a list",
        dict: "an object",
        int: "an integer",
        float: "a number",
    }.get(type(x), type(x).__name__)


def _objects(v: _Checker, raw: Any) -> tuple[ObjectEntry, ...]:
    out: list[ObjectEntry] = []
    for i, o in enumerate(v.seq(raw, "objects", 0, MAX_OBJECTS)):
        p = f"objects[{i}]"
        o = v.mapping(o, p)
        oid = v.integer(v.key(o, "id", f"{p}.id"), f"{p}.id", 0, MAX_ID)
        if out and oid <= out[-1].id:
            v.fail(f"{p}.id", f"{oid}: ids must be unique and ascending")
        name = v.text(v.key(o, "name", f"{p}.name"), f"{p}.name")
        n = v.integer(
            v.key(o, "n_gaussians", f"{p}.n_gaussians"), f"{p}.n_gaussians", 0, MAX_GAUSSIANS
        )
        out.append(ObjectEntry(oid, name, n))
    return tuple(out)


def _govs(
    v: _Checker, raw: Any, n_frames: int, objects: tuple[ObjectEntry, ...]
) -> tuple[GovEntry, ...]:
    ids = {o.id for o in objects}
    out: list[GovEntry] = []
    chunks: set[str] = set()
    start = 0
    for i, g in enumerate(v.seq(raw, "govs", 1, n_frames)):
        p = f"govs[{i}]"
        g = v.mapping(g, p)
        if v.integer(v.key(g, "index", f"{p}.index"), f"{p}.index", 0, MAX_FRAMES) != i:
            v.fail(f"{p}.index", f"expected {i} (GOVs in order)")
        chunk = v.text(v.key(g, "chunk", f"{p}.chunk"), f"{p}.chunk")
        if not CHUNK_NAME.fullmatch(chunk) or chunk in RESERVED:
            v.fail(
                f"{p}.chunk",
                f"{chunk!r} is not a plain file name inside the stream "
                "(letters, digits, '_', '-', '.'; no path, no leading dot)",
            )
        if chunk in chunks:
            v.fail(f"{p}.chunk", f"{chunk!r} is named by another GOV too")
        chunks.add(chunk)
        sha = v.text(v.key(g, "sha256", f"{p}.sha256"), f"{p}.sha256")
        if not SHA256.fullmatch(sha):
            v.fail(f"{p}.sha256", "expected 64 lower-case hex digits")
        nbytes = v.integer(v.key(g, "nbytes", f"{p}.nbytes"), f"{p}.nbytes", 10, MAX_CHUNK_BYTES)
        key = v.integer(v.key(g, "key_frame", f"{p}.key_frame"), f"{p}.key_frame", 0, MAX_FRAMES)
        if key != start:
            v.fail(f"{p}.key_frame", f"{key}: expected {start} (GOVs cover the frames in order)")
        res_raw = v.seq(
            v.key(g, "residual_frames", f"{p}.residual_frames"), f"{p}.residual_frames", 0, n_frames
        )
        res = tuple(
            v.integer(x, f"{p}.residual_frames[{j}]", 0, MAX_FRAMES) for j, x in enumerate(res_raw)
        )
        if res != tuple(range(key + 1, key + 1 + len(res))):
            v.fail(
                f"{p}.residual_frames", "must be the frames right after the key frame, ascending"
            )
        start = key + 1 + len(res)
        if start > n_frames:
            v.fail(f"{p}.residual_frames", f"runs past the last frame ({n_frames - 1})")
        dyn_raw = v.key(g, "dynamicity", f"{p}.dynamicity")
        dyn = None
        if dyn_raw is not None:
            dyn = tuple(
                v.number(x, f"{p}.dynamicity[{j}]", 0.0, 1.0)
                for j, x in enumerate(v.seq(dyn_raw, f"{p}.dynamicity", len(objects), len(objects)))
            )
        dynamic = v.ids(
            v.key(g, "dynamic_objects", f"{p}.dynamic_objects"), f"{p}.dynamic_objects", ids
        )
        parts = v.parts(v.key(g, "parts", f"{p}.parts"), f"{p}.parts")
        out.append(GovEntry(i, chunk, sha, nbytes, key, res, dyn, dynamic, parts))
    if start != n_frames:
        v.fail("govs", f"cover frames 0..{start - 1} of 0..{n_frames - 1}")
    return tuple(out)


def _frames(
    v: _Checker, raw: list[Any], govs: tuple[GovEntry, ...], ids: set[int]
) -> tuple[FrameEntry, ...]:
    gov_of = [g for g in govs for _ in g.frames]
    out: list[FrameEntry] = []
    for i, f in enumerate(raw):
        p = f"frames[{i}]"
        f = v.mapping(f, p)
        if v.integer(v.key(f, "index", f"{p}.index"), f"{p}.index", 0, MAX_FRAMES) != i:
            v.fail(f"{p}.index", f"expected {i} (indices run 0..F-1)")
        g = gov_of[i]
        if v.integer(v.key(f, "gov", f"{p}.gov"), f"{p}.gov", 0, MAX_FRAMES) != g.index:
            v.fail(f"{p}.gov", f"expected {g.index}, the GOV whose frames hold it")
        kind = v.text(v.key(f, "kind", f"{p}.kind"), f"{p}.kind")
        want = "key" if i == g.key_frame else "residual"
        if kind != want:
            v.fail(f"{p}.kind", f"{kind!r}: expected {want!r}")
        stored = v.ids(
            v.key(f, "stored_objects", f"{p}.stored_objects"), f"{p}.stored_objects", ids
        )
        if kind == "key" and set(stored) != ids:
            v.fail(f"{p}.stored_objects", "a key frame stores every object")
        nbytes = v.integer(v.key(f, "nbytes", f"{p}.nbytes"), f"{p}.nbytes")
        parts = v.parts(v.key(f, "parts", f"{p}.parts"), f"{p}.parts")
        if sum(parts.values()) != nbytes:
            v.fail(f"{p}.nbytes", f"{nbytes} is not the sum of its parts ({sum(parts.values())})")
        out.append(FrameEntry(i, g.index, kind, stored, nbytes, parts))
    return tuple(out)


def _scene(v: _Checker, scene: dict[str, Any], n_frames: int) -> None:
    if "fps" in scene:
        v.number(scene["fps"], "scene.fps", 1e-3, MAX_FPS)
    if (
        "n_frames" in scene
        and v.integer(scene["n_frames"], "scene.n_frames", 1, MAX_FRAMES) != n_frames
    ):
        v.fail("scene.n_frames", f"{scene['n_frames']}, but frames lists {n_frames}")
    if "sh_degree" in scene:
        v.integer(scene["sh_degree"], "scene.sh_degree", 0, 3)
    for k in ("name", "content_hash"):
        if k in scene:
            v.text(scene[k], f"scene.{k}")


def _bboxes(v: _Checker, raw: Any, n_frames: int, n_objects: int) -> np.ndarray:
    """[F, O, 2, 3] float32: every value a finite JSON number, each box's min <= max."""
    flat: list[float] = []
    for i, fr in enumerate(v.seq(raw, "bboxes", n_frames, n_frames)):
        for k, box in enumerate(v.seq(fr, f"bboxes[{i}]", n_objects, n_objects)):
            corners = v.seq(box, f"bboxes[{i}][{k}]", 2, 2)
            for c in corners:
                c = v.seq(c, f"bboxes[{i}][{k}]", 3, 3)
                if not all(type(x) in (int, float) for x in c):
                    v.fail(f"bboxes[{i}][{k}]", "expected numbers")
                flat.extend(c)
    with np.errstate(over="ignore", invalid="ignore"):
        b = np.asarray(flat, np.float64).reshape(n_frames, n_objects, 2, 3).astype(np.float32)
    bad = ~np.isfinite(b).all(axis=(2, 3)) | (b[:, :, 0] > b[:, :, 1]).any(axis=2)
    if bad.any():
        i, k = (int(x) for x in np.argwhere(bad)[0])
        box = [[json_f32(x) for x in c] for c in b[i, k]]
        v.fail(f"bboxes[{i}][{k}]", f"{box} is not a box of finite float32 corners, min <= max")
    return b


QUALITY_KEYS = {
    "encoder_psnr_mean": (0.0, 1000.0),
    "encoder_psnr_min": (0.0, 1000.0),
    "encoder_ssim_mean": (-1.0, 1.0),
    "encoder_ssim_min": (-1.0, 1.0),
}


def _summary(v: _Checker, m: Manifest) -> None:
    """The summary is what ``vegasim encode`` printed: its size figures must be those of the
    records (:func:`vegasim.codec.stream.summarise`), its quality figures numbers in range
    (NaN where no frame was measured)."""
    from .stream import summarise

    s = m.summary
    for k, want in summarise(m).items():
        if k in s and not _same(s[k], want):
            v.fail(
                f"summary.{k}",
                f"{_short(s[k])} does not match the GOVs and frames ({_short(want)})",
            )
    for k, (lo, hi) in QUALITY_KEYS.items():
        if k in s:
            v.number(s[k], f"summary.{k}", lo, hi, nan=True)
    for k in ("encoder_psnr_db", "encoder_ssim"):
        if k in s:
            lo, hi = QUALITY_KEYS[k.replace("_db", "") + "_mean"]
            for i, x in enumerate(v.seq(s[k], f"summary.{k}", 0, m.n_frames)):
                v.number(x, f"summary.{k}[{i}]", lo, hi, nan=True)
    if "quality_cameras" in s:
        v.integer(s["quality_cameras"], "summary.quality_cameras", 0, 1_000_000)
    for k in ("cache_key", "codec", "dynamicity_method", "gov_planner"):
        if k in s:
            v.text(s[k], f"summary.{k}")


def _same(a: Any, b: Any) -> bool:
    if isinstance(b, float) or isinstance(a, float):
        if type(a) not in (int, float) or type(b) not in (int, float):
            return False
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(b, dict):
        return isinstance(a, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in b)
    if isinstance(b, (list, tuple)):
        return isinstance(a, list) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def _short(x: Any) -> str:
    t = json.dumps(x) if not isinstance(x, float) else repr(x)
    return t if len(t) <= 60 else t[:57] + "..."


COLOUR_LIMITS = {
    "levels": 64,
    "features": 64,
    "mlp_layers": 64,
    "mlp_hidden": 65_536,
    "base_resolution": 2**24,
    "finest_resolution": 2**24,
}
"""Bounds on a stream's colour settings beyond the scenario schema's (far above any codec)."""


def colour_spec_from(settings: Mapping[str, Any], where: str) -> Any:
    """The :class:`~vegasim.codec.colour.ColourSpec` of a ``hash`` stream's settings (the
    ``[encoder]`` keys it was encoded with), checked as a scenario's are."""
    from pydantic import ValidationError

    from ..scenario_tables import EncoderConfig
    from .colour_spec import ColourSpec

    enc = settings.get("encoder")
    if not isinstance(enc, dict):
        raise UserError(
            "settings.encoder: a hash-colour stream needs its encoder settings (an object)",
            where=where,
        )
    for k, hi in COLOUR_LIMITS.items():  # the spec's sizes are computed level by level
        x = enc.get(k)
        if type(x) is int and x > hi:
            raise UserError(f"settings.encoder.{k}: {x} is out of range 1..{hi}", where=where)
    try:
        return ColourSpec.from_config(EncoderConfig.model_validate(enc))
    except ValidationError as e:
        err = e.errors(include_url=False)[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise UserError(f"settings.encoder.{loc}: {err['msg']}", where=where) from None
    except UserError as e:
        msg = str(e)[len(e.where) + 2 :] if e.where else str(e)
        raise UserError(f"settings.encoder: {msg}", where=where) from None
    except (ValueError, TypeError, OverflowError) as e:
        raise UserError(f"settings.encoder: {e}", where=where) from None
