"""numba bookkeeping for the torch twin: which (pixel, splat) pairs blend, in what order.

The twin's discrete decisions (tile lists, the alpha >= 1/255 test, the early stop) carry no
gradient, so they are made here on detached values, quickly; the twin then recomputes alpha
and transmittance on the listed pairs with autograd. Blending rules are the reference ones
(DESIGN.md "Renderer"), evaluated directly (one ``exp`` per candidate pixel).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit, prange
from .common import ALPHA_MAX, ALPHA_MIN, T_STOP, TILE


@njit(parallel=True)
def list_pairs(
    mx, my, ca, cb, cc, op,  # [V] float64, drawing order
    tile_start, tile_list,  # [T+1], [pairs] from bin_tiles (identity positions)
    width, height, n_work, write,
    pix_start, out_sid,  # [H*W+1] int64 (counts in, when write), [P] int64 out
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
                xa = max(x0, int(math.ceil(mx[s] - ex)))
                xb = min(x0 + tw - 1, int(math.floor(mx[s] + ex)))
                ya = max(y0, int(math.ceil(my[s] - ey)))
                yb = min(y0 + th - 1, int(math.floor(my[s] + ey)))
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
