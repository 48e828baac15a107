"""A stream's integrity: the manifest's digest, files confined to the stream folder, and each
chunk's tensors checked against the manifest records that describe them.

A stream is untrusted input (it may have been downloaded, copied or edited), so reading one
checks, in this order and each as a one-line :class:`~vegasim.errors.UserError` naming the
stream, the key or the chunk and what is wrong:

1. ``manifest.json`` is a regular file of bounded size holding JSON (no directory, no FIFO,
   no nesting deep enough to overflow the parser);
2. its sha256 is the one ``manifest.sha256`` records (format 2 and later; the line is in
   ``sha256sum`` format, so ``sha256sum -c manifest.sha256`` checks it too). The digest
   catches damage and hand edits, not forgery: whoever can rewrite the manifest can rewrite
   its digest, which is why everything below is checked as well;
3. every value of the manifest (:func:`vegasim.codec.manifest_parse.parse_manifest`);
4. per chunk, when it is read: a plain file name inside the stream folder (no symlink out of
   it), a regular file of exactly ``nbytes`` bytes (so a huge or endless file is never read),
   the manifest's sha256, then its safetensors header: every tensor name one of the stream's,
   of a frame of this GOV and an object of the manifest, with the dtype and shape the format
   allows, as many Gaussians as ``objects[].n_gaussians`` says, every key-frame tensor there,
   the bytes per frame and part those of ``frames[].parts``, and the chunk's metadata naming
   this format version and GOV (:func:`check_chunk`).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

from ..errors import UserError
from .manifest import ATTR_DIMS, ATTRS, DIGEST, FORMAT_NAME, MANIFEST, GovEntry, Manifest, part_of

MAX_MANIFEST_BYTES = 256 * 2**20
"""A manifest is a few hundred kB for a 300-frame stream; anything past this is refused."""
MAX_HEADER_BYTES = 100 * 2**20
"""safetensors' own limit on a header."""
DIGEST_LINE = re.compile(rb"([0-9a-f]{64})  manifest\.json\r?\n?")

DTYPES = {"F64": 8, "F32": 4, "F16": 2, "BF16": 2, "I64": 8, "I32": 4, "I16": 2, "I8": 1,
          "U64": 8, "U32": 4, "U16": 2, "U8": 1, "BOOL": 1}  # fmt: skip
"""safetensors dtypes and their item sizes (what a header may name at all)."""
_NUM = r"(0|[1-9][0-9]{0,9})"
GEOM = re.compile(rf"geom/{_NUM}/{_NUM}/(means|quats|scales|opacities)(\.range)?")
SH = re.compile(rf"sh/{_NUM}/{_NUM}")
COLOUR = re.compile(rf"colour/{_NUM}/(key|residual)/([A-Za-z0-9_.]+)")


# -- files -----------------------------------------------------------------------------------
def read_regular(path: Path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, which must be a regular file of at most ``limit`` bytes (a
    directory, a FIFO or a device is refused before it is opened, so nothing blocks)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UserError(f"no {what}", where=str(path)) from None
    except OSError as e:
        raise UserError(f"cannot read {what} ({e.strerror})", where=str(path)) from None
    if stat.S_ISDIR(st.st_mode):
        raise UserError(f"is a directory, not a {what} file", where=str(path))
    if not stat.S_ISREG(st.st_mode):
        raise UserError(f"is not a regular file (a {what} must be one)", where=str(path))
    if st.st_size > limit:
        raise UserError(
            f"{st.st_size:,} bytes: larger than any {what} ({limit:,} at most)", where=str(path)
        )
    try:
        with open(path, "rb") as f:
            return f.read(limit + 1)
    except OSError as e:
        raise UserError(f"cannot read {what} ({e.strerror})", where=str(path)) from None


def load_manifest_json(root: Path) -> tuple[bytes, Any]:
    """(bytes, parsed JSON) of ``root/manifest.json``."""
    path = root / MANIFEST
    blob = read_regular(path, MAX_MANIFEST_BYTES, MANIFEST)
    try:
        return blob, json.loads(blob.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise UserError(f"not UTF-8 text ({e.reason} at byte {e.start})", where=str(path)) from None
    except json.JSONDecodeError as e:
        raise UserError(f"not JSON ({e})", where=str(path)) from None
    except RecursionError:
        raise UserError("not JSON a stream writes (nested too deeply)", where=str(path)) from None


def sha256_hex(blob: bytes) -> str:
    return hashlib.sha256(blob).hexdigest()


def digest_text(manifest_blob: bytes) -> str:
    """The contents of ``manifest.sha256`` for a manifest (``sha256sum`` format)."""
    return f"{sha256_hex(manifest_blob)}  {MANIFEST}\n"


def check_digest(root: Path, manifest_blob: bytes, version: int) -> bool:
    """True when ``manifest.sha256`` matches the manifest; False for a format-1 stream that
    has none; a :class:`UserError` when it does not match, is malformed, or is missing from a
    stream of format 2 or later."""
    path = root / DIGEST
    if not path.exists() and not path.is_symlink():
        if version >= 2:
            raise UserError(
                f"no {DIGEST}: the manifest's digest is missing (format {version} streams "
                "have one); re-encode or copy the whole stream folder",
                where=str(root),
            )
        return False
    text = read_regular(path, 4096, "manifest digest")
    m = DIGEST_LINE.fullmatch(text)
    if m is None:
        raise UserError(f"not a digest line ('<64 hex digits>  {MANIFEST}')", where=str(path))
    found = sha256_hex(manifest_blob)
    if m.group(1).decode() != found:
        raise UserError(
            f"does not match {DIGEST} (sha256 {found}, recorded {m.group(1).decode()}): "
            "the manifest was edited or damaged; re-encode the stream",
            where=str(root / MANIFEST),
        )
    return True


def chunk_file(root: Path, name: str) -> tuple[Path, int]:
    """(path, size) of a chunk: inside the stream folder (a symlink may only point inside
    it) and a regular file. ``name`` was checked to be a plain file name by the manifest."""
    p = root / name
    try:
        st = os.lstat(p)
        if stat.S_ISLNK(st.st_mode):
            target = p.resolve()
            if not target.is_relative_to(root.resolve()):
                raise UserError(f"is a symlink out of the stream (to {target})", where=str(p))
            st = os.stat(p)
    except FileNotFoundError:
        raise UserError("chunk file missing", where=str(p)) from None
    except (OSError, RuntimeError) as e:  # RuntimeError: a symlink loop (resolve, Python < 3.13)
        raise UserError(
            f"cannot read chunk ({getattr(e, 'strerror', None) or e})", where=str(p)
        ) from None
    if not stat.S_ISREG(st.st_mode):
        raise UserError("not a regular file (a chunk must be one)", where=str(p))
    return p, st.st_size


# -- chunk headers -----------------------------------------------------------------------------
@dataclass(frozen=True)
class TensorInfo:
    """One tensor of a safetensors header."""

    dtype: str
    shape: tuple[int, ...]
    nbytes: int


def read_header(path: Path, size: int, where: str) -> bytes:
    """The first bytes of a safetensors file, through its JSON header (what
    :func:`parse_header` needs with ``size``), without reading its data."""
    with open(path, "rb") as f:
        head = f.read(8)
        if len(head) == 8:
            (n,) = struct.unpack("<Q", head)
            if 2 <= n <= min(MAX_HEADER_BYTES, size - 8):
                head += f.read(n)
    return head


def parse_header(
    blob: bytes, where: str, size: int | None = None
) -> tuple[dict[str, TensorInfo], dict[str, str]]:
    """(tensors, metadata) of a safetensors file, its layout checked: a bounded JSON header,
    known dtypes, sizes that match the shapes, data ranges that tile the data section exactly.
    ``blob`` is the whole file, or (with the file's ``size``) its first bytes through the
    header."""
    size = len(blob) if size is None else size
    if size < 8 or len(blob) < 8:
        raise UserError(f"not a safetensors chunk ({size} bytes)", where=where)
    (n,) = struct.unpack("<Q", blob[:8])
    if not 2 <= n <= min(MAX_HEADER_BYTES, size - 8, len(blob) - 8):
        raise UserError(f"not a safetensors chunk (header length {n} of {size} bytes)", where=where)
    try:
        head = json.loads(blob[8 : 8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise UserError(f"not a safetensors chunk (header: {e})", where=where) from None
    if not isinstance(head, dict):
        raise UserError("not a safetensors chunk (header is not an object)", where=where)
    meta = head.pop("__metadata__", None) or {}
    if not isinstance(meta, dict) or not all(isinstance(v, str) for v in meta.values()):
        raise UserError("chunk metadata must map names to strings", where=where)
    data_len = size - 8 - n
    tensors: dict[str, TensorInfo] = {}
    spans = []
    for name, t in head.items():
        if not (
            isinstance(t, dict)
            and t.get("dtype") in DTYPES
            and isinstance(t.get("shape"), list)
            and isinstance(t.get("data_offsets"), list)
            and len(t["data_offsets"]) == 2
        ):
            raise UserError(f"tensor {name!r}: malformed header entry", where=where)
        shape = t["shape"]
        a, b = t["data_offsets"]
        if not all(type(x) is int and x >= 0 for x in (*shape, a, b)) or not a <= b <= data_len:
            raise UserError(f"tensor {name!r}: bad shape or data range", where=where)
        count = 1
        for x in shape:
            count *= x
        if count * DTYPES[t["dtype"]] != b - a:
            raise UserError(
                f"tensor {name!r}: {b - a} bytes for shape {shape} of {t['dtype']}", where=where
            )
        tensors[name] = TensorInfo(t["dtype"], tuple(shape), b - a)
        spans.append((a, b))
    end = 0
    for a, b in sorted(spans):
        if a != end:
            raise UserError("tensor data ranges overlap or leave gaps", where=where)
        end = b
    if end != data_len:
        raise UserError(f"tensor data ends at byte {end} of {data_len}", where=where)
    return tensors, meta


def colour_shapes(spec: Any) -> dict[str, dict[str, tuple[str, tuple[int, ...]]]]:
    """part (``key``/``residual``) -> tensor name -> (dtype, shape) a ``hash`` stream's
    colour tensors have under ``spec`` (a :class:`~vegasim.codec.colour.ColourSpec`)."""
    key: dict[str, tuple[str, tuple[int, ...]]] = {
        "big_table": ("F16", (spec.big.n_entries, spec.big.features)),
        "aabb": ("F32", (2, 3)),
        "mlp_act_range": ("F32", (spec.mlp.layers + 3, 2)),
    }
    for i, (n_in, n_out) in enumerate(spec.mlp.shapes):
        key[f"mlp.w{i}"] = ("F32", (n_in, n_out))
        key[f"mlp.b{i}"] = ("F32", (n_out,))
    return {
        "key": key,
        "residual": {"tiny_table": ("F16", (spec.tiny.n_entries, spec.tiny.features))},
    }


def check_chunk(
    m: Manifest,
    g: GovEntry,
    tensors: Mapping[str, TensorInfo],
    meta: Mapping[str, str],
    where: str,
    spec: Any = None,
) -> None:
    """Check one GOV's chunk header against the manifest (module docstring, step 4).
    ``spec``: the stream's ColourSpec (``hash`` streams)."""

    def fail(msg: str) -> NoReturn:
        raise UserError(msg, where=where)

    want_meta = f"{FORMAT_NAME} {m.version} gov {g.index}"
    if meta.get("vegasim") != want_meta:
        fail(
            f"chunk metadata says {meta.get('vegasim')!r}, expected {want_meta!r} (a chunk of another GOV or stream?)"
        )
    counts = {o.id: o.n_gaussians for o in m.objects}
    frames = set(g.frames)
    parts: dict[int, dict[str, int]] = {f: {} for f in g.frames}
    geom: dict[tuple[int, int, str], str] = {}
    ranges: dict[tuple[int, int, str], tuple[int, ...]] = {}
    sh: set[tuple[int, int]] = set()
    colours: dict[tuple[int, str], set[str]] = {}
    if m.colour == "hash" and spec is None:
        raise ValueError("check_chunk needs the ColourSpec of a hash-colour stream")
    shapes = colour_shapes(spec) if m.colour == "hash" else None
    for name, t in tensors.items():
        try:
            f, part = part_of(name)
        except ValueError:
            fail(f"tensor {name!r} is not a stream tensor name")
        if f not in frames:
            fail(
                f"tensor {name!r}: frame {f} is not in GOV {g.index} (frames {g.frames[0]}..{g.frames[-1]})"
            )
        parts[f][part] = parts[f].get(part, 0) + t.nbytes
        if (mg := GEOM.fullmatch(name)) is not None:
            o, attr, is_range = int(mg.group(2)), mg.group(3), mg.group(4) is not None
            _object(fail, name, o, counts, f, g, m)
            d = ATTR_DIMS[attr]
            if is_range:
                if t.dtype != "F32" or t.shape != (2, d):
                    fail(f"tensor {name!r}: expected F32 [2, {d}], got {t.dtype} {list(t.shape)}")
                ranges[(f, o, attr)] = t.shape
                continue
            n = counts[o]
            ok = t.shape in ((n,), (n, 1)) if attr == "opacities" else t.shape == (n, d)
            if t.dtype not in ("F32", "F16", "I16") or not ok:
                fail(
                    f"tensor {name!r}: {t.dtype} {list(t.shape)}, expected F32/F16/I16 "
                    f"[{n}{', ' + str(d) if attr != 'opacities' else ''}] (object {o} has {n} Gaussians)"
                )
            geom[(f, o, attr)] = t.dtype
        elif (ms := SH.fullmatch(name)) is not None:
            o = int(ms.group(2))
            _object(fail, name, o, counts, f, g, m)
            if m.colour != "sh":
                fail(f"tensor {name!r}: explicit SH in a {m.colour!r}-colour stream")
            n = counts[o]
            if (
                t.dtype != "F32"
                or len(t.shape) != 3
                or t.shape[0] != n
                or t.shape[1] not in (1, 4, 9, 16)
                or t.shape[2] != 3
            ):
                fail(
                    f"tensor {name!r}: {t.dtype} {list(t.shape)}, expected F32 [{n}, K, 3] with K in 1, 4, 9, 16"
                )
            sh.add((f, o))
        elif (mc := COLOUR.fullmatch(name)) is not None:
            which, sub = mc.group(2), mc.group(3)
            if shapes is None:
                fail(f"tensor {name!r}: colour tensors in a {m.colour!r}-colour stream")
            exp = shapes[which].get(sub)
            if exp is None:
                fail(
                    f"tensor {name!r}: not a {which} colour tensor (expected {', '.join(shapes[which])})"
                )
            if (t.dtype, t.shape) != exp:
                fail(
                    f"tensor {name!r}: {t.dtype} {list(t.shape)}, expected {exp[0]} {list(exp[1])} "
                    "(the stream's colour settings)"
                )
            colours.setdefault((f, which), set()).add(sub)
        else:
            fail(f"tensor {name!r} is not a stream tensor name")
    for (f, o, attr), dt in geom.items():
        if (dt == "I16") != ((f, o, attr) in ranges):
            fail(
                f"tensor {name_of(f, o, attr)!r}: an int16 attribute needs its .range and only it has one"
            )
    for key in ranges:
        if key not in geom:
            fail(f"tensor {name_of(*key)}.range without its attribute")
    k = g.key_frame
    for o in counts:
        for attr in ATTRS:
            if (k, o, attr) not in geom:
                fail(f"lacks {name_of(k, o, attr)!r}: a key frame stores every object's attributes")
        if m.colour == "sh" and (k, o) not in sh:
            fail(f"lacks 'sh/{k}/{o}': an sh stream's key frame stores every object's SH")
    if shapes is not None:
        for (f, which), subs in colours.items():
            missing = sorted(set(shapes[which]) - subs)
            if missing:
                fail(f"frame {f}'s {which} colour lacks {', '.join(missing)}")
        if (k, "key") not in colours:
            fail(f"lacks the key colour of key frame {k}")
    for f in g.frames:
        want = m.frames[f].parts
        got = parts[f]
        if got != want:
            fail(
                f"frame {f} holds {dict(sorted(got.items()))} bytes by part, frames[{f}].parts says {dict(sorted(want.items()))}"
            )


def name_of(f: int, o: int, attr: str) -> str:
    return f"geom/{f}/{o}/{attr}"


def _object(
    fail: Any, name: str, o: int, counts: Mapping[int, int], f: int, g: GovEntry, m: Manifest
) -> None:
    if o not in counts:
        fail(f"tensor {name!r}: object {o} is not in the manifest's objects")
    if f != g.key_frame and o not in m.frames[f].stored_objects:
        fail(f"tensor {name!r}: object {o} is not among frames[{f}].stored_objects")
