"""numba kernel of the 3DGS PLY reader (:func:`vegasim.scene.ply.read_ply_file`).

numpy needs a pass over the file's rows for every check and every output (finite values, three
range checks, the column copies, the SH transpose, two float64 activations), each reading the
62 MB of a 250K-Gaussian file again; here the rows are checked and decoded in one visit, in
blocks small enough to stay in cache. Only whether a row is bad is decided here: the reader
then names the first bad property and row with its own (exact) checks, so the messages stay
in one place.

The activations are those of the numpy reader, computed in float64 and rounded to float32:
the sigmoid as ``1 / (1 + e^-x)``, ``exp`` of the log-scales, the quaternion norm summed in
the same order. ``exp`` is :func:`_exp`, branch-free arithmetic so that its loop runs as
vector code (libm's ``exp`` is a call per value); it is within 2 float64 ulps of the exact
value, so its float32 rounding is libm's except where the exact value lies within ~1e-16 of
a float32 rounding boundary.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit, prange

_QUAT_UNIT_TOL = 2.0**-22  # a quaternion this close to unit is kept as stored
_BLOCK = 256  # rows per block: 64 KB of a 3DGS table, cache-resident between the loops

_MAGIC = 6755399441055744.0  # 1.5 * 2^52: adding it rounds a float64 of |x| < 2^31 to an integer
_MAGIC_BITS = np.float64(_MAGIC).view(np.int64)
_LOG2E = 1.4426950408889634
_LN2_HI = 0.6931471803691238  # ln 2 with its last 20 bits zero: k * _LN2_HI is exact
_LN2_LO = 1.9082149292705877e-10
# 1/j! for j = 12..0: Taylor series of exp on |r| <= ln2/2 (truncation error below 2e-16).
_TAYLOR = tuple(1.0 / math.factorial(j) for j in range(12, -1, -1))
_T12, _T11, _T10, _T9, _T8, _T7, _T6, _T5, _T4, _T3, _T2, _T1, _T0 = _TAYLOR


@njit(inline="always")
def _exp(x):
    """e^x in float64: e^r 2^k with k = round(x / ln 2) (its exponent bits built directly) and
    r = x - k ln 2 by Cody and Waite's two-part ln 2. x is clamped to [-708, 709], where
    2^k stays a normal number: below, the value returned (3e-308) stands for anything smaller,
    which only the sigmoid sees (1 / (1 + e^-x) of such x is 1)."""
    x = min(709.0, max(-708.0, x))
    t = x * _LOG2E + _MAGIC
    kf = t - _MAGIC
    r = (x - kf * _LN2_HI) - kf * _LN2_LO
    p = _T12 * r + _T11
    p = p * r + _T10
    p = p * r + _T9
    p = p * r + _T8
    p = p * r + _T7
    p = p * r + _T6
    p = p * r + _T5
    p = p * r + _T4
    p = p * r + _T3
    p = p * r + _T2
    p = p * r + _T1
    p = p * r + _T0
    s = np.int64((np.float64(t).view(np.int64) - _MAGIC_BITS + 1023) << 52).view(np.float64)
    return p * s


@njit(parallel=True)
def decode_rows(
    block,
    c_mean,
    c_sh,
    c_op,
    c_scale,
    c_rot,
    bounds,  # [N, W] f32, column indices, [5, 2] f32
    means,
    quats,
    scales,
    opac,
    sh,  # out: [N,3] [N,4] [N,3] [N] [N,K,3] float32
):
    """Decode every row of ``block`` (the float words of the vertex table; ``c_sh[c, k]`` the
    column of SH coefficient k of channel c) into the activated arrays, and count the rows
    that fail a check: a value that is not finite, or outside its ``bounds`` row (means,
    log-scales, SH, then opacity and rotation with the float32 range, i.e. finite), or a
    zero rotation. Returns that count."""
    n = block.shape[0]
    k = c_sh.shape[1]
    # The 3DGS layout stores f_dc_0..2 and f_rest_0..M-1 each in a run of columns: then the
    # SH checks run over contiguous words (vector code) and the copy needs no index table.
    dc0 = c_sh[0, 0]
    r0 = c_sh[0, 1] if k > 1 else 0
    runs = True
    for c in range(3):
        runs &= c_sh[c, 0] == dc0 + c
        for j in range(1, k):
            runs &= c_sh[c, j] == r0 + c * (k - 1) + j - 1
    lo_sh = bounds[2, 0]
    hi_sh = bounds[2, 1]
    bad = 0
    for b in prange((n + _BLOCK - 1) // _BLOCK):
        lo_i = b * _BLOCK
        hi_i = min(n, lo_i + _BLOCK)
        nbad = 0
        arg = np.empty(4 * _BLOCK, np.float64)  # the exponents of this block, then their exps
        for i in range(lo_i, hi_i):
            ok = True
            for j in range(3):
                v = block[i, c_mean[j]]
                ok &= (v >= bounds[0, 0]) & (v <= bounds[0, 1])
                means[i, j] = v
            q = 4 * (i - lo_i)
            for j in range(3):
                v = block[i, c_scale[j]]
                ok &= (v >= bounds[1, 0]) & (v <= bounds[1, 1])
                arg[q + j] = v
            v = block[i, c_op]
            ok &= (v >= bounds[3, 0]) & (v <= bounds[3, 1])
            arg[q + 3] = -np.float64(v)
            if runs:
                row = block[i]
                for j in range(3):
                    v = row[dc0 + j]
                    ok &= (v >= lo_sh) & (v <= hi_sh)
                    sh[i, 0, j] = v
                rest = row[r0 : r0 + 3 * (k - 1)]
                for j in range(3 * (k - 1)):
                    v = rest[j]
                    ok &= (v >= lo_sh) & (v <= hi_sh)
                for c in range(3):
                    for j in range(k - 1):
                        sh[i, j + 1, c] = rest[c * (k - 1) + j]
            else:
                for j in range(k):
                    for c in range(3):
                        v = block[i, c_sh[c, j]]
                        ok &= (v >= lo_sh) & (v <= hi_sh)
                        sh[i, j, c] = v
            q0 = block[i, c_rot[0]]
            q1 = block[i, c_rot[1]]
            q2 = block[i, c_rot[2]]
            q3 = block[i, c_rot[3]]
            lo = bounds[4, 0]
            hi = bounds[4, 1]
            ok &= (q0 >= lo) & (q0 <= hi) & (q1 >= lo) & (q1 <= hi)
            ok &= (q2 >= lo) & (q2 <= hi) & (q3 >= lo) & (q3 <= hi)
            w, x, y, z = np.float64(q0), np.float64(q1), np.float64(q2), np.float64(q3)
            qn = math.sqrt(w * w + x * x + y * y + z * z)
            ok &= qn != 0.0
            if abs(qn - 1.0) <= _QUAT_UNIT_TOL:
                quats[i, 0], quats[i, 1], quats[i, 2], quats[i, 3] = q0, q1, q2, q3
            else:
                quats[i, 0] = np.float32(w / qn)
                quats[i, 1] = np.float32(x / qn)
                quats[i, 2] = np.float32(y / qn)
                quats[i, 3] = np.float32(z / qn)
            nbad += 0 if ok else 1
        m = 4 * (hi_i - lo_i)
        for q in range(m):  # straight-line code over a contiguous buffer: vectorised
            arg[q] = _exp(arg[q])
        for i in range(lo_i, hi_i):
            q = 4 * (i - lo_i)
            scales[i, 0] = np.float32(arg[q])
            scales[i, 1] = np.float32(arg[q + 1])
            scales[i, 2] = np.float32(arg[q + 2])
            opac[i] = np.float32(1.0 / (1.0 + arg[q + 3]))
        bad += nbad
    return bad
