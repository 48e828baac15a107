"""Standard 3DGS PLY files: fast reading and writing.

The layout is that of the original 3DGS code (graphdeco-inria/gaussian-splatting,
``scene/gaussian_model.py``, ``save_ply``/``load_ply``): one ``vertex`` element in
``binary_little_endian`` with the float properties

- ``x y z``            the means;
- ``nx ny nz``          normals (always zero in 3DGS; ignored on load, written as zeros);
- ``f_dc_0..2``         the DC SH coefficient per channel;
- ``f_rest_0..M-1``     the higher SH coefficients, **channel-major**: 3DGS stores its
  ``[N, K-1, 3]`` tensor transposed to ``[N, 3, K-1]`` and flattened, so all R coefficients come
  first, then G, then B. ``M = 3(K-1)`` is 0, 9, 24 or 45 (SH degree 0..3);
- ``opacity``           the logit of the opacity;
- ``scale_0..2``        the log of the scales;
- ``rot_0..3``          the rotation quaternion, w x y z, *unnormalised* (3DGS normalises it
  when it builds the covariance; so do we, on load).

Other properties are kept aside (``PlyFile.extra``) and otherwise ignored, e.g. the all-zero
``transform`` of the PlayCanvas export or Gaussian Grouping's ``obj_dc_0..15`` identity
features (see :mod:`vegasim.scene.labels`). An integer or float ``object_id`` property is read
as the object id of each Gaussian.

Activations: :func:`read_ply` applies ``sigmoid`` to the opacity, ``exp`` to the scales and
normalises the quaternion, so a :class:`~vegasim.gaussians.Gaussians` holds activated values.
:func:`write_ply` stores ``logit``/``log`` of those activated values (computed in float64 and
rounded to float32). Means, SH, quaternions and object ids therefore survive write-then-read
bit for bit (a quaternion already unit to float32 precision is not normalised again);
opacities and scales survive to float32 rounding (relative error below 3e-7, usually exact).
Opacities of exactly 0 or 1 are clipped to ``[1e-12, 1 - 2^-24]`` so that their logit is
finite, and scales of 0 to 1e-30. For a bit-exact copy of a file use
:func:`~vegasim.scene.ply_format.read_ply_raw` and
:func:`~vegasim.scene.ply_format.write_ply_raw`, which move the stored (un-activated) values untouched.

Checks on read (:func:`read_ply_file`), each a one-line :class:`UserError` naming the file,
the property and the row: every float finite; means within
:data:`~vegasim.limits.MAX_COORD_M`; log-scales within
[:data:`~vegasim.limits.LOG_SCALE_MIN`, :data:`~vegasim.limits.LOG_SCALE_MAX`] (a trained
Gaussian is far inside; beyond it the renderer's projected covariances overflow float32); SH
coefficients within ±:data:`~vegasim.limits.MAX_SH`; no all-zero rotation.

Speed: the header is parsed (:mod:`.ply_format`) and the body is read with a single ``np.fromfile`` into a
structured dtype; one numba pass over its rows (:mod:`vegasim.scene._ply_kernels`) then
makes every check above and writes the activated columns, so a row is read once whatever the
number of checks, and only a file that fails is examined again (in numpy) to name the first
bad property and row. 250K Gaussians load in about 3 times the raw read
(docs/benchmarks/ply.md). ``plyfile`` is not used (without its memory map it takes seconds).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import limits as L
from ..errors import UserError
from ..gaussians import Gaussians
from .ply_format import NP_TO_PLY, ply_type, read_vertex_table, write_table

REQUIRED = (
    "x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
    "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3",
)  # fmt: skip
F_REST_COUNTS = {0: 0, 9: 1, 24: 2, 45: 3}  # number of f_rest properties -> SH degree
_STANDARD_RE = re.compile(r"^(x|y|z|nx|ny|nz|opacity|f_dc_\d+|f_rest_\d+|scale_\d+|rot_\d+)$")


@dataclass(frozen=True, eq=False)
class PlyFile:
    """What :func:`read_ply_file` found in a 3DGS PLY.

    ``has_object_ids`` is False when the file has no ``object_id`` property (then
    ``gaussians.object_ids`` is all zeros and the caller should label the Gaussians some
    other way). ``extra`` holds the vertex properties that are not part of the 3DGS layout
    (``transform``, ``obj_dc_*``, ...), each [N], as stored."""

    path: Path
    gaussians: Gaussians
    has_object_ids: bool
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.gaussians.n


# -- 3DGS --------------------------------------------------------------------------------
def read_ply_file(path: str | Path) -> PlyFile:
    """Read a 3DGS PLY (see the module docstring); bad input is a one-line :class:`UserError`
    naming the file and what is wrong."""
    path = Path(path)
    where = str(path)
    _, table = read_vertex_table(path)
    n = int(table.shape[0])
    dtypes = {name: table.dtype[name] for name in table.dtype.names or ()}

    missing = [p for p in REQUIRED if p not in dtypes]
    if missing:
        raise UserError(
            f"missing required vertex property {missing[0]!r}"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
            + " of the 3DGS layout",
            where=where,
        )
    rest_names = sorted(
        (p for p in dtypes if p.startswith("f_rest_")), key=lambda s: _suffix(s, where)
    )
    if len(rest_names) not in F_REST_COUNTS:
        raise UserError(
            f"{len(rest_names)} f_rest_* properties; expected 0, 9, 24 or 45 (SH degree 0..3)",
            where=where,
        )
    if [_suffix(s, where) for s in rest_names] != list(range(len(rest_names))):
        raise UserError("f_rest_* properties are not numbered 0..M-1", where=where)
    float_names = list(REQUIRED) + rest_names
    for p in float_names:
        if dtypes[p].kind != "f":
            raise UserError(
                f"vertex property {p!r} is {ply_type(dtypes[p])}; expected float", where=where
            )

    # The float columns as one float32 matrix [N, W] (a view of the table in the 3DGS layout),
    # checked and decoded in one pass; a bad row is then named by the exact checks.
    block, col = _float_block(table, float_names)
    k1 = len(rest_names) // 3
    means = np.empty((n, 3), np.float32)
    quats = np.empty((n, 4), np.float32)
    scales = np.empty((n, 3), np.float32)
    opac = np.empty(n, np.float32)
    sh = np.empty((n, 1 + k1, 3), np.float32)
    if n:
        from ._ply_kernels import decode_rows  # numba: loaded on the first read only

        c_sh = np.array(
            [
                [col[f"f_dc_{c}"]] + [col[rest_names[c * k1 + j]] for j in range(k1)]
                for c in range(3)
            ],
            np.int64,
        )
        bad = decode_rows(
            block,
            _cols(col, ["x", "y", "z"]),
            c_sh,
            col["opacity"],
            _cols(col, ["scale_0", "scale_1", "scale_2"]),
            _cols(col, ["rot_0", "rot_1", "rot_2", "rot_3"]),
            _BOUNDS,
            means,
            quats,
            scales,
            opac,
            sh,
        )
        if bad:
            _raise_first_error(block, col, float_names, rest_names, where)

    has_ids = "object_id" in dtypes
    if has_ids:
        ids = _object_ids(table["object_id"], where)
    else:
        ids = np.zeros(n, np.int32)
    consumed = set(float_names) | {"object_id"}
    extra = {k: table[k].copy() for k in dtypes if k not in consumed and not _STANDARD_RE.match(k)}
    # decode_rows checked everything Gaussians' constructor would (finite values, unit
    # quaternions; exp and the sigmoid give scales >= 0 and opacities in [0, 1]).
    g = Gaussians._prechecked(means, quats, scales, opac, sh, ids)
    return PlyFile(path, g, has_ids, extra)


def read_ply(path: str | Path) -> Gaussians:
    """The Gaussians of a 3DGS PLY (activated; object ids all zero when the file has none:
    use :func:`read_ply_file` to know whether it had any)."""
    return read_ply_file(path).gaussians


def write_ply(
    path: str | Path,
    gaussians: Gaussians,
    *,
    extra: Mapping[str, np.ndarray] | None = None,
    object_ids: bool = True,
) -> None:
    """Write ``gaussians`` in the standard 3DGS layout (see the module docstring), with an
    ``int object_id`` property unless ``object_ids`` is False, then the ``extra`` properties
    ([N] arrays of any PLY scalar type) in the order given. Other 3DGS tools read the file
    and ignore the additional properties."""
    path = Path(path)
    g = gaussians
    n = g.n
    k1 = g.sh.shape[1] - 1
    extra = dict(extra or {})
    for name, v in extra.items():
        if _STANDARD_RE.match(name) or name == "object_id":
            raise ValueError(f"write_ply: extra property {name!r} clashes with the 3DGS layout")
        if np.shape(v) != (n,):
            raise ValueError(
                f"write_ply: extra property {name!r} has shape {np.shape(v)}, expected ({n},)"
            )
    names = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
    names += [f"f_rest_{i}" for i in range(3 * k1)]
    names += ["opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    fields = [(nm, "<f4") for nm in names]
    if object_ids:
        fields.append(("object_id", "<i4"))
    for name, v in extra.items():
        dt = np.asarray(v).dtype
        dt = dt.newbyteorder("<") if dt.byteorder == ">" else dt
        if dt not in NP_TO_PLY:
            raise ValueError(f"write_ply: extra property {name!r} has unsupported dtype {dt}")
        fields.append((name, dt.str))

    # Fill the float part as one [N, P] matrix (fast), then copy it into the table.
    mat = np.zeros((n, len(names)), np.float32)
    mat[:, 0:3] = g.means
    mat[:, 6:9] = g.sh[:, 0]
    c = 9
    mat[:, c : c + 3 * k1] = g.sh[:, 1:].transpose(0, 2, 1).reshape(n, 3 * k1)
    c += 3 * k1
    p = np.clip(g.opacities.astype(np.float64), 1e-12, 1.0 - 2.0**-24)
    mat[:, c] = np.log(p) - np.log1p(-p)
    mat[:, c + 1 : c + 4] = np.log(np.maximum(g.scales.astype(np.float64), 1e-30))
    mat[:, c + 4 : c + 8] = g.quats
    if len(fields) == len(names):
        table = mat.view(np.dtype(fields)).reshape(n)
    else:
        table = np.empty(n, dtype=fields)
        table_f = table.view(np.uint8).reshape(n, table.dtype.itemsize)[:, : 4 * len(names)]
        table_f[:] = mat.view(np.uint8).reshape(n, 4 * len(names))
        if object_ids:
            table["object_id"] = g.object_ids
        for name, v in extra.items():
            table[name] = v
    write_table(path, table)


# -- helpers -----------------------------------------------------------------------------
_F32_MAX = float(np.finfo(np.float32).max)
# Per row of decode_rows' checks, [lo, hi] as float32 (numpy compares a float32 column with a
# Python bound in float32, and so did the checks these replace): means, log-scales, SH, then
# opacity and rotation, which need only be finite.
_BOUNDS = np.array(
    [[-L.MAX_COORD_M, L.MAX_COORD_M], [L.LOG_SCALE_MIN, L.LOG_SCALE_MAX], [-L.MAX_SH, L.MAX_SH],
     [-_F32_MAX, _F32_MAX], [-_F32_MAX, _F32_MAX]],
    np.float32,
)  # fmt: skip


def _cols(col: Mapping[str, int], names: list[str]) -> np.ndarray:
    return np.array([col[k] for k in names], np.int64)


def _raise_first_error(
    block: np.ndarray,
    col: Mapping[str, int],
    float_names: list[str],
    rest_names: list[str],
    where: str,
) -> None:
    """The one-line error for a table that failed ``decode_rows``' checks, in their order of
    precedence: a NaN/inf value, a position, a log-scale, an SH coefficient out of range,
    then a zero rotation; each names the property and the first row."""
    if not np.isfinite(block[:, [col[p] for p in float_names]]).all():
        colbad = [p for p in float_names if not np.isfinite(block[:, col[p]]).all()]
        rows = [int(np.argmax(~np.isfinite(block[:, col[p]]))) for p in colbad]
        row = min(rows)
        p = colbad[rows.index(row)]
        raise UserError(
            f"vertex property {p!r} is {block[row, col[p]]} at row {row} (NaN/inf values)",
            where=where,
        )
    _check_range(
        block,
        col,
        ["x", "y", "z"],
        -L.MAX_COORD_M,
        L.MAX_COORD_M,
        f"a position beyond ±{L.MAX_COORD_M:g} m",
        where,
    )
    _check_range(
        block,
        col,
        ["scale_0", "scale_1", "scale_2"],
        L.LOG_SCALE_MIN,
        L.LOG_SCALE_MAX,
        f"a log-scale outside {L.LOG_SCALE_MIN:g}..{L.LOG_SCALE_MAX:.1f} "
        f"(scales of e^{L.LOG_SCALE_MIN:g}..{math.exp(L.LOG_SCALE_MAX):g} m)",
        where,
    )
    _check_range(
        block,
        col,
        ["f_dc_0", "f_dc_1", "f_dc_2"] + rest_names,
        -L.MAX_SH,
        L.MAX_SH,
        f"an SH coefficient beyond ±{L.MAX_SH:g}",
        where,
    )
    rot = block[:, [col[k] for k in ("rot_0", "rot_1", "rot_2", "rot_3")]].astype(np.float64)
    qn = np.sqrt((rot * rot).sum(axis=1))
    if (qn == 0).any():
        row = int(np.argmax(qn == 0))
        raise UserError(f"zero rotation quaternion (rot_0..3) at row {row}", where=where)
    raise UserError("vertex values out of range", where=where)  # not reached: a check above fails


def _float_block(table: np.ndarray, names: list[str]) -> tuple[np.ndarray, dict[str, int]]:
    """The columns ``names`` of a structured array as a float32 matrix [N, W] and the column
    of each name in it. When every wanted column is an aligned float32 (the 3DGS case) it is a
    view of the table's rows (columns we do not want may read as garbage floats; they are
    never used); otherwise a gathered copy."""
    n = table.shape[0]
    dt = table.dtype
    fields = dt.fields
    assert fields is not None, "a structured array"
    offsets = {k: fields[k][1] for k in names}
    if dt.itemsize % 4 == 0 and all(
        dt[k] == np.dtype("<f4") and o % 4 == 0 for k, o in offsets.items()
    ):
        full = table.view(np.float32).reshape(n, dt.itemsize // 4)
        return full, {k: o // 4 for k, o in offsets.items()}
    out = np.empty((n, len(names)), np.float32)
    for j, k in enumerate(names):
        out[:, j] = table[k]
    return out, {k: j for j, k in enumerate(names)}


def _check_range(
    block: np.ndarray,
    col: Mapping[str, int],
    names: list[str],
    lo: float,
    hi: float,
    what: str,
    where: str,
) -> None:
    """Every value of the columns ``names`` within [lo, hi]; else a UserError naming the first
    offending property and row."""
    if not block.shape[0] or not names:
        return
    idx = [col[k] for k in names]
    sub = block[:, idx]
    bad = (sub < lo) | (sub > hi)
    if not bad.any():
        return
    rows = np.where(bad.any(axis=0), np.argmax(bad, axis=0), block.shape[0])
    j = int(np.argmin(rows))
    row = int(rows[j])
    raise UserError(
        f"vertex property {names[j]!r} is {float(sub[row, j]):g} at row {row}: {what}", where=where
    )


def _object_ids(col: np.ndarray, where: str) -> np.ndarray:
    """An ``object_id`` column (integer or integral float) as int32."""
    if col.dtype.kind == "f":
        if col.size and not np.isfinite(col).all():
            row = int(np.argmax(~np.isfinite(col)))
            raise UserError(f"vertex property 'object_id' is {col[row]} at row {row}", where=where)
        r = np.rint(col)
        if col.size and (r != col).any():
            row = int(np.argmax(r != col))
            raise UserError(
                f"vertex property 'object_id' is {col[row]} at row {row}; expected whole numbers",
                where=where,
            )
        col = r
    if col.size and (col.min() < np.iinfo(np.int32).min or col.max() > np.iinfo(np.int32).max):
        raise UserError("vertex property 'object_id' does not fit in int32", where=where)
    return col.astype(np.int32)


def _suffix(name: str, where: str) -> int:
    tail = name.rsplit("_", 1)[-1]
    if not tail.isdigit():
        raise UserError(f"vertex property {name!r} does not end in a number", where=where)
    return int(tail)
