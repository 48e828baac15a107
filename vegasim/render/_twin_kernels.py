"""numba bookkeeping for the torch twin: which (pixel, splat) pairs blend, in what order.

The twin's discrete decisions (tile lists, the alpha >= 1/255 test, the early stop) carry no
gradient, so they are made here on detached values, quickly; the twin then recomputes alpha
and transmittance on the listed pairs with autograd. Blending rules are the reference ones
(docs/architecture.md, "Renderer semantics"), evaluated directly (one ``exp`` per candidate pixel).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit, num_threads, prange, threads_for
from . import _fast_kernels as fk
from .common import ALPHA_MAX, ALPHA_MIN, T_STOP, TILE, CameraConsts


def drawn_in_order(
    means: np.ndarray,
    quats: np.ndarray,
    scales: np.ndarray,  # [N,3] [N,4] [N,3] float32
    idx: np.ndarray,
    cam: CameraConsts,
    ordered: bool,  # [M] int64
) -> tuple[np.ndarray, np.ndarray]:
    """The Gaussians of ``idx`` that the rasterizer draws, in drawing order (``idx``'s own
    order when ``ordered``, else by float32 view depth, stably), with their tile rectangles:
    ``(indices [V] int64, rect [V, 4] int32)``. Uses the fast path's preprocess kernel."""
    m = idx.shape[0]
    n = means.shape[0]
    with threads_for(m):
        _, rect, _, depth32 = fk.project_rows(
            means,
            quats,
            scales,
            np.zeros(n, np.float32),
            np.zeros((1, 1, 3), np.float32),
            np.zeros((n, 3), np.float32),
            True,
            np.zeros(n, np.int32),
            idx,
            cam,
        )
        area = (rect[:, 2] - rect[:, 0]).astype(np.int64) * (rect[:, 3] - rect[:, 1])
        drawn = np.flatnonzero(area > 0)
        if not ordered and drawn.size:
            drawn = drawn[fk.radix_argsort_f32(np.ascontiguousarray(depth32[drawn]))]
    return idx[drawn], rect[drawn]


def blend_pairs(
    mx,
    my,
    ca,
    cb,
    cc,
    op,  # [V] float64 each, drawing order
    rect: np.ndarray,
    width: int,
    height: int,  # [V, 4] int32 tiles
) -> tuple[np.ndarray, np.ndarray]:
    """Every (pixel, splat) pair that blends, as ``(pixel [P], splat [P])`` int64, grouped
    by pixel in increasing order and front to back within a pixel."""
    gx, gy = (width + TILE - 1) // TILE, (height + TILE - 1) // TILE
    v = rect.shape[0]
    npix = width * height
    with threads_for(v + npix):
        nthreads = num_threads()
        n_chunks = max(1, min(4 * nthreads, v // 4096 + 1))
        tile_start, tile_list = fk.bin_tiles(
            rect, np.arange(v, dtype=np.int64), gx * gy, gx, n_chunks
        )
        n_work = min(gx * gy, 16 * nthreads)
        pix_count = np.zeros(npix, np.int64)
        pix_start = np.zeros(npix + 1, np.int64)
        none = np.zeros(1, np.int64)
        args = (mx, my, ca, cb, cc, op, tile_start, tile_list, width, height, n_work)
        list_pairs(*args, False, pix_start, none, pix_count)
        np.cumsum(pix_count, out=pix_start[1:])
        sid = np.empty(int(pix_start[-1]), np.int64)
        list_pairs(*args, True, pix_start, sid, pix_count)
    return np.repeat(np.arange(npix, dtype=np.int64), pix_count), sid


@njit(parallel=True)
def list_pairs(
    mx,
    my,
    ca,
    cb,
    cc,
    op,  # [V] float64, drawing order
    tile_start,
    tile_list,  # [T+1], [pairs] from bin_tiles (identity positions)
    width,
    height,
    n_work,
    write,
    pix_start,
    out_sid,  # [H*W+1] int64 (counts in, when write), [P] int64 out
    pix_count,  # [H*W] int64 out (counting pass)
):
    """Two passes over the tiles. With ``write=False`` count the pairs of each pixel into
    ``pix_count``; with ``write=True`` store each pair's splat index at
    ``pix_start[pixel] + k`` (k-th blend of that pixel), so pairs come grouped by pixel in
    increasing pixel order and front to back within a pixel."""
    gx = (width + TILE - 1) // TILE
    gy = (height + TILE - 1) // TILE
    n_tiles = gx * gy
    npx = TILE * TILE
    for wk in prange(n_work):
        tr = np.empty(npx)
        done = np.empty(npx, np.bool_)
        cnt = np.empty(npx, np.int64)
        for t in range(wk, n_tiles, n_work):
            x0 = (t % gx) * TILE
            y0 = (t // gx) * TILE
            tw = min(TILE, width - x0)
            th = min(TILE, height - y0)
            tr[:] = 1.0
            done[:] = False
            cnt[:] = 0
            alive = tw * th
            for e in range(tile_start[t], tile_start[t + 1]):
                s = tile_list[e]
                o = op[s]
                if o < ALPHA_MIN:
                    continue
                a, b, c = ca[s], cb[s], cc[s]
                lvl = math.log(o / ALPHA_MIN) + 1e-6
                cdet = a * c - b * b
                ex = math.sqrt(max(0.0, 2.0 * lvl * c / cdet)) * (1.0 + 1e-5) + 1e-4
                ey = math.sqrt(max(0.0, 2.0 * lvl * a / cdet)) * (1.0 + 1e-5) + 1e-4
                xa = fk.clamp_int(np.ceil(mx[s] - ex), x0, x0 + tw)
                xb = fk.clamp_int(np.floor(mx[s] + ex), x0 - 1, x0 + tw - 1)
                ya = fk.clamp_int(np.ceil(my[s] - ey), y0, y0 + th)
                yb = fk.clamp_int(np.floor(my[s] + ey), y0 - 1, y0 + th - 1)
                for py in range(ya, yb + 1):
                    dy = my[s] - py
                    for px in range(xa, xb + 1):
                        i = (py - y0) * TILE + (px - x0)
                        if done[i]:
                            continue
                        dx = mx[s] - px
                        power = -0.5 * (a * dx * dx + c * dy * dy) - b * dx * dy
                        if power > 0.0:
                            continue
                        al = min(ALPHA_MAX, o * math.exp(power))
                        if al < ALPHA_MIN:
                            continue
                        test_t = tr[i] * (1.0 - al)
                        if test_t < T_STOP:
                            done[i] = True
                            alive -= 1
                            continue
                        if write:
                            out_sid[pix_start[py * width + px] + cnt[i]] = s
                        cnt[i] += 1
                        tr[i] = test_t
                if alive == 0:
                    break
            if not write:
                for yy in range(th):
                    for xx in range(tw):
                        pix_count[(y0 + yy) * width + x0 + xx] = cnt[yy * TILE + xx]
