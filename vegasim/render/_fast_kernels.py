"""numba kernels of the fast CPU rasterizer (see :mod:`vegasim.render.fast`).

All geometry is computed in float64 so that the fast path agrees with the float64 oracle to
rounding; only the output is float32. Blending is parallel over tiles, preprocessing over
Gaussians, binning over chunks of the depth-sorted sequence.

Per drawn Gaussian the preprocessing packs one row of ``PACK`` float64 (see the ``P_*``
column names) so that blending reads one contiguous record per splat.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit, prange
from .common import (
    ALPHA_MAX,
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
    T_STOP,
    TILE,
)

# Columns of the packed per-Gaussian record.
P_MX, P_MY, P_A, P_B, P_C, P_O, P_R, P_G, P_B_, P_Z, P_EX, P_EY, P_LVL, P_HX, P_HY, P_HB = range(16)
PACK = 16

# Slack on the exact alpha >= 1/255 test when it is used as a pre-filter (a pixel is only
# skipped when it is certainly below the threshold; the exact test still decides the rest).
_POWER_SLACK = 1e-7
_SPAN_SLACK = 1e-6  # pixels
_C2_0, _C2_1, _C2_2, _C2_3, _C2_4 = SH_C2
_C3_0, _C3_1, _C3_2, _C3_3, _C3_4, _C3_5, _C3_6 = SH_C3


@njit(inline="always")
def _clamp_int(v, lo, hi):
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
def _power(ca, cb, cc, dx, dy):
    """The rasterizer's exponent: -0.5 (A dx^2 + C dy^2) - B dx dy."""
    return -0.5 * (ca * dx * dx + cc * dy * dy) - cb * dx * dy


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


@njit(parallel=True)
def preprocess(
    means, quats, scales, opac, sh, colors, use_colors, idx,  # [N,3] [N,4] [N,3] [N] [N,K,3] [N,3] bool [M]
    wv, tv, campos, fx, fy, width, height, tanfx, tanfy,  # [3,3] [3] [3]
    packed, rect, depth32,  # out: [M, PACK] f64, [M, 4] i32, [M] f32
):
    """preprocessCUDA for the Gaussians ``idx``; rows that are not drawn get an empty rect.
    Linear scales are capped at ``cap * tz`` (:func:`vegasim.render.common.scale_cap`, the
    same expression), so every rect lies inside the tile grid whatever the input."""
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
        rect[j, 0] = 0
        rect[j, 1] = 0
        rect[j, 2] = 0
        rect[j, 3] = 0
        i = idx[j]
        px, py, pz = np.float64(means[i, 0]), np.float64(means[i, 1]), np.float64(means[i, 2])
        tx = wv[0, 0] * px + wv[0, 1] * py + wv[0, 2] * pz + tv[0]
        ty = wv[1, 0] * px + wv[1, 1] * py + wv[1, 2] * pz + tv[1]
        tz = wv[2, 0] * px + wv[2, 1] * py + wv[2, 2] * pz + tv[2]
        depth32[j] = np.float32(tz)
        if tz <= NEAR_Z:
            continue
        # Sigma = R S S^T R^T from the normalised quaternion.
        qw, qx, qy, qz = (np.float64(quats[i, 0]), np.float64(quats[i, 1]),
                          np.float64(quats[i, 2]), np.float64(quats[i, 3]))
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
        smax = cap * tz
        s0 = min(np.float64(scales[i, 0]), smax)
        s1 = min(np.float64(scales[i, 1]), smax)
        s2 = min(np.float64(scales[i, 2]), smax)
        m00, m01, m02 = r00 * s0, r01 * s1, r02 * s2
        m10, m11, m12 = r10 * s0, r11 * s1, r12 * s2
        m20, m21, m22 = r20 * s0, r21 * s1, r22 * s2
        v00 = m00 * m00 + m01 * m01 + m02 * m02
        v01 = m00 * m10 + m01 * m11 + m02 * m12
        v02 = m00 * m20 + m01 * m21 + m02 * m22
        v11 = m10 * m10 + m11 * m11 + m12 * m12
        v12 = m10 * m20 + m11 * m21 + m12 * m22
        v22 = m20 * m20 + m21 * m21 + m22 * m22
        # EWA: J evaluated at the clamped view position; T = J W.
        cx = min(limx, max(-limx, tx / tz)) * tz
        cy = min(limy, max(-limy, ty / tz)) * tz
        j00 = fx / tz
        j02 = -fx * cx / (tz * tz)
        j11 = fy / tz
        j12 = -fy * cy / (tz * tz)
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
        ca, cb, cc = c / det, -b / det, a / det
        mid = 0.5 * (a + c)
        lam = mid + math.sqrt(max(LAMBDA_FLOOR, mid * mid - det))
        radius = np.ceil(3.0 * math.sqrt(lam))  # a float: math.ceil would give an int64
        mx = fx * tx / tz + width / 2.0 - 0.5
        my = fy * ty / tz + height / 2.0 - 0.5
        # getRect, clamped to the grid in float before the conversion (C's (int) truncates
        # towards zero; both ends are clamped at 0 after it).
        x0 = _clamp_int((mx - radius) / TILE, 0, gx)
        y0 = _clamp_int((my - radius) / TILE, 0, gy)
        x1 = _clamp_int((mx + radius + TILE - 1) / TILE, 0, gx)
        y1 = _clamp_int((my + radius + TILE - 1) / TILE, 0, gy)
        if x1 <= x0 or y1 <= y0:
            continue
        rect[j, 0] = x0
        rect[j, 1] = y0
        rect[j, 2] = x1
        rect[j, 3] = y1
        o = np.float64(opac[i])
        row = packed[j]
        row[P_MX] = mx
        row[P_MY] = my
        row[P_A] = ca
        row[P_B] = cb
        row[P_C] = cc
        row[P_O] = o
        row[P_Z] = tz
        if use_colors:
            for ch in range(3):
                row[P_R + ch] = max(np.float64(colors[i, ch]), 0.0)
        else:
            dx, dy, dz = px - campos[0], py - campos[1], pz - campos[2]
            dn = math.sqrt(dx * dx + dy * dy + dz * dz)
            dx, dy, dz = dx / dn, dy / dn, dz / dn
            for ch in range(3):
                row[P_R + ch] = max(_sh_channel(sh, i, ch, k, dx, dy, dz) + 0.5, 0.0)
        # Tight pixel box of {alpha >= 1/255}: power >= -L with L = ln(255 o), i.e. the
        # ellipse d^T conic d <= 2L, whose half-extents are sqrt(2L cov_xx), sqrt(2L cov_yy)
        # (cov = conic^-1 = [[a, b], [b, c]], taken directly: inverting the conic back
        # cancels badly for long thin splats). It only saves work: the exact per-pixel
        # tests still decide.
        if o < ALPHA_MIN:  # alpha <= o everywhere: it never blends
            row[P_EX] = -1.0
            row[P_EY] = -1.0
            row[P_LVL] = 0.0
        else:
            lvl = math.log(o / ALPHA_MIN) + _POWER_SLACK
            row[P_EX] = math.sqrt(2.0 * lvl * a) * (1.0 + 1e-6) + 1e-6
            row[P_EY] = math.sqrt(2.0 * lvl * c) * (1.0 + 1e-6) + 1e-6
            row[P_LVL] = lvl
        row[P_HX] = math.exp(-ca)
        row[P_HY] = math.exp(-cc)
        row[P_HB] = math.exp(-cb)


@njit
def radix_argsort_f32(keys):  # [M] float32, all > 0
    """Stable argsort of positive float32 keys (their bit patterns sort like the values):
    an LSD radix sort in three 11-bit passes, as the CUDA rasterizer's radix sort orders
    equal depths by index."""
    n = keys.shape[0]
    bits = keys.view(np.uint32)
    idx = np.arange(n).astype(np.int64)
    tmp = np.empty(n, np.int64)
    count = np.empty(2048, np.int64)
    for shift in (0, 11, 22):
        count[:] = 0
        for j in range(n):
            count[(bits[idx[j]] >> shift) & 2047] += 1
        total = 0
        for d in range(2048):
            c = count[d]
            count[d] = total
            total += c
        for j in range(n):
            i = idx[j]
            d = (bits[i] >> shift) & 2047
            tmp[count[d]] = i
            count[d] += 1
        idx, tmp = tmp, idx
    return idx


@njit
def tile_major_layout(rect, n_tiles, gx):  # rect [V, 4] in drawing order
    """Memory position [V] of each splat when splats are stored grouped by the tile of their
    rectangle's corner (drawing order within a group). Tile lists stay in drawing order but
    then read neighbouring memory, which keeps the blend's per-splat loads in cache."""
    v = rect.shape[0]
    start = np.zeros(n_tiles + 1, np.int64)
    for j in range(v):
        start[rect[j, 1] * gx + rect[j, 0] + 1] += 1
    for t in range(n_tiles):
        start[t + 1] += start[t]
    pos = np.empty(v, np.int64)
    for j in range(v):
        key = rect[j, 1] * gx + rect[j, 0]
        pos[j] = start[key]
        start[key] += 1
    return pos


@njit(parallel=True)
def gather_layout(packed, rows, pos, obj_ids, idx):  # [M, PACK], [V], [V], [N], [M]
    """``out[pos[j]] = packed[rows[j]]`` and the matching object ids."""
    v = rows.shape[0]
    out = np.empty((v, packed.shape[1]), packed.dtype)
    obj = np.empty(v, np.int32)
    ncol = packed.shape[1]
    for j in prange(v):
        p = pos[j]
        r = rows[j]
        for c in range(ncol):
            out[p, c] = packed[r, c]
        obj[p] = obj_ids[idx[r]]
    return out, obj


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


@njit(inline="always")
def _blend_row(
    pa, pb, base, ev, gxr, hx, o, cr, cg, cbl, z, oid,
    want_depth, want_obj, tr, col, done, dep, bw, bo,  # tile state [256], [256, 3], ...
):
    """Blend one splat into pixels ``pa..pb`` of a tile row (``base + px`` indexes the tile
    arrays), ``ev`` being exp(power) at ``pa`` and ``gxr`` its ratio to the next pixel.
    Returns how many pixels stopped and how many blends were made."""
    stopped = 0
    blended = 0
    for px in range(pa, pb + 1):
        i = base + px
        al = min(ALPHA_MAX, o * ev)
        ev *= gxr
        gxr *= hx
        if done[i] or al < ALPHA_MIN:
            continue
        ti = tr[i]
        test_t = ti * (1.0 - al)
        if test_t < T_STOP:
            done[i] = True
            stopped += 1
            continue
        wgt = al * ti
        col[i, 0] += cr * wgt
        col[i, 1] += cg * wgt
        col[i, 2] += cbl * wgt
        if want_depth:
            dep[i] += z * wgt
        if want_obj and wgt > bw[i]:
            bw[i] = wgt
            bo[i] = oid
        tr[i] = test_t
        blended += 1
    return stopped, blended


@njit(parallel=True)
def blend(
    packed, obj, tile_start, tile_list,  # [V, PACK] f64 drawing order, [V] i32, [T+1], [pairs]
    width, height, bg, n_work, want_depth, want_alpha, want_obj,  # bg [3]
    image, out_depth, out_alpha, out_obj,  # out: [H,W,3] f32, [H,W] f32, [H,W] f32, [H,W] i32
    n_blends,  # out: [n_work] int64, blends made by each work item
):
    """renderCUDA on the CPU: each work item takes every ``n_work``-th tile (interleaved so
    that the two cores get similar loads) and blends its list front to back."""
    gx = (width + TILE - 1) // TILE
    gy = (height + TILE - 1) // TILE
    n_tiles = gx * gy
    npx = TILE * TILE
    for wk in prange(n_work):
        tr = np.empty(npx)
        col = np.empty((npx, 3))
        dep = np.empty(npx)
        bw = np.empty(npx)
        bo = np.empty(npx, np.int32)
        done = np.empty(npx, np.bool_)
        blends = 0
        for t in range(wk, n_tiles, n_work):
            x0 = (t % gx) * TILE
            y0 = (t // gx) * TILE
            tw = min(TILE, width - x0)
            th = min(TILE, height - y0)
            tr[:] = 1.0
            col[:] = 0.0
            dep[:] = 0.0
            bw[:] = 0.0
            bo[:] = -1
            done[:] = False
            alive = tw * th
            for e in range(tile_start[t], tile_start[t + 1]):
                g = tile_list[e]
                row = packed[g]
                ex = row[P_EX]
                if ex < 0.0:
                    continue
                mx = row[P_MX]
                my = row[P_MY]
                ey = row[P_EY]
                # The splat's box inside the tile (empty when xa > xb or ya > yb).
                xa = _clamp_int(np.ceil(mx - ex), x0, x0 + tw)
                xb = _clamp_int(np.floor(mx + ex), x0 - 1, x0 + tw - 1)
                ya = _clamp_int(np.ceil(my - ey), y0, y0 + th)
                yb = _clamp_int(np.floor(my + ey), y0 - 1, y0 + th - 1)
                if xa > xb or ya > yb:
                    continue
                ca = row[P_A]
                cb = row[P_B]
                cc = row[P_C]
                o = row[P_O]
                lvl = row[P_LVL]
                cr = row[P_R]
                cg = row[P_G]
                cbl = row[P_B_]
                z = row[P_Z]
                hx = row[P_HX]
                # exp(power) by recurrence: power is a quadratic in (px, py), so along a row
                # e(px+1) = e(px) gx with gx(px+1) = gx(px) exp(-A), and likewise down a
                # column. Exact to ~1e-14 relative; the reference tests run on the result.
                # power is concave, so its minimum over the box is at a corner: when that
                # is above -600 nothing underflows and one recurrence covers the box.
                dxa, dxb, dya, dyb = mx - xa, mx - xb, my - ya, my - yb
                pmin = min(
                    min(_power(ca, cb, cc, dxa, dya), _power(ca, cb, cc, dxb, dya)),
                    min(_power(ca, cb, cc, dxa, dyb), _power(ca, cb, cc, dxb, dyb)),
                )
                if pmin > -600.0:
                    erow = math.exp(_power(ca, cb, cc, dxa, dya))
                    gxrow = math.exp(ca * dxa - 0.5 * ca + cb * dya)
                    gyv = math.exp(cc * dya - 0.5 * cc + cb * dxa)
                    hy = row[P_HY]
                    hb = row[P_HB]
                    for py in range(ya, yb + 1):
                        ev = erow
                        gxr = gxrow
                        erow *= gyv
                        gyv *= hy
                        gxrow *= hb
                        base = (py - y0) * TILE - x0
                        ns, nb = _blend_row(
                            xa, xb, base, ev, gxr, hx, o, cr, cg, cbl, z, obj[g],
                            want_depth, want_obj, tr, col, done, dep, bw, bo,
                        )
                        alive -= ns
                        blends += nb
                else:
                    # Long thin splats: per row, only the span of {power >= -lvl}
                    # (0.5 A dx^2 + B dy dx + 0.5 C dy^2 - lvl <= 0, widened).
                    inv_a = 1.0 / ca
                    for py in range(ya, yb + 1):
                        dy = my - py
                        bq = cb * dy
                        disc = bq * bq - ca * (cc * dy * dy - 2.0 * lvl)
                        if disc < 0.0:
                            continue
                        sq = math.sqrt(disc)
                        pa = _clamp_int(np.ceil(mx - (sq - bq) * inv_a - _SPAN_SLACK), xa, xb + 1)
                        pb = _clamp_int(np.floor(mx + (sq + bq) * inv_a + _SPAN_SLACK), xa - 1, xb)
                        if pa > pb:
                            continue
                        dx = mx - pa
                        ev = math.exp(_power(ca, cb, cc, dx, dy))
                        gxr = math.exp(ca * dx - 0.5 * ca + bq)
                        base = (py - y0) * TILE - x0
                        ns, nb = _blend_row(
                            pa, pb, base, ev, gxr, hx, o, cr, cg, cbl, z, obj[g],
                            want_depth, want_obj, tr, col, done, dep, bw, bo,
                        )
                        alive -= ns
                        blends += nb
                if alive == 0:
                    break
            for yy in range(th):
                for xx in range(tw):
                    i = yy * TILE + xx
                    ti = tr[i]
                    image[y0 + yy, x0 + xx, 0] = col[i, 0] + ti * bg[0]
                    image[y0 + yy, x0 + xx, 1] = col[i, 1] + ti * bg[1]
                    image[y0 + yy, x0 + xx, 2] = col[i, 2] + ti * bg[2]
                    if want_depth:
                        out_depth[y0 + yy, x0 + xx] = dep[i]
                    if want_alpha:
                        out_alpha[y0 + yy, x0 + xx] = 1.0 - ti
                    if want_obj:
                        out_obj[y0 + yy, x0 + xx] = bo[i]
        n_blends[wk] = blends
