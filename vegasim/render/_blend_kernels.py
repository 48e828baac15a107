"""numba kernels of the fast CPU rasterizer's blend (see :mod:`vegasim.render.fast`): each
tile's splats front to back, the pixels in float32.

The loops are written so that LLVM vectorises them for whatever vector width the CPU has (8
pixels per AVX2 register, 16 per AVX-512 one) without reassociating anything, so that every
target gives the same bits (tests/test_host_independence.py). Blending is parallel over
tiles. A splat is read from the 64-byte record :mod:`._fast_kernels` packs (the ``R_*``
words): the exponent with its square completed in x (``R_A2``, ``R_SH``, ``R_IC2``), a sum
of two terms <= 0 that float32 evaluates without cancellation, and the ``alpha >= 1/255``
test made on it against ``ln(o / ALPHA_MIN)`` (``R_LVL``).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit, prange
from ._fast_kernels import (
    R_A2,
    R_B,
    R_EX,
    R_EY,
    R_G,
    R_IC2,
    R_LVL,
    R_MX,
    R_MY,
    R_O,
    R_OBJ,
    R_R,
    R_SH,
    R_Z,
    clamp_int,
)
from .common import ALPHA_MAX, T_STOP, TILE

# float32 constants of the blend (numba types a Python float as float64; these keep every
# operation of the pixel loops in float32).
_F0 = np.float32(0.0)
_F1 = np.float32(1.0)
_AMAX = np.float32(ALPHA_MAX)
_TSTOP = np.float32(T_STOP)
_COLS = np.arange(TILE, dtype=np.float32)  # pixel column offsets 0..15
# exp(p) for p in [-6, 0] as q(v)^4, v = p/4 + 3/4 in [-3/4, 3/4]: q is the degree-7
# polynomial closest (Chebyshev, relative error 2e-8) to exp(v - 3/4) = exp(p/4). Rounded
# in float32 the result is within 8e-7 of exp(p) (median 1e-7). Below p = -6 the value is
# clamped to exp(-6), which is below ALPHA_MIN for any opacity: such pixels never blend.
_VMIN = np.float32(-0.75)
_QUARTER = np.float32(0.25)
_THREE_QUARTERS = np.float32(0.75)
_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7 = (np.float32(c) for c in (
    0.4723665416240692, 0.472366601228714, 0.23618371784687042, 0.07872698456048965,
    0.01967763714492321, 0.00393888633698225, 0.0006689000292681158, 9.208884875988588e-05,
))  # fmt: skip
# The blend's per-tile state: per pixel row, TILE transmittances then the R, G, B sums, the
# blend counts, the depth and best-weight sums (TILE each). A pixel that has stopped keeps
# its transmittance negated.
_S_C0, _S_C1, _S_C2, _S_N, _S_D, _S_W = 16, 32, 48, 64, 80, 96
ROW = 112


@njit(inline="always")
def _alpha(u, rp, sp):
    """``(alpha, alpha >= 1/255)`` of a pixel in float32: power = rp - (A/2) u^2 (``rp`` the
    row's term, ``u`` the pixel's completed-square x offset, ``sp = (A/2, -lvl, o)``), alpha
    = min(ALPHA_MAX, o exp(power)). The threshold is decided on the power, power >= -lvl
    with lvl = ln(o / ALPHA_MIN) rounded from float64: deciding on the float32 alpha would
    flip it where alpha stays within float32 rounding of 1/255 over a whole flat splat. The
    polynomial (see ``_E*``) is evaluated in Estrin's scheme: the same operations as
    Horner's plus two, but a dependency chain half as long (the pixel loop is latency-bound)."""
    a2, nlvl, o = sp
    pw = rp - a2 * (u * u)
    v = pw * _QUARTER + _THREE_QUARTERS
    v = v if v > _VMIN else _VMIN
    v2 = v * v
    q01 = _E1 * v + _E0
    q23 = _E3 * v + _E2
    q45 = _E5 * v + _E4
    q67 = _E7 * v + _E6
    q03 = q23 * v2 + q01
    q47 = q67 * v2 + q45
    q = q47 * (v2 * v2) + q03
    q = q * q
    al = o * (q * q)
    return (al if al < _AMAX else _AMAX), pw >= nlvl


@njit(inline="always")
def _blend_px(row, i, al, ok, col):
    """One pixel's front-to-back step with alpha ``al`` (``ok``: alpha >= 1/255), the
    reference tests as selects, no branches. ``row[i]`` is its transmittance, negated once
    it has stopped; ``row[i + 16]``... its colour sums and blend count; ``col`` the splat's
    RGB. Returns whether it stopped now and the pixel's blend weight."""
    ti = row[i]
    tt = ti * (_F1 - al)
    hit = (ti > _F0) & ok
    keep = hit & (tt >= _TSTOP)
    stop = hit & (tt < _TSTOP)
    w = al * ti if keep else _F0
    row[i + _S_C0] += w * col[0]
    row[i + _S_C1] += w * col[1]
    row[i + _S_C2] += w * col[2]
    row[i] = tt if keep else (-ti if stop else ti)
    row[i + _S_N] += _F1 if keep else _F0
    return stop, w


@njit(inline="always")
def _blend_px_full(row, oid, i, j, al, ok, col, z, gid):
    """:func:`_blend_px` that also sums depth and keeps the object of the largest weight
    (``oid[j]``; the front-most one on ties)."""
    stop, w = _blend_px(row, i, al, ok, col)
    row[i + _S_D] += w * z
    best = w > row[i + _S_W]
    row[i + _S_W] = w if best else row[i + _S_W]
    oid[j] = gid if best else oid[j]
    return stop


# The splat loops below work on ``n`` (8 or 16) neighbouring pixels of one tile row, or of
# two rows at once (``row[c]`` and ``row[ROW + c]``: two independent dependency chains per
# vector step, which the latency-bound pixel math needs). ``row`` (and ``oid``) start at the
# first pixel; pixel c of a row has the completed-square x offset ``u0 - c`` and the row
# term ``rp`` (see ``_alpha``). Every pixel takes the same branch-free float32 path, so
# LLVM turns each loop into vector code of whatever width the CPU has, and every width
# computes the same bits: nothing is reassociated. Blends are counted per pixel (a float32
# sum of ones, exact) rather than in an integer reduction: numba widens integers to 64
# bits, which would halve the vector width. Each returns whether any pixel stopped.
@njit(inline="always")
def _splat_row(row, n, u0, rp, sp, col):
    stopped = False
    for c in range(n):
        al, ok = _alpha(u0 - _COLS[c], rp, sp)
        stopped = stopped | _blend_px(row, c, al, ok, col)[0]
    return stopped


@njit(inline="always")
def _splat_rows2(row, n, ua, rpa, ub, rpb, sp, col):
    stopped = False
    for c in range(n):
        ala, oka = _alpha(ua - _COLS[c], rpa, sp)
        alb, okb = _alpha(ub - _COLS[c], rpb, sp)
        sa = _blend_px(row, c, ala, oka, col)[0]
        sb = _blend_px(row, ROW + c, alb, okb, col)[0]
        stopped = stopped | sa | sb
    return stopped


@njit(inline="always")
def _splat_row_full(row, oid, n, u0, rp, sp, col, z, gid):
    stopped = False
    for c in range(n):
        al, ok = _alpha(u0 - _COLS[c], rp, sp)
        stopped = stopped | _blend_px_full(row, oid, c, c, al, ok, col, z, gid)
    return stopped


@njit(inline="always")
def _splat_rows2_full(row, oid, n, ua, rpa, ub, rpb, sp, col, z, gid):
    stopped = False
    for c in range(n):
        ala, oka = _alpha(ua - _COLS[c], rpa, sp)
        alb, okb = _alpha(ub - _COLS[c], rpb, sp)
        sa = _blend_px_full(row, oid, c, c, ala, oka, col, z, gid)
        sb = _blend_px_full(row, oid, ROW + c, TILE + c, alb, okb, col, z, gid)
        stopped = stopped | sa | sb
    return stopped


@njit(parallel=True)
def blend(
    rec32,
    rec64,
    rec_i32,
    tile_start,
    tile_list,  # [V, PACK] records (3 views), [T+1], [pairs]
    width,
    height,
    bg,
    n_work,
    want_depth,
    want_alpha,
    want_obj,  # bg [3]
    image,
    out_depth,
    out_alpha,
    out_obj,  # out: [H,W,3] f32, [H,W] f32, [H,W] f32, [H,W] i32
    n_blends,  # out: [n_work] int64, blends made by each work item
):
    """renderCUDA on the CPU: each work item takes every ``n_work``-th tile (interleaved so
    that the two cores get similar loads) and blends its list front to back.

    Per splat only the rows of its ``alpha >= 1/255`` box inside the tile are visited, and
    of each row the 8-pixel half (or the whole 16) that the box reaches; geometry per row in
    float64, the pixels in float32 (:func:`_splat_row`). A tile stops when all its pixels
    have."""
    gx = (width + TILE - 1) // TILE
    gy = (height + TILE - 1) // TILE
    n_tiles = gx * gy
    full = want_depth or want_obj
    for wk in prange(n_work):
        st = np.empty(TILE * ROW, np.float32)
        oid = np.empty(TILE * TILE, np.int32)
        rowalive = np.empty(TILE, np.int64)
        blends = 0
        for t in range(wk, n_tiles, n_work):
            x0 = (t % gx) * TILE
            y0 = (t // gx) * TILE
            tw = min(TILE, width - x0)
            th = min(TILE, height - y0)
            for r in range(TILE):
                for c in range(TILE):
                    # Pixels beyond the image start stopped (negative) and are never written.
                    st[r * ROW + c] = _F1 if (r < th and c < tw) else -_F1
                for c in range(TILE, ROW):
                    st[r * ROW + c] = _F0
            oid[:] = -1
            for r in range(TILE):
                rowalive[r] = tw if r < th else 0
            alive = tw * th
            for e in range(tile_start[t], tile_start[t + 1]):
                g = tile_list[e]
                mx = rec64[g, R_MX]
                my = rec64[g, R_MY]
                ex = np.float64(rec32[g, R_EX])
                ey = np.float64(rec32[g, R_EY])
                # The splat's box inside the tile (empty when xa > xb or ya > yb).
                xa = clamp_int(np.ceil(mx - ex), x0, x0 + tw)
                xb = clamp_int(np.floor(mx + ex), x0 - 1, x0 + tw - 1)
                ya = clamp_int(np.ceil(my - ey), y0, y0 + th)
                yb = clamp_int(np.floor(my + ey), y0 - 1, y0 + th - 1)
                if xa > xb or ya > yb:
                    continue
                sp = (rec32[g, R_A2], -rec32[g, R_LVL], rec32[g, R_O])
                col = (rec32[g, R_R], rec32[g, R_G], rec32[g, R_B])
                shr = np.float64(rec32[g, R_SH])
                ic2 = np.float64(rec32[g, R_IC2])
                z = rec32[g, R_Z]
                gid = rec_i32[g, R_OBJ]
                fx0 = mx - x0
                # Both halves of the row, or the one the box lies in.
                n = TILE if (xa - x0) >> 3 != (xb - x0) >> 3 else 8
                off = 0 if n == TILE else (xa - x0) & 8
                fx0 -= off
                py = ya
                while py <= yb:
                    two = py < yb
                    dy = my - py
                    ua = np.float32(fx0 - shr * dy)
                    rpa = np.float32(-ic2 * dy * dy)
                    dy -= 1.0
                    ub = np.float32(fx0 - shr * dy)
                    rpb = np.float32(-ic2 * dy * dy)
                    ry = py - y0
                    rs = ry * ROW + off
                    row = st[rs : rs + 2 * ROW]
                    if full:
                        ri = ry * TILE + off
                        ob = oid[ri : ri + 2 * TILE]
                        if two:
                            if n == TILE:
                                stop = _splat_rows2_full(
                                    row, ob, TILE, ua, rpa, ub, rpb, sp, col, z, gid
                                )
                            else:
                                stop = _splat_rows2_full(
                                    row, ob, 8, ua, rpa, ub, rpb, sp, col, z, gid
                                )
                        elif n == TILE:
                            stop = _splat_row_full(row, ob, TILE, ua, rpa, sp, col, z, gid)
                        else:
                            stop = _splat_row_full(row, ob, 8, ua, rpa, sp, col, z, gid)
                    elif two:
                        if n == TILE:
                            stop = _splat_rows2(row, TILE, ua, rpa, ub, rpb, sp, col)
                        else:
                            stop = _splat_rows2(row, 8, ua, rpa, ub, rpb, sp, col)
                    elif n == TILE:
                        stop = _splat_row(row, TILE, ua, rpa, sp, col)
                    else:
                        stop = _splat_row(row, 8, ua, rpa, sp, col)
                    if stop:  # rare: recount the rows
                        for r in range(ry, ry + 2 if two else ry + 1):
                            na = 0
                            for c in range(tw):
                                na += st[r * ROW + c] > _F0
                            alive += na - rowalive[r]
                            rowalive[r] = na
                    py += 2 if two else 1
                if alive == 0:
                    break
            for yy in range(th):
                for xx in range(tw):
                    i = yy * ROW + xx
                    blends += int(st[i + _S_N])
                    ti = abs(st[i])
                    image[y0 + yy, x0 + xx, 0] = st[i + _S_C0] + ti * bg[0]
                    image[y0 + yy, x0 + xx, 1] = st[i + _S_C1] + ti * bg[1]
                    image[y0 + yy, x0 + xx, 2] = st[i + _S_C2] + ti * bg[2]
                    if want_depth:
                        out_depth[y0 + yy, x0 + xx] = st[i + _S_D]
                    if want_alpha:
                        out_alpha[y0 + yy, x0 + xx] = _F1 - ti
                    if want_obj:
                        out_obj[y0 + yy, x0 + xx] = oid[yy * TILE + xx]
        n_blends[wk] = blends
