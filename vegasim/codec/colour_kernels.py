"""numba kernels of the colour codec: hash-grid lookup (forward and gradient) and the SH
direction encoding.

They follow :mod:`vegasim.codec.hashgrid` exactly (same float32 normalisation, same cell
rule, same dense index and spatial hash); the torch functions there are their reference and
the tests compare the two. numba has no fp16 arithmetic, so tables come in as float32: the
decoder converts a GOV's big table once and keeps it (see docs/codec-colour.md).

Level metadata arrays (from :meth:`GridSpec.level_arrays`): ``res`` int64 [L], ``dense`` bool
[L], ``offset`` int64 [L]; ``mask`` is ``T - 1``.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit, prange

P1 = np.int64(2654435761)
P2 = np.int64(805459861)


@njit(cache=True, inline="always")
def _hash8(ix, iy, iz):
    """The spatial hash before ``mod T`` of the 8 corners of cell (ix, iy, iz), in corner order
    c = bx + 2·by + 4·bz. Tables of different (power-of-two) sizes share it: only the mask
    differs, so a big and a tiny grid at the same resolution hash each corner once."""
    y0 = iy * P1
    y1 = y0 + P1
    z0 = iz * P2
    z1 = z0 + P2
    x1 = ix + 1
    return (
        ix ^ y0 ^ z0, x1 ^ y0 ^ z0, ix ^ y1 ^ z0, x1 ^ y1 ^ z0,
        ix ^ y0 ^ z1, x1 ^ y0 ^ z1, ix ^ y1 ^ z1, x1 ^ y1 ^ z1,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _masked8(h, offset, mask):
    """Rows of hashed corners: ``offset + (h mod T)``."""
    return (
        offset + (h[0] & mask), offset + (h[1] & mask), offset + (h[2] & mask),
        offset + (h[3] & mask), offset + (h[4] & mask), offset + (h[5] & mask),
        offset + (h[6] & mask), offset + (h[7] & mask),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _dense8(ix, iy, iz, r, offset):
    """Rows of the 8 corners at a dense level: ``offset + x + y(r+1) + z(r+1)^2``."""
    s1 = r + 1
    s2 = s1 * s1
    x0 = offset + ix
    x1 = x0 + 1
    y0 = iy * s1
    y1 = y0 + s1
    z0 = iz * s2
    z1 = z0 + s2
    return (
        x0 + y0 + z0, x1 + y0 + z0, x0 + y1 + z0, x1 + y1 + z0,
        x0 + y0 + z1, x1 + y0 + z1, x0 + y1 + z1, x1 + y1 + z1,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _rows8(ix, iy, iz, r, dense, offset, mask):
    """Table rows of the 8 corners of cell (ix, iy, iz) at a level of resolution r."""
    if dense:
        return _dense8(ix, iy, iz, r, offset)
    return _masked8(_hash8(ix, iy, iz), offset, mask)


@njit(cache=True, inline="always")
def _weights8(fx, fy, fz):
    """Trilinear weights of the 8 corners (same order as :func:`_rows8`), each
    ``(wz · wy) · wx`` as the torch reference multiplies them."""
    one = np.float32(1.0)
    gx0, gy0, gz0 = one - fx, one - fy, one - fz
    a, b, c, d = gz0 * gy0, gz0 * fy, fz * gy0, fz * fy
    return (a * gx0, a * fx, b * gx0, b * fx, c * gx0, c * fx, d * gx0, d * fx)


@njit(cache=True, inline="always")
def _axis(x, r):
    """Cell index and fraction of coordinate x in [0, 1] at resolution r (float32 math)."""
    p = x * np.float32(r)
    i = np.int64(np.floor(p))
    if i > r - 1:
        i = r - 1
    return i, p - np.float32(i)


@njit(cache=True, inline="always")
def _unit(v, lo, ext):
    x = (v - lo) / ext
    if x < 0:
        x = np.float32(0.0)
    elif x > 1:
        x = np.float32(1.0)
    return x


@njit(cache=True, inline="always")
def _gather(t, rr, w, f):
    """Sum over the 8 corners of weight x table[row, f]."""
    return (
        w[0] * t[rr[0], f]
        + w[1] * t[rr[1], f]
        + w[2] * t[rr[2], f]
        + w[3] * t[rr[3], f]
        + w[4] * t[rr[4], f]
        + w[5] * t[rr[5], f]
        + w[6] * t[rr[6], f]
        + w[7] * t[rr[7], f]
    )


@njit(cache=True, parallel=True)
def embed(
    pos,  # [M, 3] float32 world positions
    lo,  # [3] float32 box min
    ext,  # [3] float32 box extent (hi - lo)
    res,  # [L] int64
    dense_a,  # [L] bool
    offset_a,  # [L] int64
    mask_a,  # int64, T_a - 1
    table_a,  # [P_a, F] float32
    dense_b,  # [L] bool   (second grid: the tiny table)
    offset_b,  # [L] int64
    mask_b,  # int64
    table_b,  # [P_b, F] float32
    use_b,  # bool: add the second grid's embedding
    out,  # [M, L*F] float32, written
):
    """Embedding of every point: grid a, plus grid b when ``use_b`` (same resolutions, so the
    corners and weights are computed once for both)."""
    n = pos.shape[0]
    nl = res.shape[0]
    nf = table_a.shape[1]
    for i in prange(n):
        x = _unit(pos[i, 0], lo[0], ext[0])
        y = _unit(pos[i, 1], lo[1], ext[1])
        z = _unit(pos[i, 2], lo[2], ext[2])
        for lvl in range(nl):
            r = res[lvl]
            ix, fx = _axis(x, r)
            iy, fy = _axis(y, r)
            iz, fz = _axis(z, r)
            w = _weights8(fx, fy, fz)
            if use_b and not (dense_a[lvl] and dense_b[lvl]):
                h = _hash8(ix, iy, iz)
                if dense_a[lvl]:
                    ra = _dense8(ix, iy, iz, r, offset_a[lvl])
                else:
                    ra = _masked8(h, offset_a[lvl], mask_a)
                if dense_b[lvl]:
                    rb = _dense8(ix, iy, iz, r, offset_b[lvl])
                else:
                    rb = _masked8(h, offset_b[lvl], mask_b)
                for f in range(nf):
                    out[i, lvl * nf + f] = _gather(table_a, ra, w, f) + _gather(table_b, rb, w, f)
            elif use_b:
                ra = _dense8(ix, iy, iz, r, offset_a[lvl])
                rb = _dense8(ix, iy, iz, r, offset_b[lvl])
                for f in range(nf):
                    out[i, lvl * nf + f] = _gather(table_a, ra, w, f) + _gather(table_b, rb, w, f)
            else:
                ra = _rows8(ix, iy, iz, r, dense_a[lvl], offset_a[lvl], mask_a)
                for f in range(nf):
                    out[i, lvl * nf + f] = _gather(table_a, ra, w, f)


@njit(cache=True, parallel=True)
def embed_unit(
    x01,  # [B, 3] float32 in [0, 1]
    res,  # [L] int64
    dense,  # [L] bool
    offset,  # [L] int64
    mask,  # int64
    table,  # [P, F] float32
    out,  # [B, L*F] float32, written
):
    """Embedding of normalised points from one grid (the training forward)."""
    n = x01.shape[0]
    nl = res.shape[0]
    nf = table.shape[1]
    for i in prange(n):
        for lvl in range(nl):
            r = res[lvl]
            ix, fx = _axis(x01[i, 0], r)
            iy, fy = _axis(x01[i, 1], r)
            iz, fz = _axis(x01[i, 2], r)
            w = _weights8(fx, fy, fz)
            rr = _rows8(ix, iy, iz, r, dense[lvl], offset[lvl], mask)
            for f in range(nf):
                out[i, lvl * nf + f] = _gather(table, rr, w, f)


@njit(cache=True, parallel=True)
def embed_grad(
    x01,  # [B, 3] float32 in [0, 1]
    res,  # [L] int64
    dense,  # [L] bool
    offset,  # [L] int64
    mask,  # int64
    grad,  # [B, L*F] float32, d loss / d embedding
    out,  # [P, F] float32, accumulated into
):
    """Gradient of the embedding with respect to the table (the training backward).
    Parallel over levels, whose table rows are disjoint, and serial over points within a
    level: no atomics, and the same sum order every run (deterministic)."""
    n = x01.shape[0]
    nl = res.shape[0]
    nf = out.shape[1]
    for lvl in prange(nl):
        r = res[lvl]
        for i in range(n):
            ix, fx = _axis(x01[i, 0], r)
            iy, fy = _axis(x01[i, 1], r)
            iz, fz = _axis(x01[i, 2], r)
            w = _weights8(fx, fy, fz)
            rr = _rows8(ix, iy, iz, r, dense[lvl], offset[lvl], mask)
            for f in range(nf):
                g = grad[i, lvl * nf + f]
                out[rr[0], f] += w[0] * g
                out[rr[1], f] += w[1] * g
                out[rr[2], f] += w[2] * g
                out[rr[3], f] += w[3] * g
                out[rr[4], f] += w[4] * g
                out[rr[5], f] += w[5] * g
                out[rr[6], f] += w[6] * g
                out[rr[7], f] += w[7] * g


@njit(cache=True, parallel=True)
def sh_basis(dirs, out):  # dirs [M, 3] float32 unit; out [M, 16] float32, written
    """Degree-3 SH basis of 3DGS's eval_sh (same constants and order as
    :func:`vegasim.codec.mlp.sh_basis_numpy`)."""
    c0 = np.float32(0.28209479177387814)
    c1 = np.float32(0.4886025119029199)
    for i in prange(dirs.shape[0]):
        x, y, z = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        xx, yy, zz = x * x, y * y, z * z
        out[i, 0] = c0
        out[i, 1] = -c1 * y
        out[i, 2] = c1 * z
        out[i, 3] = -c1 * x
        out[i, 4] = np.float32(1.0925484305920792) * x * y
        out[i, 5] = np.float32(-1.0925484305920792) * y * z
        out[i, 6] = np.float32(0.31539156525252005) * (2 * zz - xx - yy)
        out[i, 7] = np.float32(-1.0925484305920792) * x * z
        out[i, 8] = np.float32(0.5462742152960396) * (xx - yy)
        out[i, 9] = np.float32(-0.5900435899266435) * y * (3 * xx - yy)
        out[i, 10] = np.float32(2.890611442640554) * x * y * z
        out[i, 11] = np.float32(-0.4570457994644658) * y * (4 * zz - xx - yy)
        out[i, 12] = np.float32(0.3731763325901154) * z * (2 * zz - 3 * xx - 3 * yy)
        out[i, 13] = np.float32(-0.4570457994644658) * x * (4 * zz - xx - yy)
        out[i, 14] = np.float32(1.445305721320277) * z * (xx - yy)
        out[i, 15] = np.float32(-0.5900435899266435) * x * (xx - 3 * yy)
