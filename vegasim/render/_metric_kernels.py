"""numba kernels of the fused quality metrics (see :func:`vegasim.render.metrics.score`).

One parallel loop over image rows computes, per row, the squared error (PSNR), CIEDE2000 ΔE
(mean) and the SSIM map's sum over the row's valid interior, into per-row arrays; the caller
sums those rows in a fixed order, so a result does not depend on how many threads ran.
Nothing is compiled with ``fastmath``: LLVM may then neither reorder a floating-point sum nor
fuse a multiply and an add, so a vectorised loop gives the same bits as a scalar one, and the
kernels give the same bits for every numba target on one machine (``NUMBA_CPU_NAME=haswell``
or the host's). What may still differ between machines is the last bit of libm's ``pow``,
``exp``, ``sin`` and ``atan2`` (glibc picks an FMA or a plain variant by CPU), a relative
1e-15 in any result.

SSIM follows scikit-image's ``structural_similarity`` step by step (see
:mod:`vegasim.render.metrics`): the same float64 Gaussian weights, filtered along rows first
and columns second with SciPy's order of operations for a symmetric kernel (centre tap, then
tap pairs from the outermost in), the same formula for the SSIM map, averaged over the
interior that scikit-image crops to (``r`` pixels off every side, where ``2 r + 1`` is the
window). The window of an interior pixel never reaches past the image, so SciPy's reflected
border never enters the mean and is not computed.

ΔE is :mod:`._lab_kernels` (sRGB to CIE Lab, CIEDE2000, scalar and row-vectorised).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit, prange
from ._lab_kernels import ciede2000, ciede2000_row, clip01, lab_row


@njit(error_model="numpy")
def _sym(w, c, m5, p5, m4, p4, m3, p3, m2, p2, m1, p1):
    """SciPy's ``correlate1d`` at one point for a symmetric 11-tap kernel (``w``: its first
    six taps, the last the centre): the centre tap first, then the pairs of taps from the
    outermost in, its order of operations."""
    s = c * w[5]
    s += (m5 + p5) * w[0]
    s += (m4 + p4) * w[1]
    s += (m3 + p3) * w[2]
    s += (m2 + p2) * w[3]
    s += (m1 + p1) * w[4]
    return s


@njit(error_model="numpy")
def _cols(v, w, t):
    """The 11-tap filter along a row of interleaved RGB ``v``, centred on element t + 15."""
    return _sym(
        w,
        v[t + 15],
        v[t],
        v[t + 30],
        v[t + 3],
        v[t + 27],
        v[t + 6],
        v[t + 24],
        v[t + 9],
        v[t + 21],
        v[t + 12],
        v[t + 18],
    )


@njit(error_model="numpy")
def _sym_prod(
    w,
    a0,
    am5,
    ap5,
    am4,
    ap4,
    am3,
    ap3,
    am2,
    ap2,
    am1,
    ap1,
    b0,
    bm5,
    bp5,
    bm4,
    bp4,
    bm3,
    bp3,
    bm2,
    bp2,
    bm1,
    bp1,
):
    """:func:`_sym` of the tap-by-tap products of two columns (``a`` and ``b``: centre, then
    the pairs from the outermost in): the window sums of x², y² and x·y."""
    return _sym(
        w,
        a0 * b0,
        am5 * bm5,
        ap5 * bp5,
        am4 * bm4,
        ap4 * bp4,
        am3 * bm3,
        ap3 * bp3,
        am2 * bm2,
        ap2 * bp2,
        am1 * bm1,
        ap1 * bp1,
    )


# The kernels index rows through 1-D views and columns from 0 up: numba then emits no
# negative-index fix-ups, and LLVM vectorises the filter loops (error_model="numpy" drops the
# zero-division checks that kept it from vectorising a division).


# The row passes are functions of their own, called once per row: written inline in a
# kernel's parallel row loop, LLVM no longer vectorises their loops.
@njit(error_model="numpy")
def _moments_row(y, i, w, mean, var):
    """Row ``i`` of the local means and variances of ``y`` [H, W*3] over the interior: down
    the columns first (SciPy's axis 0), then along the row."""
    w3 = y.shape[1]
    yr = y[i]
    ym5, ym4, ym3, ym2, ym1 = y[i - 5], y[i - 4], y[i - 3], y[i - 2], y[i - 1]
    yp5, yp4, yp3, yp2, yp1 = y[i + 5], y[i + 4], y[i + 3], y[i + 2], y[i + 1]
    vy = np.empty(w3)
    vyy = np.empty(w3)
    for t in range(w3):
        bm5, bm4, bm3, bm2, bm1 = ym5[t], ym4[t], ym3[t], ym2[t], ym1[t]
        bp5, bp4, bp3, bp2, bp1 = yp5[t], yp4[t], yp3[t], yp2[t], yp1[t]
        b0 = yr[t]
        b = (b0, bm5, bp5, bm4, bp4, bm3, bp3, bm2, bp2, bm1, bp1)
        vy[t] = _sym(w, *b)
        vyy[t] = _sym_prod(w, *b, *b)
    for to in range(w3 - 30):
        uy = _cols(vy, w, to)
        mean[to] = uy
        var[to] = _cols(vyy, w, to) - uy * uy


@njit(error_model="numpy")
def _ssim_row(x, y, i, mu, va, w, c1, c2, s_map):
    """Row ``i`` of the SSIM map of ``x`` against ``y`` (both [H, W*3]; x clipped here) over
    the interior, given y's local means ``mu`` and variances ``va`` there."""
    w3 = y.shape[1]
    xr, yr = x[i], y[i]
    xm5, xm4, xm3, xm2, xm1 = x[i - 5], x[i - 4], x[i - 3], x[i - 2], x[i - 1]
    xp5, xp4, xp3, xp2, xp1 = x[i + 5], x[i + 4], x[i + 3], x[i + 2], x[i + 1]
    ym5, ym4, ym3, ym2, ym1 = y[i - 5], y[i - 4], y[i - 3], y[i - 2], y[i - 1]
    yp5, yp4, yp3, yp2, yp1 = y[i + 5], y[i + 4], y[i + 3], y[i + 2], y[i + 1]
    vx = np.empty(w3)
    vxx = np.empty(w3)
    vxy = np.empty(w3)
    for t in range(w3):
        am5, am4, am3, am2, am1 = (
            clip01(xm5[t]),
            clip01(xm4[t]),
            clip01(xm3[t]),
            clip01(xm2[t]),
            clip01(xm1[t]),
        )
        ap5, ap4, ap3, ap2, ap1 = (
            clip01(xp5[t]),
            clip01(xp4[t]),
            clip01(xp3[t]),
            clip01(xp2[t]),
            clip01(xp1[t]),
        )
        a0 = clip01(xr[t])
        bm5, bm4, bm3, bm2, bm1 = ym5[t], ym4[t], ym3[t], ym2[t], ym1[t]
        bp5, bp4, bp3, bp2, bp1 = yp5[t], yp4[t], yp3[t], yp2[t], yp1[t]
        b0 = yr[t]
        a = (a0, am5, ap5, am4, ap4, am3, ap3, am2, ap2, am1, ap1)
        b = (b0, bm5, bp5, bm4, bp4, bm3, bp3, bm2, bp2, bm1, bp1)
        vx[t] = _sym(w, *a)
        vxx[t] = _sym_prod(w, *a, *a)
        vxy[t] = _sym_prod(w, *a, *b)
    for to in range(w3 - 30):
        ux = _cols(vx, w, to)
        uy = mu[to]
        # scikit-image's expressions, in its order of operations
        a_1 = 2.0 * ux * uy + c1
        a_2 = 2.0 * (_cols(vxy, w, to) - ux * uy) + c2
        b_1 = ux * ux + uy * uy + c1
        b_2 = (_cols(vxx, w, to) - ux * ux) + va[to] + c2
        s_map[to] = (a_1 * a_2) / (b_1 * b_2)


@njit(parallel=True, error_model="numpy")
def reference_terms(y, w11, mean, var, lab_out):
    """A clipped float64 reference ``y`` [H, W*3] -> its SSIM local means and variances over
    the interior (``mean``, ``var`` [H - 10, (W - 10)*3], 11-tap window ``w11``) and its Lab
    and chroma per pixel (``lab_out`` [H, 4, W]: L, a, b, hypot(a, b), planes per row, so
    that the ΔE loop reads each contiguously and vectorises)."""
    h, w3 = y.shape
    w = (w11[0], w11[1], w11[2], w11[3], w11[4], w11[5])
    for i in prange(h):
        yr = y[i]
        lab_row(yr, lab_out[i, 0], lab_out[i, 1], lab_out[i, 2])
        la, lb, lc = lab_out[i, 1], lab_out[i, 2], lab_out[i, 3]
        for j in range(w3 // 3):
            lc[j] = math.sqrt(la[j] * la[j] + lb[j] * lb[j])
        if i < 5 or i >= h - 5:
            continue
        _moments_row(y, i, w, mean[i - 5], var[i - 5])


@njit(parallel=True, error_model="numpy")
def image_lab(x, lab_out):
    """An image ``x`` [H, W*3] (any float, clipped here) -> its Lab planes ``lab_out``
    [H, 3, W] (L, a, b per row): the image's own term of ΔE, computed once however many
    references the image is scored against."""
    for i in prange(x.shape[0]):
        lab_row(x[i], lab_out[i, 0], lab_out[i, 1], lab_out[i, 2])


@njit(parallel=True, error_model="numpy")
def score_rows(x, y, mean, var, lab_y, lab_x, w11, c1, c2, sse, de_sum, ssim_sum, err_map, de_map):
    """Image ``x`` [H, W*3] (any float, clipped here; its Lab ``lab_x`` from
    :func:`image_lab`) against a reference (``y`` and its terms from :func:`reference_terms`):
    per row, the sum of squared errors ``sse[i]``, of ΔE ``de_sum[i]`` and, for interior rows,
    of the SSIM map per channel ``ssim_sum[i - 5, c]``. ``err_map`` / ``de_map`` [H, W] get
    the per-pixel mean squared error and ΔE when they are not empty."""
    h, w3 = y.shape
    wo3 = w3 - 30
    w = (w11[0], w11[1], w11[2], w11[3], w11[4], w11[5])
    maps = err_map.shape[0] > 0
    for i in prange(h):
        xr, yr, ly, lx = x[i], y[i], lab_y[i], lab_x[i]
        wd = w3 // 3
        l1, a1, b1 = lx[0], lx[1], lx[2]
        de = np.empty(wd)
        redo = np.empty(wd, np.bool_)
        ciede2000_row(l1, a1, b1, ly, de, redo)
        row_sse = 0.0
        for j in range(wd):
            d0 = clip01(xr[3 * j]) - yr[3 * j]
            d1 = clip01(xr[3 * j + 1]) - yr[3 * j + 1]
            d2 = clip01(xr[3 * j + 2]) - yr[3 * j + 2]
            e = d0 * d0 + d1 * d1 + d2 * d2
            row_sse += e
            if maps:
                err_map[i, j] = e / 3.0
        row_de = 0.0
        for j in range(wd):
            if redo[j]:
                de[j] = ciede2000(l1[j], a1[j], b1[j], ly[0, j], ly[1, j], ly[2, j], ly[3, j])
            row_de += de[j]
            if maps:
                de_map[i, j] = de[j]
        sse[i] = row_sse
        de_sum[i] = row_de
        if i < 5 or i >= h - 5:
            continue
        s_map = np.empty(wo3)
        _ssim_row(x, y, i, mean[i - 5], var[i - 5], w, c1, c2, s_map)
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for jo in range(wo3 // 3):
            s0 += s_map[3 * jo]
            s1 += s_map[3 * jo + 1]
            s2 += s_map[3 * jo + 2]
        ssim_sum[i - 5, 0] = s0
        ssim_sum[i - 5, 1] = s1
        ssim_sum[i - 5, 2] = s2


@njit(parallel=True, error_model="numpy")
def tile_sse(x, y, tiles, tile, out):
    """Per ``tile`` x ``tile`` block [gy, gx] of the image where ``tiles`` is set, the
    squared error between ``x`` and ``y`` [H, W, 3], both clipped to [0, 1], summed in
    float64 over its pixels and channels (row by row, channels innermost) into ``out``
    [gy, gx]; the other blocks of ``out`` are left as they are. Parallel over blocks."""
    h, w = y.shape[0], y.shape[1]
    gy, gx = tiles.shape
    for t in prange(gy * gx):
        ty = t // gx
        tx = t - ty * gx
        if not tiles[ty, tx]:
            continue
        s = 0.0
        for i in range(ty * tile, min(h, ty * tile + tile)):
            for j in range(tx * tile, min(w, tx * tile + tile)):
                for c in range(3):
                    d = clip01(x[i, j, c]) - clip01(y[i, j, c])
                    s += d * d
        out[ty, tx] = s
