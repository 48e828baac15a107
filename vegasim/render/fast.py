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

Step 1 is :func:`project` and steps 2-3 :func:`draw`, so that a caller drawing the same
objects many times in one view projects each once and may blend only some tiles
(:mod:`vegasim.playback.probe`); :func:`render_fast` is the two in sequence.

The image agrees with the float64 oracle to float32 rounding (tests/test_render_fast.py
holds it to that); the stats (drawn Gaussians, tile pairs) are the oracle's exactly.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._jit import num_threads, threads_for
from ..camera import Camera
from ..gaussians import Gaussians
from . import _blend_kernels as bk
from . import _fast_kernels as k
from .common import TILE, RenderOutput, camera_consts, check_inputs, parse_background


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
    t0 = time.perf_counter()
    splats = project(gaussians, camera, colors=colors, order=order)
    t1 = time.perf_counter()
    out = draw(
        [splats],
        camera,
        by_depth=order is None,
        background=background,
        depth=depth,
        alpha=alpha,
        object_map=object_map,
    )
    out.stats["timings_ms"]["preprocess"] = (t1 - t0) * 1e3
    return out


@dataclass(frozen=True)
class Splats:
    """Step 1 for a set of Gaussians in one view: one row per Gaussian of the order (every
    Gaussian when none was given), in that sequence: the 64-byte records, the CUDA tile
    rectangles, the binned rectangles (empty where nothing is drawn) and the float32 view
    depths. Each row depends on its Gaussian alone, so the rows of two sets concatenated are
    the rows of the two sets' concatenation: a caller that draws the same objects many times
    in one view (the oracle's probe) projects each once."""

    rec: np.ndarray  # [M, PACK] float32
    rect: np.ndarray  # [M, 4] int32 tile rectangle: the drawing decision and the stats
    brect: np.ndarray  # [M, 4] int32 the tiles it is binned to
    depth32: np.ndarray  # [M] float32

    def coverage(self, camera: Camera) -> np.ndarray:
        """The tiles [gy, gx] these splats are binned to: every pixel outside them is the
        same whether they are drawn or not."""
        gx, gy = camera_consts(camera).grid
        b = self.brect[self.brect[:, 2] > self.brect[:, 0]]
        diff = np.zeros((gy + 1, gx + 1), np.int64)
        np.add.at(diff, (b[:, 1], b[:, 0]), 1)
        np.add.at(diff, (b[:, 1], b[:, 2]), -1)
        np.add.at(diff, (b[:, 3], b[:, 0]), -1)
        np.add.at(diff, (b[:, 3], b[:, 2]), 1)
        covered: np.ndarray = diff.cumsum(axis=0).cumsum(axis=1)[:gy, :gx] > 0
        return covered


def project(
    gaussians: Gaussians,
    camera: Camera,
    *,
    colors: np.ndarray | None = None,
    order: np.ndarray | None = None,
) -> Splats:
    """Step 1 (preprocess, parallel over Gaussians) for ``order``'s Gaussians (all if None):
    arguments as :func:`render_fast`'s."""
    colors, order, _ = check_inputs(gaussians, colors, order, (0.0, 0.0, 0.0))
    cam = camera_consts(camera)
    g = gaussians
    idx = np.arange(g.n, dtype=np.int64) if order is None else order
    with threads_for(g.n):
        rec, rect, brect, depth32 = k.project_rows(
            g.means,
            g.quats,
            g.scales,
            g.opacities,
            g.sh,
            colors if colors is not None else np.zeros((1, 3), np.float32),
            colors is not None,
            g.object_ids,
            idx,
            cam,
        )
    return Splats(rec, rect, brect, depth32)


def draw(
    parts: Sequence[Splats],
    camera: Camera,
    *,
    by_depth: bool,
    sequence: np.ndarray | None = None,
    background: Sequence[float] = (0.0, 0.0, 0.0),
    depth: bool = False,
    alpha: bool = False,
    object_map: bool = False,
    tiles: np.ndarray | None = None,
) -> RenderOutput:
    """Steps 2 and 3 on the rows of ``parts`` concatenated: by float32 depth (stably) when
    ``by_depth``, else in row order, or in ``sequence`` (row indices of the concatenation,
    front to back) where given.

    ``tiles`` [gy, gx]: blend only these tiles, from only the splats binned to one of them;
    the others are left as background. A tile blended is bit for bit the tile of the whole
    image (each tile composites its own list alone, and leaving out splats that reach none
    of the tiles keeps every list as it was); the stats then count the splats kept."""
    t0 = time.perf_counter()
    cam = camera_consts(camera)
    gx, gy = cam.grid
    bg = parse_background(background)
    if tiles is not None:
        tiles = np.asarray(tiles, bool)
        if tiles.shape != (gy, gx):
            raise ValueError(f"tiles must be the [{gy}, {gx}] tile grid, got {tiles.shape}")

    def cat(f):  # the parts' rows concatenated
        return f(parts[0]) if len(parts) == 1 else np.concatenate([f(p) for p in parts])

    brect = cat(lambda p: p.brect)
    rows = sequence
    if tiles is not None:
        rows = np.arange(brect.shape[0]) if rows is None else rows
        rows = rows[_reaches(brect[rows], tiles)]
    rec, rect, depth32 = cat(lambda p: p.rec), cat(lambda p: p.rect), cat(lambda p: p.depth32)
    if rows is not None:
        rec, rect, brect, depth32 = rec[rows], rect[rows], brect[rows], depth32[rows]
    area = (rect[:, 2] - rect[:, 0]).astype(np.int64) * (rect[:, 3] - rect[:, 1])
    n_drawn = int(np.count_nonzero(area))

    # Splats whose alpha >= 1/255 box reaches a tile of their rectangle, by depth (or in the
    # supplied order), their records gathered grouped by tile.
    with threads_for(rec.shape[0] + cam.width * cam.height):
        rect_s, pos, src = k.draw_layout(brect, depth32, by_depth, gx * gy, gx)
        rec_s = k.gather_layout(rec.view(np.int32), src)
        n_chunks = max(1, min(4 * num_threads(), pos.size // 4096 + 1))
        tile_start, tile_list = k.bin_tiles(rect_s, pos, gx * gy, gx, n_chunks)
        if tiles is not None:  # empty lists for the tiles left out: they stay background
            lengths = np.diff(tile_start)
            tile_list = tile_list[np.repeat(tiles.reshape(-1), lengths)]
            tile_start = np.concatenate(([0], np.cumsum(lengths * tiles.reshape(-1)))).astype(
                np.int64
            )
        t1 = time.perf_counter()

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
    t2 = time.perf_counter()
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
                "preprocess": 0.0,
                "binning": (t1 - t0) * 1e3,
                "blend": (t2 - t1) * 1e3,
            },
        },
    )


def _reaches(brect: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """Which rows' binned rectangles [x0, y0, x1, y1) hold at least one of ``tiles``
    (a summed-area table of the mask: four lookups per row)."""
    sat = np.zeros((tiles.shape[0] + 1, tiles.shape[1] + 1), np.int64)
    sat[1:, 1:] = tiles.cumsum(axis=0).cumsum(axis=1)
    x0, y0, x1, y1 = brect[:, 0], brect[:, 1], brect[:, 2], brect[:, 3]
    hit: np.ndarray = (sat[y1, x1] - sat[y0, x1] - sat[y1, x0] + sat[y0, x0]) > 0
    return hit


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
