"""numba kernels of the fast CPU rasterizer (see :mod:`vegasim.render.fast`).

Geometry (projection, covariance, conic, tile rectangle, colour) is computed per Gaussian in
float64, as the float64 oracle computes it, so that the drawing decisions and tile
rectangles are the oracle's; the pixels are blended in float32, in loops written so that
LLVM vectorises them for whatever vector width the CPU has (8 pixels per AVX2 register,
16 per AVX-512 one) without reassociating anything, so that every target gives the same
bits (tests/test_host_independence.py). Preprocessing is parallel over Gaussians, binning
over chunks of the depth-sorted sequence; the blend, parallel over tiles, is
:mod:`._blend_kernels`.

Per splat the preprocessing packs one 64-byte record (the ``R_*`` words) that the blend
reads once per tile; the exponent is written with its square completed in x (``R_A2``,
``R_SH``, ``R_IC2``), a sum of two terms <= 0 that float32 evaluates without
cancellation, and the ``alpha >= 1/255`` test is made on it against ``ln(o / ALPHA_MIN)``.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit, prange
from .common import (
    ALPHA_MIN,
    COV2D_BLUR,
    FOV_CLAMP,
    LAMBDA_FLOOR,
    NEAR_Z,
    SCALE_PX_MAX,
    SH_C0,
    SH_C1,
    SH_C2,
    SH_C3,
    TILE,
    CameraConsts,
)

# The per-splat record: 16 float32 words, one 64-byte cache line. Words 0-3 hold the 2D mean
# in float64 (the ``rec64`` view's slots 0 and 1: pixel coordinates need more than float32's
# 24 bits for the blend's precision), word 15 the object id (the ``rec_i32`` view).
R_MX, R_MY = 0, 1  # float64 slots
R_EX, R_EY = 4, 5  # half-extents of the alpha >= 1/255 box, pixels
R_A2 = 6  # A / 2: A = conic[0, 0] (the exponent's x curvature)
R_SH = 7  # cov_xy / cov_yy: the shear that completes the square in x
R_IC2 = 8  # 1 / (2 cov_yy)
R_LVL = 9  # ln(o / ALPHA_MIN): {alpha >= 1/255} = {power >= -lvl}
R_O, R_R, R_G, R_B, R_Z = 10, 11, 12, 13, 14
R_OBJ = 15  # int32
PACK = 16

# Slack on the exact alpha >= 1/255 test when it is used as a pre-filter (a pixel is only
# skipped when it is certainly below the threshold; the exact test still decides the rest).
_POWER_SLACK = 1e-7
_C2_0, _C2_1, _C2_2, _C2_3, _C2_4 = SH_C2
_C3_0, _C3_1, _C3_2, _C3_3, _C3_4, _C3_5, _C3_6 = SH_C3


@njit(inline="always")
def clamp_int(v, lo, hi):
    """``int(v)`` (truncation towards zero) clamped to ``[lo, hi]``, NaN giving ``lo``. The
    float is clamped *before* it is converted: converting a float beyond the int64 range is
    undefined (x86 gives INT64_MIN), which once turned a huge splat's tile rectangle inside
    out and sent the binning past the end of its arrays."""
    if v >= hi:
        return hi
    if v > lo:
        return int(v)
    return lo


@njit(inline="always")
def _sh_channel(sh, i, c, k, x, y, z):  # sh [N, K, 3]
    """computeColorFromSH for one channel, before +0.5."""
    r = SH_C0 * sh[i, 0, c]
    if k > 1:
        r = r - SH_C1 * y * sh[i, 1, c] + SH_C1 * z * sh[i, 2, c] - SH_C1 * x * sh[i, 3, c]
    if k > 4:
        xx, yy, zz = x * x, y * y, z * z
        xy, yz, xz = x * y, y * z, x * z
        r = (
            r
            + _C2_0 * xy * sh[i, 4, c]
            + _C2_1 * yz * sh[i, 5, c]
            + _C2_2 * (2.0 * zz - xx - yy) * sh[i, 6, c]
            + _C2_3 * xz * sh[i, 7, c]
            + _C2_4 * (xx - yy) * sh[i, 8, c]
        )
        if k > 9:
            r = (
                r
                + _C3_0 * y * (3.0 * xx - yy) * sh[i, 9, c]
                + _C3_1 * xy * z * sh[i, 10, c]
                + _C3_2 * y * (4.0 * zz - xx - yy) * sh[i, 11, c]
                + _C3_3 * z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh[i, 12, c]
                + _C3_4 * x * (4.0 * zz - xx - yy) * sh[i, 13, c]
                + _C3_5 * z * (xx - yy) * sh[i, 14, c]
                + _C3_6 * x * (xx - 3.0 * yy) * sh[i, 15, c]
            )
    return r


def project_rows(
    means: np.ndarray,
    quats: np.ndarray,
    scales: np.ndarray,
    opac: np.ndarray,
    sh: np.ndarray,
    colors: np.ndarray,
    use_colors: bool,
    obj_ids: np.ndarray,
    idx: np.ndarray,
    cam: CameraConsts,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`preprocess` of the Gaussians ``idx`` under ``cam`` into new arrays: the
    records [M, PACK] float32, tile rectangles and binned rectangles [M, 4] int32 and float32
    view depths [M] (the caller sets the kernel's threads)."""
    m = idx.shape[0]
    rec = np.empty((m, PACK), np.float32)
    rect = np.empty((m, 4), np.int32)
    brect = np.empty((m, 4), np.int32)
    depth32 = np.empty(m, np.float32)
    preprocess(
        means,
        quats,
        scales,
        opac,
        sh,
        colors,
        use_colors,
        obj_ids,
        idx,
        cam.world_to_view,
        cam.translation,
        cam.campos,
        cam.fx,
        cam.fy,
        cam.width,
        cam.height,
        cam.tan_fovx,
        cam.tan_fovy,
        rec,
        rec.view(np.float64),
        rec.view(np.int32),
        rect,
        brect,
        depth32,
    )
    return rec, rect, brect, depth32


@njit(parallel=True)
def preprocess(
    means,
    quats,
    scales,
    opac,
    sh,
    colors,
    use_colors,
    obj_ids,
    idx,  # [N,3] [N,4] [N,3] [N] [N,K,3] [N,3] bool [N] [M]
    wv,
    tv,
    campos,
    fx,
    fy,
    width,
    height,
    tanfx,
    tanfy,  # [3,3] [3] [3]
    rec32,
    rec64,
    rec_i32,
    rect,
    brect,
    depth32,  # out: [M,16] f32 (+ views), [M,4] [M,4] i32, [M] f32
):
    """preprocessCUDA for the Gaussians ``idx``; rows that are not drawn get an empty rect.
    ``rect`` is the CUDA rasterizer's tile rectangle (getRect of the 3-sigma radius), the
    drawing decision and the stats' tile pairs; ``brect`` is the part of it whose tiles the
    splat's ``alpha >= 1/255`` box reaches, the tiles it is binned to (the others get alpha
    below 1/255 at every pixel: leaving them out changes no pixel). Linear scales are capped
    at ``cap * tz`` (:func:`vegasim.render.common.scale_cap`, the same expression), so every
    rect lies inside the tile grid whatever the input."""
    m = idx.shape[0]
    gx = (width + TILE - 1) // TILE
    gy = (height + TILE - 1) // TILE
    limx = FOV_CLAMP * tanfx
    limy = FOV_CLAMP * tanfy
    hx = fx * (FOV_CLAMP * tanfx)
    hy = fy * (FOV_CLAMP * tanfy)
    cap = SCALE_PX_MAX / math.sqrt(fx * fx + hx * hx + fy * fy + hy * hy)
    k = sh.shape[1]
    for j in prange(m):
        for q in range(4):
            rect[j, q] = 0
            brect[j, q] = 0
        i = idx[j]
        px, py, pz = np.float64(means[i, 0]), np.float64(means[i, 1]), np.float64(means[i, 2])
        tx = wv[0, 0] * px + wv[0, 1] * py + wv[0, 2] * pz + tv[0]
        ty = wv[1, 0] * px + wv[1, 1] * py + wv[1, 2] * pz + tv[1]
        tz = wv[2, 0] * px + wv[2, 1] * py + wv[2, 2] * pz + tv[2]
        depth32[j] = np.float32(tz)
        if tz <= NEAR_Z:
            continue
        smax = cap * tz
        s0 = min(np.float64(scales[i, 0]), smax)
        s1 = min(np.float64(scales[i, 1]), smax)
        s2 = min(np.float64(scales[i, 2]), smax)
        # EWA: J evaluated at the clamped view position; T = J W.
        cx = min(limx, max(-limx, tx / tz)) * tz
        cy = min(limy, max(-limy, ty / tz)) * tz
        j00 = fx / tz
        j02 = -fx * cx / (tz * tz)
        j11 = fy / tz
        j12 = -fy * cy / (tz * tz)
        mx = fx * tx / tz + width / 2.0 - 0.5
        my = fy * ty / tz + height / 2.0 - 0.5
        # Off-screen splats are culled before their covariance is built, where a bound of
        # the radius already puts the rectangle outside the grid: lam <= a + c + 0.32 (see
        # below) and a + c <= s_max^2 |J|^2 + 0.6, since W is a rotation and Sigma's largest
        # eigenvalue is s_max^2. With 0.1% and 2 px to spare for rounding, only splats that
        # getRect gives an empty rectangle are skipped.
        sm = max(s0, max(s1, s2))
        rb = (
            3.0
            * math.sqrt(
                (
                    sm * sm * (j00 * j00 + j02 * j02 + j11 * j11 + j12 * j12)
                    + 2.0 * COV2D_BLUR
                    + 0.32
                )
                * 1.001
            )
            + 2.0
        )
        if mx + rb < 0.0 or my + rb < 0.0 or mx - rb > TILE * gx or my - rb > TILE * gy:
            continue
        # Sigma = R S S^T R^T from the normalised quaternion.
        qw, qx, qy, qz = (
            np.float64(quats[i, 0]),
            np.float64(quats[i, 1]),
            np.float64(quats[i, 2]),
            np.float64(quats[i, 3]),
        )
        qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw / qn, qx / qn, qy / qn, qz / qn
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        m00, m01, m02 = r00 * s0, r01 * s1, r02 * s2
        m10, m11, m12 = r10 * s0, r11 * s1, r12 * s2
        m20, m21, m22 = r20 * s0, r21 * s1, r22 * s2
        v00 = m00 * m00 + m01 * m01 + m02 * m02
        v01 = m00 * m10 + m01 * m11 + m02 * m12
        v02 = m00 * m20 + m01 * m21 + m02 * m22
        v11 = m10 * m10 + m11 * m11 + m12 * m12
        v12 = m10 * m20 + m11 * m21 + m12 * m22
        v22 = m20 * m20 + m21 * m21 + m22 * m22
        t00 = j00 * wv[0, 0] + j02 * wv[2, 0]
        t01 = j00 * wv[0, 1] + j02 * wv[2, 1]
        t02 = j00 * wv[0, 2] + j02 * wv[2, 2]
        t10 = j11 * wv[1, 0] + j12 * wv[2, 0]
        t11 = j11 * wv[1, 1] + j12 * wv[2, 1]
        t12 = j11 * wv[1, 2] + j12 * wv[2, 2]
        # u = Sigma t0, w = Sigma t1; cov2 = [t0.u, t0.w; t1.w]
        u0 = v00 * t00 + v01 * t01 + v02 * t02
        u1 = v01 * t00 + v11 * t01 + v12 * t02
        u2 = v02 * t00 + v12 * t01 + v22 * t02
        w0 = v00 * t10 + v01 * t11 + v02 * t12
        w1 = v01 * t10 + v11 * t11 + v12 * t12
        w2 = v02 * t10 + v12 * t11 + v22 * t12
        a = t00 * u0 + t01 * u1 + t02 * u2 + COV2D_BLUR
        b = t00 * w0 + t01 * w1 + t02 * w2
        c = t10 * w0 + t11 * w1 + t12 * w2 + COV2D_BLUR
        det = a * c - b * b
        if det <= 0.0:  # only rounding gets here (det >= 0.09 in exact arithmetic)
            continue
        ca = c / det  # A of the conic; the blend needs only A, b / c and 1 / c (below)
        mid = 0.5 * (a + c)
        lam = mid + math.sqrt(max(LAMBDA_FLOOR, mid * mid - det))
        radius = np.ceil(3.0 * math.sqrt(lam))  # a float: math.ceil would give an int64
        # getRect, clamped to the grid in float before the conversion (C's (int) truncates
        # towards zero; both ends are clamped at 0 after it).
        x0 = clamp_int((mx - radius) / TILE, 0, gx)
        y0 = clamp_int((my - radius) / TILE, 0, gy)
        x1 = clamp_int((mx + radius + TILE - 1) / TILE, 0, gx)
        y1 = clamp_int((my + radius + TILE - 1) / TILE, 0, gy)
        if x1 <= x0 or y1 <= y0:
            continue
        rect[j, 0] = x0
        rect[j, 1] = y0
        rect[j, 2] = x1
        rect[j, 3] = y1
        o = np.float64(opac[i])
        if o < ALPHA_MIN:  # alpha <= o everywhere: it never blends
            continue
        # Tight pixel box of {alpha >= 1/255}: power >= -L with L = ln(255 o), i.e. the
        # ellipse d^T conic d <= 2L, whose half-extents are sqrt(2L cov_xx), sqrt(2L cov_yy)
        # (cov = conic^-1 = [[a, b], [b, c]], taken directly: inverting the conic back
        # cancels badly for long thin splats). It only saves work: the exact per-pixel
        # tests still decide.
        lvl0 = math.log(o / ALPHA_MIN)
        lvl = lvl0 + _POWER_SLACK
        ex = math.sqrt(2.0 * lvl * a) * (1.0 + 1e-6) + 1e-6
        ey = math.sqrt(2.0 * lvl * c) * (1.0 + 1e-6) + 1e-6
        # Tiles whose pixels the box reaches: pixel columns ceil(mx - ex)..floor(mx + ex).
        bx0 = max(x0, clamp_int(np.ceil(mx - ex) / TILE, 0, gx))
        by0 = max(y0, clamp_int(np.ceil(my - ey) / TILE, 0, gy))
        bx1 = min(x1, clamp_int(np.floor(mx + ex) / TILE + 1.0, 0, gx))
        by1 = min(y1, clamp_int(np.floor(my + ey) / TILE + 1.0, 0, gy))
        if bx1 <= bx0 or by1 <= by0:
            continue
        brect[j, 0] = bx0
        brect[j, 1] = by0
        brect[j, 2] = bx1
        brect[j, 3] = by1
        rec64[j, R_MX] = mx
        rec64[j, R_MY] = my
        r = rec32[j]
        r[R_EX] = ex
        r[R_EY] = ey
        # power = -A/2 (dx - (b/c) dy)^2 - dy^2 / (2c): the square completed in x, a sum of
        # two terms <= 0 (no cancellation for long thin splats); A = c / det.
        r[R_A2] = ca * 0.5
        r[R_SH] = b / c
        r[R_IC2] = 0.5 / c
        r[R_LVL] = lvl0
        r[R_O] = o
        r[R_Z] = tz
        if use_colors:
            for ch in range(3):
                r[R_R + ch] = max(np.float64(colors[i, ch]), 0.0)
        else:
            dx, dy, dz = px - campos[0], py - campos[1], pz - campos[2]
            dn = math.sqrt(dx * dx + dy * dy + dz * dz)
            dx, dy, dz = dx / dn, dy / dn, dz / dn
            for ch in range(3):
                r[R_R + ch] = max(_sh_channel(sh, i, ch, k, dx, dy, dz) + 0.5, 0.0)
        rec_i32[j, R_OBJ] = obj_ids[i]


@njit
def radix_argsort_f32(keys):  # [M] float32, all > 0
    """Stable argsort of positive float32 keys (their bit patterns sort like the values):
    an LSD radix sort in three 11-bit passes, as the CUDA rasterizer's radix sort orders
    equal depths by index. The keys travel with the indices, so every pass reads its
    input in sequence; one read fills all three histograms."""
    n = keys.shape[0]
    k = keys.view(np.uint32).copy()
    idx = np.arange(n).astype(np.int64)
    k2 = np.empty(n, np.uint32)
    idx2 = np.empty(n, np.int64)
    count = np.zeros((3, 2048), np.int64)
    for j in range(n):
        v = k[j]
        count[0, v & 2047] += 1
        count[1, (v >> 11) & 2047] += 1
        count[2, v >> 22] += 1
    for p in range(3):
        c = count[p]
        total = 0
        for d in range(2048):
            t = c[d]
            c[d] = total
            total += t
        shift = np.uint32(11 * p)
        for j in range(n):
            v = k[j]
            d = (v >> shift) & np.uint32(2047)
            q = c[d]
            c[d] = q + 1
            k2[q] = v
            idx2[q] = idx[j]
        k, k2 = k2, k
        idx, idx2 = idx2, idx
    return idx


@njit
def draw_layout(brect, depth32, by_depth, n_tiles, gx):  # [M, 4] i32, [M] f32
    """The splats to blend and where their records go, in one pass over small arrays.

    Drawing order: the rows with a non-empty ``brect``, by float32 view depth (stably) when
    ``by_depth``, else in row order (a supplied order). Records are stored grouped by the
    tile of their rectangle's corner (drawing order within a group): tile lists stay in
    drawing order but read neighbouring memory, which keeps the blend's loads in cache.
    Returns ``(rect [V, 4] in drawing order, pos [V]: the memory position of the j-th splat,
    src [V]: the preprocess row whose record goes to each memory position)``."""
    m = brect.shape[0]
    v = 0
    for j in range(m):
        v += brect[j, 2] > brect[j, 0]
    seq = np.empty(v, np.int64)
    q = 0
    for j in range(m):
        if brect[j, 2] > brect[j, 0]:
            seq[q] = j
            q += 1
    if by_depth and v:
        keys = np.empty(v, np.float32)
        for j in range(v):
            keys[j] = depth32[seq[j]]
        seq = seq[radix_argsort_f32(keys)]
    rect = np.empty((v, 4), np.int32)
    start = np.zeros(n_tiles + 1, np.int64)
    for j in range(v):
        r = seq[j]
        for c in range(4):
            rect[j, c] = brect[r, c]
        start[rect[j, 1] * gx + rect[j, 0] + 1] += 1
    for t in range(n_tiles):
        start[t + 1] += start[t]
    pos = np.empty(v, np.int64)
    src = np.empty(v, np.int64)
    for j in range(v):
        key = rect[j, 1] * gx + rect[j, 0]
        p = start[key]
        start[key] = p + 1
        pos[j] = p
        src[p] = seq[j]
    return rect, pos, src


@njit(parallel=True)
def gather_layout(rec_i32, src):  # [M, PACK] int32 view, [V]
    """``out[p] = rec[src[p]]``, moved as int32 words (bit for bit), written in sequence."""
    v = src.shape[0]
    out = np.empty((v, PACK), np.int32)
    for p in prange(v):
        r = src[p]
        for c in range(PACK):
            out[p, c] = rec_i32[r, c]
    return out


@njit(parallel=True)
def bin_tiles(rect, pos, n_tiles, gx, n_chunks):  # rect [V, 4] in drawing order, pos [V]
    """Counting-sort fill of per-tile lists in drawing order, so each tile's list is front
    to back; entries are the splats' memory positions ``pos``. Returns
    ``(tile_start [T+1], tile_list [pairs])``."""
    v = rect.shape[0]
    step = (v + n_chunks - 1) // n_chunks
    counts = np.zeros((n_chunks, n_tiles), np.int64)
    for c in prange(n_chunks):
        for j in range(c * step, min(v, (c + 1) * step)):
            for ty in range(rect[j, 1], rect[j, 3]):
                for tx in range(rect[j, 0], rect[j, 2]):
                    counts[c, ty * gx + tx] += 1
    tile_start = np.zeros(n_tiles + 1, np.int64)
    offsets = np.empty((n_chunks, n_tiles), np.int64)
    total = 0
    for t in range(n_tiles):
        tile_start[t] = total
        for c in range(n_chunks):
            offsets[c, t] = total
            total += counts[c, t]
    tile_start[n_tiles] = total
    tile_list = np.empty(total, np.int32)
    for c in prange(n_chunks):
        off = offsets[c]
        for j in range(c * step, min(v, (c + 1) * step)):
            for ty in range(rect[j, 1], rect[j, 3]):
                for tx in range(rect[j, 0], rect[j, 2]):
                    t = ty * gx + tx
                    tile_list[off[t]] = pos[j]
                    off[t] += 1
    return tile_start, tile_list
