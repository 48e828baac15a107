"""Binary PLY, the container format under a 3DGS file: the header (elements, scalar and
list properties, comments) and a vertex table read or written in one pass as a numpy
structured array. Nothing here knows what the properties mean; :mod:`vegasim.scene.ply`
reads and writes the 3DGS layout on top of it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError

# PLY scalar type names (both spellings of the spec) -> little-endian numpy dtype.
PLY_TYPES: dict[str, str] = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "<i2", "int16": "<i2",
    "ushort": "<u2", "uint16": "<u2",
    "int": "<i4", "int32": "<i4",
    "uint": "<u4", "uint32": "<u4",
    "float": "<f4", "float32": "<f4",
    "double": "<f8", "float64": "<f8",
}  # fmt: skip
# numpy dtype -> the PLY type name 3DGS tools expect when we write.
NP_TO_PLY = {
    np.dtype("i1"): "char", np.dtype("u1"): "uchar",
    np.dtype("<i2"): "short", np.dtype("<u2"): "ushort",
    np.dtype("<i4"): "int", np.dtype("<u4"): "uint",
    np.dtype("<f4"): "float", np.dtype("<f8"): "double",
}  # fmt: skip

_MAX_HEADER = 1 << 20  # a header longer than 1 MiB is not a 3DGS PLY


@dataclass(frozen=True)
class PlyElement:
    """One element of a PLY header: its name, row count and scalar properties."""

    name: str
    count: int
    properties: tuple[tuple[str, str], ...]  # (name, numpy dtype string)
    lists: tuple[str, ...] = ()  # names of list properties (variable-length rows)

    @property
    def has_lists(self) -> bool:
        return bool(self.lists)

    @property
    def dtype(self) -> np.dtype:
        """The structured dtype of one row (only defined without list properties)."""
        return np.dtype([(n, t) for n, t in self.properties])


@dataclass(frozen=True)
class PlyHeader:
    """A parsed PLY header: where the body starts and what it holds."""

    path: Path
    header_bytes: int
    elements: tuple[PlyElement, ...]
    comments: tuple[str, ...] = ()

    def element(self, name: str) -> PlyElement:
        for e in self.elements:
            if e.name == name:
                return e
        raise UserError(f"no '{name}' element in the PLY header", where=str(self.path))


# -- header ------------------------------------------------------------------------------
def read_header(path: str | Path) -> PlyHeader:
    """Parse the header of a binary little-endian PLY; anything else is a :class:`UserError`."""
    path = Path(path)
    where = str(path)
    try:
        with open(path, "rb") as f:
            head = f.read(min(_MAX_HEADER, max(os.fstat(f.fileno()).st_size, 0)))
    except FileNotFoundError:
        raise UserError("file not found", where=where) from None
    except IsADirectoryError:
        raise UserError("is a folder, expected a .ply file", where=where) from None
    if not head.startswith(b"ply"):
        raise UserError("not a PLY file (it does not start with 'ply')", where=where)
    end = head.find(b"end_header")
    if end < 0:
        raise UserError("not a PLY file (no 'end_header' in its first 1 MiB)", where=where)
    stop = head.find(b"\n", end)
    if stop < 0:
        raise UserError("PLY header ends without a newline after 'end_header'", where=where)
    try:
        lines = head[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise UserError("PLY header is not ASCII text", where=where) from None
    elements: list[PlyElement] = []
    comments: list[str] = []
    fmt = None
    cur: dict | None = None
    for lineno, raw in enumerate(lines[1:], start=2):
        words = raw.split()
        if not words:
            continue
        kw = words[0]
        if kw in ("comment", "obj_info"):
            comments.append(raw[len(kw) :].strip())
        elif kw == "format":
            fmt = words[1] if len(words) > 1 else ""
            if fmt == "ascii":
                raise UserError(
                    "ascii PLY is not supported; save it as binary_little_endian "
                    "(e.g. plyfile: PlyData(..., text=False))",
                    where=where,
                )
            if fmt != "binary_little_endian":
                raise UserError(
                    f"PLY format {fmt!r} is not supported; expected binary_little_endian "
                    "(the 3DGS layout)",
                    where=where,
                )
        elif kw == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise UserError(f"bad PLY header line {lineno}: {raw.strip()!r}", where=where)
            if cur is not None:
                elements.append(_element(cur))
            cur = {"name": words[1], "count": int(words[2]), "props": [], "lists": []}
        elif kw == "property":
            if cur is None:
                msg = f"PLY header line {lineno}: property before any element"
                raise UserError(msg, where=where)
            if len(words) >= 2 and words[1] == "list":
                cur["lists"].append(words[-1])
                continue
            if len(words) != 3:
                raise UserError(f"bad PLY header line {lineno}: {raw.strip()!r}", where=where)
            if words[1] not in PLY_TYPES:
                raise UserError(
                    f"property {words[2]!r} has unknown PLY type {words[1]!r}", where=where
                )
            cur["props"].append((words[2], PLY_TYPES[words[1]]))
        else:
            raise UserError(f"bad PLY header line {lineno}: {raw.strip()!r}", where=where)
    if fmt is None:
        raise UserError("PLY header has no 'format' line", where=where)
    if cur is not None:
        elements.append(_element(cur))
    for e in elements:
        seen = [n for n, _ in e.properties]
        dup = {n for n in seen if seen.count(n) > 1}
        if dup:
            raise UserError(f"element {e.name!r} repeats property {sorted(dup)[0]!r}", where=where)
    return PlyHeader(path, stop + 1, tuple(elements), tuple(comments))


def _element(d: dict) -> PlyElement:
    return PlyElement(d["name"], d["count"], tuple(d["props"]), tuple(d["lists"]))


# -- raw body ----------------------------------------------------------------------------
def read_vertex_table(path: Path) -> tuple[PlyHeader, np.ndarray]:
    """The header and the ``vertex`` rows as one structured array (one ``np.fromfile``)."""
    header = read_header(path)
    where = str(path)
    offset = header.header_bytes
    vertex = None
    for e in header.elements:
        if e.name == "vertex":
            vertex = e
            break
        if e.has_lists:
            # Rows of variable length before the vertices: we cannot seek past them cheaply.
            raise UserError(
                f"element {e.name!r} with list properties comes before 'vertex' (not a 3DGS PLY)",
                where=where,
            )
        offset += e.count * e.dtype.itemsize
    if vertex is None:
        raise UserError("no 'vertex' element in the PLY header (not a 3DGS PLY)", where=where)
    if vertex.has_lists:
        raise UserError(
            f"vertex property {vertex.lists[0]!r} is a list; 3DGS PLYs hold scalar properties only",
            where=where,
        )
    dtype = vertex.dtype
    need = offset + vertex.count * dtype.itemsize
    size = path.stat().st_size
    if size < need:
        raise UserError(
            f"truncated PLY body: expected {need - header.header_bytes} bytes after the header "
            f"for {vertex.count} vertices, found {size - header.header_bytes}",
            where=where,
        )
    with open(path, "rb") as f:
        f.seek(offset)
        table = np.fromfile(f, dtype=dtype, count=vertex.count)
    if table.shape[0] != vertex.count:  # the file shrank under us
        raise UserError(
            f"truncated PLY body: expected {vertex.count} vertices, read {table.shape[0]}",
            where=where,
        )
    return header, table


def read_ply_raw(path: str | Path) -> tuple[dict[str, np.ndarray], int]:
    """Every vertex property as stored (no activation, no checks): ``({name: [N]}, N)``.

    The arrays are columns of one structured array read in a single ``np.fromfile``; they are
    strided views, copy them if you need contiguous memory."""
    _, table = read_vertex_table(Path(path))
    return {name: table[name] for name in table.dtype.names or ()}, int(table.shape[0])


def write_ply_raw(path: str | Path, props: Mapping[str, np.ndarray]) -> None:
    """Write ``{name: [N]}`` as one binary little-endian ``vertex`` element, in the order given
    (the inverse of :func:`read_ply_raw`: a raw read-then-write copies a file's vertex data
    bit for bit)."""
    if not props:
        raise ValueError("write_ply_raw: no properties to write")
    cols = {k: np.asarray(v) for k, v in props.items()}
    n = next(iter(cols.values())).shape[0]
    fields = []
    for k, v in cols.items():
        if v.shape != (n,):
            raise ValueError(f"write_ply_raw: property {k!r} has shape {v.shape}, expected ({n},)")
        dt = v.dtype.newbyteorder("<") if v.dtype.byteorder == ">" else v.dtype
        if dt not in NP_TO_PLY:
            raise ValueError(f"write_ply_raw: property {k!r} has unsupported dtype {v.dtype}")
        fields.append((k, dt))
    table = np.empty(n, dtype=fields)
    for k, v in cols.items():
        table[k] = v
    write_table(Path(path), table)


def write_table(path: Path, table: np.ndarray) -> None:
    lines = ["ply", "format binary_little_endian 1.0", f"element vertex {table.shape[0]}"]
    for name in table.dtype.names or ():
        lines.append(f"property {NP_TO_PLY[table.dtype[name]]} {name}")
    lines.append("end_header")
    with open(path, "wb") as f:
        f.write(("\n".join(lines) + "\n").encode("ascii"))
        table.tofile(f)


def ply_type(dt: np.dtype) -> str:
    return NP_TO_PLY.get(dt.newbyteorder("<") if dt.byteorder == ">" else dt, str(dt))
