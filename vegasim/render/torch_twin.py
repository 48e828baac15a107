"""A differentiable torch twin of the rasterizer.

Same semantics as the fast path and the oracle (docs/architecture.md, "Renderer semantics"), with the values that
carry gradients computed by torch tensor operations, so that autograd gives gradients with
respect to means, scales, rotations, opacities and colours or SH coefficients. The
encoder's dynamicity uses it at reduced resolution on scenes where most Gaussians are
off-screen or small, so it works on *pixel-splat pairs* rather than on dense tiles:

1. under ``no_grad``, decide which Gaussians the rasterizer draws (in front of the near
   plane, non-empty tile rectangle) and in what order;
2. preprocess the drawn ones with gradients (EWA covariance, conic, 2D mean, SH colour),
   written element-wise;
3. under ``no_grad``, list the (pixel, splat) pairs that blend: the candidate pixels of each
   splat (its tight ``alpha >= 1/255`` box inside its tile rectangle), the reference tests,
   the per-pixel early stop; grouped by pixel, front to back within a pixel;
4. recompute alpha on those pairs *with* gradients, form the exclusive transmittance
   ``T_i = exp(Σ_{j<i} log(1 - α_j))`` per pixel by a segmented cumulative sum in float64,
   and accumulate ``Σ α_i T_i c_i + T_final · background`` with ``index_add``.

The discrete steps 1 and 3 run in the numba kernels by default (``pairs="numba"``, on
detached values: fast) or in torch tensor operations (``pairs="torch"``: slower, kept as an
independent check; the tests compare both with the oracle and with each other).

The discrete choices (culling, tile rectangles, the alpha threshold, the early stop) are
piecewise constant, so leaving them out of the graph gives the true gradient almost
everywhere. Two places differ from the CUDA backward on purpose: the ``min(0.99, ·)`` clamp
and the x/z, y/z clamp of the Jacobian pass zero gradient where they are active (they are
flat there), as autograd computes them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..camera import Camera
from ..gaussians import Gaussians
from .common import (
    ALPHA_MAX,
    ALPHA_MIN,
    COV2D_BLUR,
    FOV_CLAMP,
    LAMBDA_FLOOR,
    NEAR_Z,
    T_STOP,
    TILE,
    RenderOutput,
    camera_consts,
    check_inputs,
    check_order,
    eval_sh,
    scale_cap,
)

_CHUNK = 1 << 21  # candidate pixel-splat pairs evaluated at once (bounds peak memory)


def _segment_starts(pix):  # [P] sorted -> [P] index of each pair's segment start
    import torch

    p = pix.shape[0]
    first = torch.ones(p, dtype=torch.bool)
    if p > 1:
        first[1:] = pix[1:] != pix[:-1]
    pos = torch.arange(p)
    starts = torch.where(first, pos, torch.zeros_like(pos))
    return torch.cummax(starts, 0).values


def _pairs_numba(mx, my, ca, cb, cc, op, rect, w, h):  # [V] x6, [V, 4] tiles
    """The blending pairs listed by the numba kernel: (pixel [P], splat [P]) grouped by
    pixel in increasing order, front to back within a pixel."""
    import torch

    from . import _twin_kernels as tk

    mx_, my_, ca_, cb_, cc_, op_ = (
        np.ascontiguousarray(x.numpy(), dtype=np.float64) for x in (mx, my, ca, cb, cc, op)
    )
    rect32 = np.ascontiguousarray(rect.numpy(), dtype=np.int32)
    pix, sid = tk.blend_pairs(mx_, my_, ca_, cb_, cc_, op_, rect32, w, h)
    return torch.from_numpy(pix), torch.from_numpy(sid)


def _pairs_torch(mxd, myd, cad, cbd, ccd, opd, rect, w, h):  # [V] x6, [V, 4] tiles
    """The same listing as :func:`_pairs_numba` in torch tensor operations (slower; kept
    as an independent check of the kernel)."""
    import torch

    dt = mxd.dtype
    x0, y0, x1, y1 = rect.unbind(1)
    lvl = torch.log(torch.clamp(opd, min=1e-30) / ALPHA_MIN) + 1e-6
    cdet = cad * ccd - cbd * cbd
    ex = torch.sqrt(torch.clamp(2.0 * lvl * ccd / cdet, min=0.0)) * (1 + 1e-5) + 1e-4
    ey = torch.sqrt(torch.clamp(2.0 * lvl * cad / cdet, min=0.0)) * (1 + 1e-5) + 1e-4
    # Clamped to the image in float before the conversion (a float beyond int64 has no
    # defined conversion).
    px_lo = torch.maximum(torch.ceil(mxd - ex), x0 * TILE).clamp(max=w).long()
    px_hi = (
        torch.minimum(torch.floor(mxd + ex), torch.clamp(x1 * TILE, max=w) - 1).clamp(min=-1).long()
    )
    py_lo = torch.maximum(torch.ceil(myd - ey), y0 * TILE).clamp(max=h).long()
    py_hi = (
        torch.minimum(torch.floor(myd + ey), torch.clamp(y1 * TILE, max=h) - 1).clamp(min=-1).long()
    )
    nxp = torch.clamp(px_hi - px_lo + 1, min=0)
    nyp = torch.clamp(py_hi - py_lo + 1, min=0)
    counts = torch.where(opd >= ALPHA_MIN, nxp * nyp, torch.zeros_like(nxp))
    ends = torch.cumsum(counts, 0)
    pix_parts, sid_parts, al_parts = [], [], []
    v = counts.shape[0]
    s0 = 0
    while s0 < v:
        # Splats s0..s1-1 with at most _CHUNK candidates (at least one splat).
        base = ends[s0 - 1].item() if s0 else 0
        s1 = int(torch.searchsorted(ends, base + _CHUNK, right=True).item())
        s1 = min(v, max(s1, s0 + 1))
        total = int(counts[s0:s1].sum().item())
        if total:
            sid = torch.repeat_interleave(torch.arange(s0, s1), counts[s0:s1])
            local = torch.arange(total) - (ends[sid] - counts[sid] - base)
            ppx = px_lo[sid] + local % nxp[sid]
            ppy = py_lo[sid] + local // nxp[sid]
            dx = mxd[sid] - ppx.to(dt)
            dy = myd[sid] - ppy.to(dt)
            power = -0.5 * (cad[sid] * dx * dx + ccd[sid] * dy * dy) - cbd[sid] * dx * dy
            alpha = torch.clamp(opd[sid] * torch.exp(power), max=ALPHA_MAX)
            ok = (power <= 0) & (alpha >= ALPHA_MIN)
            pix_parts.append((ppy * w + ppx)[ok])
            sid_parts.append(sid[ok])
            al_parts.append(alpha[ok])
        s0 = s1
    if not pix_parts:
        e = torch.zeros(0, dtype=torch.long)
        return e, e.clone()
    pix, sid, alpha = torch.cat(pix_parts), torch.cat(sid_parts), torch.cat(al_parts)
    # Candidates were generated in drawing order, so a stable sort by pixel keeps each
    # pixel's splats front to back.
    perm = torch.sort(pix, stable=True).indices
    pix, sid, alpha = pix[perm], sid[perm], alpha[perm]
    starts = _segment_starts(pix)
    la = torch.log1p(-alpha.double())
    incl = torch.cumsum(la, 0)
    incl = incl - (incl[starts] - la[starts])
    live = incl >= math.log(T_STOP)  # T·(1 - α) < 1e-4 stops the pixel, this splat too
    return pix[live], sid[live]


def _project(means, quats, scales, cam, wv, campos):  # [S,3] [S,4] [S,3], [3,3] [3] tensors
    """preprocessCUDA up to the 2D covariance, differentiable, written element-wise (torch's
    batched 3x3 products are slow on the CPU). Returns view depth ``tz``, the 2D mean
    ``mx, my`` and the blurred 2D covariance ``a, b, c`` ([[a, b], [b, c]]), each [S].
    Scales are capped at ``scale_cap * tz`` as in the other backends (the gradient of a
    capped scale goes to the cap, i.e. to the depth)."""
    import torch

    d = means - campos
    tx = d @ wv[0]
    ty = d @ wv[1]
    tz = d @ wv[2]
    q = quats / quats.norm(dim=1, keepdim=True)
    qw, qx, qy, qz = q.unbind(1)
    lim = (scale_cap(cam.fx, cam.fy, cam.tan_fovx, cam.tan_fovy) * tz)[:, None]
    s0, s1, s2 = torch.clamp(scales, -lim, lim).unbind(1)
    # M = R S (rows of R scaled per column), Sigma = M M^T.
    m = [
        [(1 - 2 * (qy * qy + qz * qz)) * s0, 2 * (qx * qy - qw * qz) * s1, 2 * (qx * qz + qw * qy) * s2],
        [2 * (qx * qy + qw * qz) * s0, (1 - 2 * (qx * qx + qz * qz)) * s1, 2 * (qy * qz - qw * qx) * s2],
        [2 * (qx * qz - qw * qy) * s0, 2 * (qy * qz + qw * qx) * s1, (1 - 2 * (qx * qx + qy * qy)) * s2],
    ]  # fmt: skip

    def sig(i, j):
        return m[i][0] * m[j][0] + m[i][1] * m[j][1] + m[i][2] * m[j][2]

    v = {(i, j): sig(i, j) for i in range(3) for j in range(i, 3)}
    vv = [[v[(min(i, j), max(i, j))] for j in range(3)] for i in range(3)]
    limx, limy = FOV_CLAMP * cam.tan_fovx, FOV_CLAMP * cam.tan_fovy
    cx = torch.clamp(tx / tz, -limx, limx) * tz
    cy = torch.clamp(ty / tz, -limy, limy) * tz
    j00, j02 = cam.fx / tz, -cam.fx * cx / (tz * tz)
    j11, j12 = cam.fy / tz, -cam.fy * cy / (tz * tz)
    w = cam.world_to_view
    t0 = [j00 * float(w[0, k]) + j02 * float(w[2, k]) for k in range(3)]  # rows of J W
    t1 = [j11 * float(w[1, k]) + j12 * float(w[2, k]) for k in range(3)]
    u = [vv[k][0] * t0[0] + vv[k][1] * t0[1] + vv[k][2] * t0[2] for k in range(3)]
    uw = [vv[k][0] * t1[0] + vv[k][1] * t1[1] + vv[k][2] * t1[2] for k in range(3)]
    a = t0[0] * u[0] + t0[1] * u[1] + t0[2] * u[2] + COV2D_BLUR
    b = t0[0] * uw[0] + t0[1] * uw[1] + t0[2] * uw[2]
    c = t1[0] * uw[0] + t1[1] * uw[1] + t1[2] * uw[2] + COV2D_BLUR
    mx = cam.fx * tx / tz + cam.width / 2.0 - 0.5
    my = cam.fy * ty / tz + cam.height / 2.0 - 0.5
    return tz, mx, my, a, b, c


def _decide_torch(means, quats, scales, idx, cam, wv, campos, ordered):  # [N,..], [M]
    """Culling, tile rectangles and drawing order in torch: (Gaussian indices [V] in
    drawing order, rectangles [V, 4] in tiles as float)."""
    import torch

    tz0 = (means[idx] - campos) @ wv[2]
    idx = idx[tz0 > NEAR_Z]
    tz, mx, my, a, b, c = _project(means[idx], quats[idx], scales[idx], cam, wv, campos)
    det = a * c - b * b
    mid = 0.5 * (a + c)
    lam = mid + torch.sqrt(torch.clamp(mid * mid - det, min=LAMBDA_FLOOR))
    radius = torch.ceil(3.0 * torch.sqrt(lam))
    gx, gy = cam.grid
    # getRect; C's (int) truncates towards zero, then both ends are clamped at 0.
    rect = torch.stack(
        [
            torch.clamp(torch.trunc((mx - radius) / TILE), 0, gx),
            torch.clamp(torch.trunc((my - radius) / TILE), 0, gy),
            torch.clamp(torch.trunc((mx + radius + TILE - 1) / TILE), 0, gx),
            torch.clamp(torch.trunc((my + radius + TILE - 1) / TILE), 0, gy),
        ],
        1,
    )
    area = (rect[:, 2] - rect[:, 0]) * (rect[:, 3] - rect[:, 1])
    sel = torch.nonzero((det > 0) & (area > 0)).squeeze(1)
    if not ordered:  # stable by depth: equal depths keep index order
        sel = sel[torch.sort(tz[sel], stable=True).indices]
    return idx[sel], rect[sel].long()


def _decide_numba(means, quats, scales, idx, cam, ordered):  # numpy [N,..], [M]
    """The same decisions with the fast path's preprocess kernel (float64 geometry, float32
    depth keys sorted by a stable radix sort)."""
    import torch

    from . import _twin_kernels as tk

    drawn, rect = tk.drawn_in_order(means, quats, scales, idx, cam, ordered)
    return torch.from_numpy(drawn), torch.from_numpy(rect.astype(np.int64))


def _np32(x):  # tensor -> contiguous float32 numpy (detached)
    return np.ascontiguousarray(x.detach().numpy(), dtype=np.float32)


def _check_shapes(means, quats, scales, opacities, feats) -> None:
    """Shapes, and finite values (the rasterizer's geometry has no meaning for NaN or inf:
    one ``ValueError`` naming the array rather than a NaN image)."""
    import torch

    n = means.shape[0]
    want = {
        "means": (means, (n, 3)),
        "quats": (quats, (n, 4)),
        "scales": (scales, (n, 3)),
        "opacities": (opacities, (n,)),
    }
    for name, (t, shape) in want.items():
        if tuple(t.shape) != shape:
            raise ValueError(f"{name} has shape {tuple(t.shape)}, expected {shape}")
    ok = (feats.dim() == 2 and tuple(feats.shape) == (n, 3)) or (
        feats.dim() == 3
        and feats.shape[0] == n
        and feats.shape[2] == 3
        and feats.shape[1] in (1, 4, 9, 16)
    )
    if not ok:
        raise ValueError(
            f"colors_or_sh has shape {tuple(feats.shape)}, expected ({n}, 3) or ({n}, K, 3)"
        )
    with torch.no_grad():
        for name, t in (
            ("means", means),
            ("quats", quats),
            ("scales", scales),
            ("opacities", opacities),
            ("colors_or_sh", feats),
        ):
            if not bool(torch.isfinite(t).all()):
                raise ValueError(f"{name} is not finite")


def rasterize_torch(
    means,
    quats,
    scales,
    opacities,
    colors_or_sh,  # [N,3] [N,4] [N,3] [N] [N,3]|[N,K,3]
    camera: Camera,
    background: ArrayLike = (0.0, 0.0, 0.0),
    order=None,  # [M] int
    *,
    object_ids=None,  # [N] int, for the object map
    aux: bool = False,
    pairs: str = "numba",
) -> dict:
    """The full twin: a dict with ``image`` [H, W, 3] (a tensor in the dtype of ``means``,
    differentiable), and with ``aux`` also ``depth``, ``alpha`` [H, W] and ``object_map``
    [H, W] (int64, -1 where empty), plus ``stats`` as :class:`RenderOutput` has them.

    ``pairs`` picks who makes the discrete decisions (culling, drawing order, which pixel-
    splat pairs blend): ``"numba"`` (the fast kernels, on detached values) or ``"torch"``
    (tensor operations only; slower, an independent check)."""
    import torch

    if pairs not in ("numba", "torch"):
        raise ValueError(f"pairs must be 'numba' or 'torch', got {pairs!r}")
    t0 = time.perf_counter()
    dt = means.dtype
    n = means.shape[0]
    _check_shapes(means, quats, scales, opacities, colors_or_sh)
    order = check_order(None if order is None else np.asarray(order), n)
    cam = camera_consts(camera)
    h, w = cam.height, cam.width
    wv = torch.as_tensor(cam.world_to_view, dtype=dt)  # rows = camera axes in world
    campos = torch.as_tensor(cam.campos, dtype=dt)
    bg = torch.as_tensor(np.asarray(background, np.float64), dtype=dt)
    is_sh = colors_or_sh.dim() == 3
    ordered = order is not None
    idx = np.arange(n, dtype=np.int64) if order is None else np.asarray(order, np.int64)

    # -- which Gaussians are drawn, in what order (no gradients) ----------------------------
    with torch.no_grad():
        if pairs == "numba":
            gidx, rect = _decide_numba(_np32(means), _np32(quats), _np32(scales), idx, cam, ordered)
        else:
            gidx, rect = _decide_torch(
                means.detach(),
                quats.detach(),
                scales.detach(),
                torch.from_numpy(idx),
                cam,
                wv,
                campos,
                ordered,
            )
        tile_pairs = int(((rect[:, 2] - rect[:, 0]) * (rect[:, 3] - rect[:, 1])).sum().item())

    # -- differentiable preprocess of the drawn splats, in drawing order ---------------------
    tz_s, mx_s, my_s, a, b, c = _project(means[gidx], quats[gidx], scales[gidx], cam, wv, campos)
    det = a * c - b * b
    ca, cb, cc = c / det, -b / det, a / det
    op = opacities[gidx]
    if is_sh:
        d = means[gidx] - campos
        d = d / d.norm(dim=1, keepdim=True)
        rgb = torch.clamp(eval_sh(colors_or_sh[gidx], d) + 0.5, min=0.0)
    else:
        rgb = torch.clamp(colors_or_sh[gidx], min=0.0)
    t1 = time.perf_counter()

    # -- which pixel-splat pairs blend, front to back (no gradients) -------------------------
    with torch.no_grad():
        lister = _pairs_numba if pairs == "numba" else _pairs_torch
        pix, sid = lister(
            mx_s.detach(),
            my_s.detach(),
            ca.detach(),
            cb.detach(),
            cc.detach(),
            op.detach(),
            rect,
            w,
            h,
        )
        starts = _segment_starts(pix)
    t2 = time.perf_counter()

    # -- differentiable compositing on the surviving pairs ----------------------------------
    # One gather of every per-splat quantity (rows: mx, my, -A/2, -B, -C/2, opacity, rgb,
    # depth): index_select's backward is one index_add, far cheaper than one per tensor.
    per = torch.stack([mx_s, my_s, -0.5 * ca, -cb, -0.5 * cc, op, *rgb.unbind(1), tz_s], 0)
    gp = per.index_select(1, sid)  # [10, P]
    dx = gp[0] - (pix % w).to(dt)
    dy = gp[1] - (pix // w).to(dt)
    power = gp[2] * (dx * dx) + gp[3] * (dx * dy) + gp[4] * (dy * dy)
    alpha = torch.clamp(gp[5] * torch.exp(power), max=ALPHA_MAX)
    la = torch.log1p(-alpha).double()
    excl = torch.cumsum(la, 0) - la
    trans = torch.exp(excl - excl.index_select(0, starts)).to(dt)  # T before each splat
    wgt = alpha * trans
    npx = h * w
    img = torch.zeros(3, npx, dtype=dt).index_add(1, pix, wgt * gp[6:9])
    log_tf = torch.zeros(npx, dtype=torch.float64).index_add(0, pix, la)
    t_final = torch.exp(log_tf).to(dt)
    image = (img + t_final * bg[:, None]).T.reshape(h, w, 3)
    out: dict[str, Any] = {"image": image}
    if aux:
        out["depth"] = torch.zeros(npx, dtype=dt).index_add(0, pix, wgt * gp[9]).reshape(h, w)
        out["alpha"] = (1.0 - t_final).reshape(h, w)
        with torch.no_grad():
            wd = wgt.detach()
            best = torch.zeros(npx, dtype=dt).scatter_reduce(0, pix, wd, "amax", include_self=True)
            pos = torch.arange(pix.shape[0])
            big = pix.shape[0]
            cand = torch.where((wd == best[pix]) & (wd > 0), pos, torch.full_like(pos, big))
            first = torch.full((npx,), big, dtype=torch.long).scatter_reduce(0, pix, cand, "amin")
            objmap = torch.full((npx,), -1, dtype=torch.long)
            hit = first < big
            if object_ids is not None and bool(hit.any()):
                oid = torch.from_numpy(np.asarray(object_ids, dtype=np.int64))
                objmap[hit] = oid[gidx[sid[first[hit]]]]
            out["object_map"] = objmap.reshape(h, w)
    t3 = time.perf_counter()
    out["stats"] = {
        "n_drawn": int(gidx.shape[0]),
        "tile_pairs": tile_pairs,
        "blends": int(pix.shape[0]),
        "timings_ms": {
            "preprocess": (t1 - t0) * 1e3,
            "binning": (t2 - t1) * 1e3,
            "blend": (t3 - t2) * 1e3,
        },
    }
    return out


def render_torch(
    means,
    quats,
    scales,
    opacities,
    colors_or_sh,  # [N,3] [N,4] [N,3] [N] [N,3]|[N,K,3]
    camera: Camera,
    background: ArrayLike = (0.0, 0.0, 0.0),
    order=None,  # [M] int
):
    """Differentiable render: image tensor [H, W, 3] in the dtype of ``means``.

    ``colors_or_sh`` is per-Gaussian RGB [N, 3] (clamped at 0) or SH coefficients
    [N, K, 3] (K = 1, 4, 9, 16). Quaternions are normalised inside (w, x, y, z); scales are
    linear and opacities activated, as in :class:`~vegasim.gaussians.Gaussians`.
    """
    return rasterize_torch(
        means, quats, scales, opacities, colors_or_sh, camera, background, order
    )["image"]


def render_torch_output(
    gaussians: Gaussians,
    camera: Camera,
    *,
    colors: np.ndarray | None = None,  # [N, 3]
    order: np.ndarray | None = None,  # [M]
    background: Sequence[float] = (0.0, 0.0, 0.0),
    depth: bool = False,
    alpha: bool = False,
    object_map: bool = False,
) -> RenderOutput:
    """The twin behind :func:`vegasim.render.render`: no gradients, computed in float64 (a
    float32 2D covariance cancels for long thin splats hundreds of pixels long, where the
    other backends' float64 does not), returned as float32 like them."""
    import torch

    colors, order, bg = check_inputs(gaussians, colors, order, background)
    g = gaussians

    def f64(a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.asarray(a, np.float64))

    with torch.no_grad():
        feats = f64(colors if colors is not None else g.sh)
        out = rasterize_torch(
            f64(g.means),
            f64(g.quats),
            f64(g.scales),
            f64(g.opacities),
            feats,
            camera,
            bg,
            order,
            object_ids=g.object_ids,
            aux=depth or alpha or object_map,
        )
    return RenderOutput(
        image=out["image"].numpy().astype(np.float32),
        depth=out["depth"].numpy().astype(np.float32) if depth else None,
        alpha=out["alpha"].numpy().astype(np.float32) if alpha else None,
        object_map=out["object_map"].numpy().astype(np.int32) if object_map else None,
        stats=out["stats"],
    )
