"""Brute-force float64 reference rasterizer: the oracle that the fast path and the torch twin
are tested against.

It follows ``forward.cu`` of graphdeco-inria/diff-gaussian-rasterization line by line, one
Gaussian at a time, and is written to be read rather than to be fast: use it on small images
(up to a few hundred pixels across and a few thousand Gaussians).

Blending loops over Gaussians front to back and updates every pixel of the Gaussian's tile
rectangle at once; since pixels are independent this is the same as the CUDA kernel's
per-pixel loop, early stop included (a pixel that stopped is marked done and never changes
again).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from ..camera import Camera, quat_to_rotmat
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
    eval_sh,
    scale_cap,
    tile_rect,
)


def _project_one(mean, quat, scale, cam) -> dict | None:  # [3], [4], [3]
    """preprocessCUDA for one Gaussian in float64; None where the CUDA code returns early.
    Scales are capped at ``scale_cap * z`` (:data:`~vegasim.render.common.SCALE_PX_MAX`)."""
    t = cam.world_to_view @ mean + cam.translation
    if t[2] <= NEAR_Z:
        return None
    rot = quat_to_rotmat(quat)  # normalises the quaternion
    cap = scale_cap(cam.fx, cam.fy, cam.tan_fovx, cam.tan_fovy) * t[2]
    m = rot @ np.diag(np.minimum(scale, cap))
    sigma = m @ m.T  # R S S^T R^T
    limx, limy = FOV_CLAMP * cam.tan_fovx, FOV_CLAMP * cam.tan_fovy
    tz = t[2]
    tx = min(limx, max(-limx, t[0] / tz)) * tz
    ty = min(limy, max(-limy, t[1] / tz)) * tz
    jac = np.array(
        [
            [cam.fx / tz, 0.0, -cam.fx * tx / (tz * tz)],
            [0.0, cam.fy / tz, -cam.fy * ty / (tz * tz)],
        ]
    )
    tm = jac @ cam.world_to_view
    cov = tm @ sigma @ tm.T
    a, b, c = cov[0, 0] + COV2D_BLUR, cov[0, 1], cov[1, 1] + COV2D_BLUR
    det = a * c - b * b
    if det <= 0.0:  # only rounding gets here (det >= 0.09 in exact arithmetic)
        return None
    conic = (c / det, -b / det, a / det)
    mid = 0.5 * (a + c)
    lam1 = mid + math.sqrt(max(LAMBDA_FLOOR, mid * mid - det))
    lam2 = mid - math.sqrt(max(LAMBDA_FLOOR, mid * mid - det))
    radius = math.ceil(3.0 * math.sqrt(max(lam1, lam2)))
    # ndc2Pix with a centred principal point: fx x/z + W/2 - 0.5 (pixel i is evaluated at i).
    # A huge focal length can take it to +-inf: far off-screen, which tile_rect culls.
    with np.errstate(over="ignore"):
        mx = cam.fx * t[0] / tz + cam.width / 2.0 - 0.5
        my = cam.fy * t[1] / tz + cam.height / 2.0 - 0.5
    rect = tile_rect(mx, my, radius, cam.grid)
    if (rect[2] - rect[0]) * (rect[3] - rect[1]) == 0:
        return None
    return {"depth": tz, "mean2d": (mx, my), "conic": conic, "rect": rect}


def render_oracle(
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
    """Render with the reference semantics in float64 (same arguments as
    :func:`vegasim.render.render`)."""
    colors, order, bg = check_inputs(gaussians, colors, order, background)
    cam = camera_consts(camera)
    t0 = time.perf_counter()
    g = gaussians
    means = g.means.astype(np.float64)
    candidates = np.arange(g.n) if order is None else order
    projected = []
    for i in candidates:
        p = _project_one(
            means[i], g.quats[i].astype(np.float64), g.scales[i].astype(np.float64), cam
        )
        if p is not None:
            p["index"] = int(i)
            projected.append(p)
    # Colours: SH along the direction from the camera centre to the mean, +0.5, clamped at 0.
    idx = np.array([p["index"] for p in projected], dtype=np.int64)
    if colors is not None:
        rgb = np.maximum(colors[idx].astype(np.float64), 0.0)
    else:
        d = means[idx] - cam.campos
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        rgb = np.maximum(eval_sh(g.sh[idx].astype(np.float64), d) + 0.5, 0.0)
    if order is None:
        # Stable by depth: equal depths keep index order, as the CUDA radix sort does.
        seq = sorted(range(len(projected)), key=lambda k: projected[k]["depth"])
    else:
        seq = list(range(len(projected)))
    t1 = time.perf_counter()

    h, w = cam.height, cam.width
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.zeros((h, w, 3))
    trans = np.ones((h, w))
    done = np.zeros((h, w), dtype=bool)
    acc_depth = np.zeros((h, w))
    best_w = np.zeros((h, w))
    best_obj = np.full((h, w), -1, dtype=np.int32)
    tile_pairs = 0
    blends = 0
    for k in seq:
        p = projected[k]
        x0, y0, x1, y1 = p["rect"]
        tile_pairs += (x1 - x0) * (y1 - y0)
        # Only the pixels of the tiles in the rectangle ever see this Gaussian.
        sl = (slice(y0 * TILE, min(h, y1 * TILE)), slice(x0 * TILE, min(w, x1 * TILE)))
        dx = p["mean2d"][0] - xs[sl]
        dy = p["mean2d"][1] - ys[sl]
        ca, cb, cc = p["conic"]
        power = -0.5 * (ca * dx * dx + cc * dy * dy) - cb * dx * dy
        a = np.minimum(ALPHA_MAX, g.opacities[p["index"]] * np.exp(np.minimum(power, 0.0)))
        live = (power <= 0.0) & (a >= ALPHA_MIN) & ~done[sl]
        test_t = trans[sl] * (1.0 - a)
        stop = live & (test_t < T_STOP)
        done[sl] |= stop
        draw = live & ~stop
        blends += int(draw.sum())
        wgt = np.where(draw, a * trans[sl], 0.0)
        img[sl] += wgt[..., None] * rgb[k]
        acc_depth[sl] += wgt * p["depth"]
        better = wgt > best_w[sl]
        best_w[sl] = np.where(better, wgt, best_w[sl])
        best_obj[sl] = np.where(better, g.object_ids[p["index"]], best_obj[sl])
        trans[sl] = np.where(draw, test_t, trans[sl])
    img += trans[..., None] * bg
    t2 = time.perf_counter()
    return RenderOutput(
        image=img.astype(np.float32),
        depth=acc_depth.astype(np.float32) if depth else None,
        alpha=(1.0 - trans).astype(np.float32) if alpha else None,
        object_map=best_obj if object_map else None,
        stats={
            "n_drawn": len(projected),
            "tile_pairs": int(tile_pairs),
            "blends": blends,
            "timings_ms": {"preprocess": (t1 - t0) * 1e3, "binning": 0.0, "blend": (t2 - t1) * 1e3},
        },
    )
