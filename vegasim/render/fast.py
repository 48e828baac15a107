"""The fast CPU rasterizer: numba, parallel over tiles.

Pipeline (as the CUDA rasterizer's, on the CPU):

1. *preprocess* (parallel over Gaussians): cull, project, EWA covariance, conic, radius,
   tile rectangle, colour, in float64; one 64-byte record per drawn Gaussian, and the part
   of its tile rectangle that its ``alpha >= 1/255`` box reaches (the tiles it is binned to).
2. *binning*: a stable radix argsort of the float32 view depths of the binned Gaussians (or
   the supplied order, filtered to them), the records gathered grouped by the tile of their
   rectangle's corner, then a counting-sort fill of per-tile lists in drawing order, so
   every tile's list is already front to back.
3. *blend* (parallel over tiles): front-to-back alpha compositing with the reference
   thresholds, in float32 vector code. Each splat only visits the rows of its tight
   ``alpha >= 1/255`` box inside the tile, and of each row the 8-pixel half or the whole
   16 that the box reaches (the exact per-pixel tests still decide every pixel); a tile
   stops once every pixel in it has stopped.

The image agrees with the float64 oracle to float32 rounding (tests/test_render_fast.py
holds it to that); the stats (drawn Gaussians, tile pairs) are the oracle's exactly.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .._jit import num_threads, threads_for
from ..camera import Camera
from ..gaussians import Gaussians
from . import _blend_kernels as bk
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
    tiles: np.ndarray | None = None,  # [gy, gx] bool
) -> RenderOutput:
    """Render with the numba path (same arguments as :func:`vegasim.render.render`).

    ``tiles``: blend only these tiles of the image's grid (``Camera.grid``, row-major); the
    others are left as background. A tile blended is bit for bit the tile of the whole
    image, since each tile composites its own list alone."""
    colors, order, bg = check_inputs(gaussians, colors, order, background)
    cam = camera_consts(camera)
    g = gaussians
    if tiles is not None:
        gx, gy = cam.grid
        tiles = np.asarray(tiles, bool)
        if tiles.shape != (gy, gx):
            raise ValueError(f"tiles must be the [{gy}, {gx}] tile grid, got {tiles.shape}")
    with threads_for(g.n + camera.width * camera.height):
        return _render(g, cam, colors, order, bg, depth, alpha, object_map, tiles)


def tile_coverage(
    gaussians: Gaussians,
    camera: Camera,
    *,
    order: np.ndarray | None = None,
) -> np.ndarray:
    """The tiles [gy, gx] that the Gaussians (those of ``order`` where given) are binned to:
    every pixel outside them is the same whether these Gaussians are drawn or not."""
    _, order, _ = check_inputs(gaussians, None, order, (0.0, 0.0, 0.0))
    cam = camera_consts(camera)
    with threads_for(gaussians.n):
        rec, _, brect, depth32 = _preprocess(gaussians, cam, None, order)
        gx, gy = cam.grid
        rect_s, pos, _ = k.draw_layout(brect, depth32, order is None, gx * gy, gx)
        n_chunks = max(1, min(4 * num_threads(), pos.size // 4096 + 1))
        tile_start, _ = k.bin_tiles(rect_s, pos, gx * gy, gx, n_chunks)
    return (np.diff(tile_start) > 0).reshape(gy, gx)


def _preprocess(
    g: Gaussians, cam: CameraConsts, colors: np.ndarray | None, order: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Step 1: ``(records, tile rectangles, binned rectangles, float32 depths)``."""
    idx = np.arange(g.n, dtype=np.int64) if order is None else order
    m = idx.shape[0]
    rec = np.empty((m, k.PACK), np.float32)
    rect = np.empty((m, 4), np.int32)
    brect = np.empty((m, 4), np.int32)
    depth32 = np.empty(m, np.float32)
    use_colors = colors is not None
    k.preprocess(
        g.means,
        g.quats,
        g.scales,
        g.opacities,
        g.sh,
        colors if use_colors else np.zeros((1, 3), np.float32),
        use_colors,
        g.object_ids,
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


def _render(
    g: Gaussians,
    cam: CameraConsts,
    colors: np.ndarray | None,
    order: np.ndarray | None,
    bg: np.ndarray,
    depth: bool,
    alpha: bool,
    object_map: bool,
    tiles: np.ndarray | None = None,
) -> RenderOutput:
    t0 = time.perf_counter()
    rec, rect, brect, depth32 = _preprocess(g, cam, colors, order)
    area = (rect[:, 2] - rect[:, 0]).astype(np.int64) * (rect[:, 3] - rect[:, 1])
    n_drawn = int(np.count_nonzero(area))
    t1 = time.perf_counter()

    # Splats whose alpha >= 1/255 box reaches a tile of their rectangle, by depth (or in the
    # supplied order), their records gathered grouped by tile.
    gx, gy = cam.grid
    rect_s, pos, src = k.draw_layout(brect, depth32, order is None, gx * gy, gx)
    rec_s = k.gather_layout(rec.view(np.int32), src)
    n_chunks = max(1, min(4 * num_threads(), pos.size // 4096 + 1))
    tile_start, tile_list = k.bin_tiles(rect_s, pos, gx * gy, gx, n_chunks)
    if tiles is not None:  # empty lists for the tiles left out: they stay background
        counts = np.diff(tile_start) * tiles.reshape(-1)
        tile_list = tile_list[np.repeat(tiles.reshape(-1), np.diff(tile_start))]
        tile_start = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    t2 = time.perf_counter()

    h, w = cam.height, cam.width
    image = np.empty((h, w, 3), np.float32)
    out_depth = np.empty((h, w) if depth else (1, 1), np.float32)
    out_alpha = np.empty((h, w) if alpha else (1, 1), np.float32)
    out_obj = np.empty((h, w) if object_map else (1, 1), np.int32)
    n_work = min(gx * gy, 16 * num_threads())
    n_blends = np.zeros(n_work, np.int64)
    bk.blend(
        rec_s.view(np.float32),
        rec_s.view(np.float64),
        rec_s,
        tile_start,
        tile_list,
        w,
        h,
        bg,
        n_work,
        depth,
        alpha,
        object_map,
        image,
        out_depth,
        out_alpha,
        out_obj,
        n_blends,
    )
    t3 = time.perf_counter()
    return RenderOutput(
        image=image,
        depth=out_depth if depth else None,
        alpha=out_alpha if alpha else None,
        object_map=out_obj if object_map else None,
        stats={
            "n_drawn": n_drawn,
            "tile_pairs": int(area.sum()),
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
        rng.normal(size=(n, 3)) * 0.2 + [0, 0, 3],
        q,
        np.full((n, 3), 0.1),
        np.full(n, 0.5),
        rng.normal(size=(n, 16, 3)) * 0.1,
        np.zeros(n, np.int32),
    )
    cam = Camera.look_at((0, 0, 0), (0, 0, 1), width=2 * TILE, height=TILE)
    render_fast(g, cam, depth=True, alpha=True, object_map=True)
