"""The image measurements an instrument policy asks for: :class:`ImageProbe`.

One probe per frame, built by :meth:`vegasim.playback.quality.FrameQuality.probe` when the
policy declares ``needs_probe`` (``oracle``), before the policy decides. For an object ``i``
it answers ``MSE(A) − MSE(B_i)`` against the ground truth of the frame's media time and
viewpoint, where ``A`` is the frame drawn with every object that has results reused (the
image the player would show if it computed nothing) and ``B_i`` the same frame with ``i``
computed now (its fresh decode and depth sort at this frame and view) and every other object
reused. Both are rasterized exactly as :meth:`~.quality.FrameQuality.show` rasterizes what the
player shows (same geometry rule for reused objects, same order setting, same background), so
``B_i`` is the very image the player would show had it computed ``i`` alone.

What keeps it cheap without changing a single answer:

* ``A`` and its error are rendered and scored once per frame, however many objects are asked
  about, its squared error kept per 16x16 tile;
* every object's held results are projected once per frame (:func:`vegasim.render.fast.project`:
  a splat's record depends on its Gaussian alone), and each ``B_i`` projects only ``i``'s
  fresh results;
* ``B_i`` differs from ``A`` only in the tiles that ``i``'s held or fresh Gaussians are
  binned to (each tile composites its own list alone), so only those tiles are blended, from
  only the splats binned to one of them, and the answer is the difference of the two
  images' squared error summed over those tiles, over all pixels: the same number as the
  whole images' MSE difference, without its cancellation;
* an object whose fresh results equal its reused ones bit for bit (a static object under a
  still camera: same colours, same order and sort keys, same geometry) has ``B_i = A``: its
  answer is exactly 0, and nothing is rendered;
* the fresh results decoded for the question are handed to the frame's ``compute`` hook
  (:attr:`~.quality.FrameQuality.prepared`), so an object the policy then computes is not
  decoded twice.

None of this touches the DES: a probe costs host time (``wall_quality_probe_s`` in
summary.json, and ``wall_quality_probe_renders`` the images it rasterized), never
simulated time.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..camera import Camera
from ..render.common import TILE

if TYPE_CHECKING:
    from ..render.fast import Splats


class ImageProbe:
    """Frame ``frame``'s measurements (see the module docstring); ``quality`` is the run's
    :class:`~.quality.FrameQuality`, ``visible`` the frame's visible object ids in draw order."""

    def __init__(
        self,
        quality: Any,
        frame: int,
        video_frame: int,
        camera: Camera,
        visible: Sequence[int],
        truth_frame: int,
    ) -> None:
        self.q, self.frame, self.v, self.camera = quality, frame, video_frame, camera
        self.visible = tuple(int(o) for o in visible)
        self.truth_frame = truth_frame
        self._truth: np.ndarray | None = None
        self._base_sse: np.ndarray | None = None  # A's squared error per tile
        # (object, held?) -> (result, its splats in this view); held results' tiles
        self._proj: dict[tuple[int, bool], tuple[Any, Splats]] = {}
        self._held_cover: dict[int, np.ndarray] = {}
        self.renders = 0
        """Images rasterized so far (``A`` included): what the measurements cost."""
        self.answers: dict[int, float] = {}
        quality.prepared.clear()  # an earlier frame's decodes are stale now

    def _gt(self) -> np.ndarray:
        if self._truth is None:
            self._truth = self.q.gt.get(self.truth_frame, self.camera)[0]
        return self._truth

    def _part(self, obj: int, r: Any) -> tuple[int, tuple[np.ndarray, ...], Any]:
        """``(object, geometry, result)`` as :meth:`FrameQuality.show` draws it."""
        q = self.q
        geom = r.geom if (q.reuse == "object" and r.geom is not None) else q._geometry(self.v, obj)
        return obj, geom, r

    def _splats(self, obj: int, r: Any) -> Splats:
        """One object's result (held or fresh) projected in this view, once per frame."""
        key = (obj, r is self.q.results.get(obj))
        hit = self._proj.get(key)
        if hit is None or hit[0] is not r:
            hit = self._proj[key] = (r, self.q._project(self._part(obj, r), self.camera))
        return hit[1]

    def _held_tiles(self, obj: int) -> np.ndarray:
        """The tiles the object's held result is binned to in this view."""
        if obj not in self._held_cover:
            r = self.q.results[obj]
            self._held_cover[obj] = self._splats(obj, r).coverage(self.camera)
        return self._held_cover[obj]

    def _sse(self, override: Mapping[int, Any], tiles: np.ndarray | None) -> np.ndarray:
        """Per tile [gy, gx], the squared error against the ground truth of the frame drawn
        with the held results, ``override`` replacing (or adding) some objects' results;
        ``tiles``: only these tiles are drawn, from only the objects binned to one of them
        (the others hold the background's error: the caller reads these tiles alone)."""
        q = self.q
        parts = []
        for obj in self.visible:
            r = override.get(obj, q.results.get(obj))
            if r is None:
                continue
            sp = self._splats(obj, r)
            if tiles is None or obj in override or (self._held_tiles(obj) & tiles).any():
                parts.append((sp, r))
        image = q._draw(parts, self.camera, tiles)
        self.renders += 1
        q.wall["probe_renders"] = q.wall.get("probe_renders", 0) + 1
        return _tile_sse(image, self._gt(), tiles)

    def error_removed(self, ids: Sequence[int]) -> dict[int, float]:
        """``MSE(A) − MSE(B_i)`` for each id (see the module docstring); answers are kept, so
        asking twice renders once."""
        t = time.perf_counter()
        q = self.q
        ready = q.prepared.setdefault(self.frame, {})
        out: dict[int, float] = {}
        for obj in (int(i) for i in ids):
            if obj not in self.answers:
                if obj not in self.visible:
                    raise ValueError(f"object {obj} is not visible in frame {self.frame}")
                fresh = ready.get(obj)
                if fresh is None:
                    fresh = ready[obj] = q._fresh_result(self.v, obj, self.camera)
                held = q.results.get(obj)
                if held is not None and _same(held, fresh):
                    self.answers[obj] = 0.0
                else:
                    self.answers[obj] = self._removed(obj, held, fresh)
            out[obj] = self.answers[obj]
        q.wall["probe_s"] = q.wall.get("probe_s", 0.0) + time.perf_counter() - t
        return out

    def _removed(self, obj: int, held: Any, fresh: Any) -> float:
        """``MSE(A) − MSE(B_obj)`` over the tiles where the two images can differ."""
        tiles = self._splats(obj, fresh).coverage(self.camera)
        if held is not None:
            tiles = tiles | self._held_tiles(obj)
        if not tiles.any():
            return 0.0  # neither result reaches a pixel
        if self._base_sse is None:
            self._base_sse = self._sse({}, None)
        changed = self._sse({obj: fresh}, tiles)
        n = self._gt().size
        return float(self._base_sse[tiles].sum() - changed[tiles].sum()) / n


def _tile_sse(image: np.ndarray, truth: np.ndarray, tiles: np.ndarray | None) -> np.ndarray:
    """Per 16x16 tile [gy, gx], the squared error over its pixels and channels, both images
    clipped to [0, 1] (:func:`vegasim.render.metrics.mse`'s terms), in the tiles ``tiles``
    (all when None; the others are 0). One numba pass over just those tiles: the probe reads
    a few tiles of each image, and clipping and squaring whole images in numpy was most of an
    oracle run's time on kitchen."""
    from .._jit import threads_for
    from ..render._metric_kernels import tile_sse

    h, w = truth.shape[:2]
    gy, gx = -(-h // TILE), -(-w // TILE)
    mask = np.ones((gy, gx), np.bool_) if tiles is None else np.ascontiguousarray(tiles)
    sse = np.zeros((gy, gx))
    with threads_for(int(mask.sum()) * TILE * TILE):
        tile_sse(image, truth, mask, TILE, sse)
    return sse


def _same(a: Any, b: Any) -> bool:
    """Whether two results of an object draw the same pixels: same colours, depth order and
    sort keys, and (where reused geometry is kept) the same geometry."""
    if a.geom is not None or b.geom is not None:
        if a.geom is None or b.geom is None:
            return False
        if not all(np.array_equal(x, y) for x, y in zip(a.geom, b.geom, strict=True)):
            return False
    return (
        np.array_equal(a.colours, b.colours)
        and np.array_equal(a.order, b.order)
        and np.array_equal(a.keys, b.keys)
    )
