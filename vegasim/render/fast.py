"""The fast CPU rasterizer: numba, parallel over tiles.

Pipeline (as the CUDA rasterizer's, on the CPU):

1. *preprocess* (parallel over Gaussians): cull, project, EWA covariance, conic, radius,
   tile rectangle, colour; one packed float64 record per Gaussian.
2. *binning*: a stable radix argsort of the float32 view depths of the drawn Gaussians (or
   the supplied order, filtered to the drawn ones), then a counting-sort fill of per-tile
   lists in that sequence, so every tile's list is already front to back.
3. *blend* (parallel over tiles): front-to-back alpha compositing with the reference
   thresholds. Each splat only visits the pixels of its tight ``alpha >= 1/255`` box inside
   the tile (the exact tests still decide every pixel), and a tile stops once every pixel
   in it has stopped.

Geometry and blending run in float64, so the result agrees with the float64 oracle to
rounding; the image is returned in float32.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from .._jit import num_threads, threads_for
from ..camera import Camera
from ..gaussians import Gaussians
from . import _fast_kernels as k
from .common import TILE, CameraConsts, RenderOutput, camera_consts, check_inputs


def render_fast(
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
    """Render with the numba path (same arguments as :func:`vegasim.render.render`)."""
    colors, order, bg = check_inputs(gaussians, colors, order, background)
    cam = camera_consts(camera)
    g = gaussians
    with threads_for(g.n + camera.width * camera.height):
        return _render(g, cam, colors, order, bg, depth, alpha, object_map)


def _render(
    g: Gaussians, cam: CameraConsts, colors: np.ndarray | None, order: np.ndarray | None,
    bg: np.ndarray, depth: bool, alpha: bool, object_map: bool,
) -> RenderOutput:
    t0 = time.perf_counter()
    idx = np.arange(g.n, dtype=np.int64) if order is None else order
    m = idx.shape[0]
    packed = np.empty((m, k.PACK), np.float64)
    rect = np.empty((m, 4), np.int32)
    depth32 = np.empty(m, np.float32)
    use_colors = colors is not None
    k.preprocess(
        g.means, g.quats, g.scales, g.opacities, g.sh,
        colors if use_colors else np.zeros((1, 3), np.float32), use_colors, idx,
        cam.world_to_view, cam.translation, cam.campos, cam.fx, cam.fy,
        cam.width, cam.height, cam.tan_fovx, cam.tan_fovy,
        packed, rect, depth32,
    )
    area = (rect[:, 2] - rect[:, 0]).astype(np.int64) * (rect[:, 3] - rect[:, 1])
    drawn = np.flatnonzero(area > 0)
    t1 = time.perf_counter()

    if order is None and drawn.size:
        seq = drawn[k.radix_argsort_f32(np.ascontiguousarray(depth32[drawn]))]
    else:
        seq = drawn  # the supplied sequence, less what the rasterizer culls
    rect_s = np.ascontiguousarray(rect[seq])
    gx, gy = cam.grid
    pos = k.tile_major_layout(rect_s, gx * gy, gx)
    packed_s, obj_s = k.gather_layout(packed, seq, pos, g.object_ids, idx)
    n_chunks = max(1, min(4 * num_threads(), seq.size // 4096 + 1))
    tile_start, tile_list = k.bin_tiles(rect_s, pos, gx * gy, gx, n_chunks)
    t2 = time.perf_counter()

    h, w = cam.height, cam.width
    image = np.empty((h, w, 3), np.float32)
    out_depth = np.empty((h, w) if depth else (1, 1), np.float32)
    out_alpha = np.empty((h, w) if alpha else (1, 1), np.float32)
    out_obj = np.empty((h, w) if object_map else (1, 1), np.int32)
    n_work = min(gx * gy, 16 * num_threads())
    n_blends = np.zeros(n_work, np.int64)
    k.blend(
        packed_s, obj_s, tile_start, tile_list, w, h, bg, n_work,
        depth, alpha, object_map, image, out_depth, out_alpha, out_obj, n_blends,
    )
    t3 = time.perf_counter()
    return RenderOutput(
        image=image,
        depth=out_depth if depth else None,
        alpha=out_alpha if alpha else None,
        object_map=out_obj if object_map else None,
        stats={
            "n_drawn": int(seq.size),
            "tile_pairs": int(tile_list.size),
            "blends": int(n_blends.sum()),
            "timings_ms": {
                "preprocess": (t1 - t0) * 1e3,
                "binning": (t2 - t1) * 1e3,
                "blend": (t3 - t2) * 1e3,
            },
        },
    )


def warm_up() -> None:
    """Compile (or load from the cache) every kernel on a tiny scene."""
    rng = np.random.default_rng(0)
    n = 8
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    g = Gaussians(
        rng.normal(size=(n, 3)) * 0.2 + [0, 0, 3], q, np.full((n, 3), 0.1), np.full(n, 0.5),
        rng.normal(size=(n, 16, 3)) * 0.1, np.zeros(n, np.int32),
    )
    cam = Camera.look_at((0, 0, 0), (0, 0, 1), width=2 * TILE, height=TILE)
    render_fast(g, cam, depth=True, alpha=True, object_map=True)
