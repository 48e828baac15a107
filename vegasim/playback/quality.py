"""The real computation beside the timeline: decode what the policy computed, rasterize what
the pipeline would show, and measure it against ground truth.

Per computed object (at the frame and viewpoint of the frame's start, when the policy
decides): its geometry at the current video frame from the stream's GOV; its colours from
the hash (at key-frame positions) and the MLP (along view directions to the current means;
int8 where the MLP runs on the NPU, fp32 elsewhere); its depth sort (order and keys). These
are the object's *results*, kept until it is computed again. (Host shortcut: each object's
big-table embedding is kept per key colour and only the tiny table is looked up per frame,
:class:`vegasim.tasks.colour.EmbeddingCache`.)

Per shown frame: every drawn object (visible, with results) is rasterized with its results
(reused objects: their last colours and depth order on the current geometry, or with
``player.reuse = "object"`` their last geometry too), in the pipeline's order (each object's
sorted list merged by the keys it was sorted with; ``player.order = "exact"`` lets the
renderer re-sort by true depth). The image is compared with ground truth
(:mod:`.groundtruth`): PSNR, SSIM and ΔE2000 in one fused pass against the ground truth's
precomputed terms (:func:`vegasim.render.metrics.score`), and per object the MSE over the
pixels it dominates in ground truth. Every ``fresh_every``-th frame the all-computed image
(every visible object decoded fresh, exact order) is measured too: the encoder's own loss,
so that the scheduling loss is the gap between the two.

Per display refresh (:mod:`.display`, when the run has a :class:`~.display.DisplayQuality`):
the shown frame's image, kept until the next frame is on screen, against the truth of the
refresh's media time and pose (:meth:`FrameQuality.displayed`, then
:meth:`FrameQuality.end_display` when playback ends).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..camera import Camera
from ..codec.stream import unit_dirs
from ..gaussians import Gaussians
from ..render.metrics import Reference, image_lab, reference, score
from ..tasks.colour import EmbeddingCache, sh_colours
from ..tasks.raster import merge_order, merge_sequence
from ..tasks.sort import depth_sort
from .layout import StreamLayout
from .records import Quality

if TYPE_CHECKING:
    from ..codec.decode import MlpKind
    from ..render.fast import Splats


class _Result:
    """An object's last computed results."""

    __slots__ = ("colours", "order", "keys", "geom", "video_frame")

    def __init__(
        self,
        colours: np.ndarray,
        order: np.ndarray,
        keys: np.ndarray,
        geom: tuple[np.ndarray, ...] | None,
        video_frame: int,
    ) -> None:
        self.colours, self.order, self.keys, self.geom, self.video_frame = (
            colours,
            order,
            keys,
            geom,
            video_frame,
        )


class FrameQuality:
    """Implements the engine's quality hooks for one run (see the module docstring)."""

    def __init__(
        self,
        reader: Any,
        layout: StreamLayout,
        ground_truth: Any,
        *,
        mlp: MlpKind,
        reuse: str,
        order: str,
        background: Sequence[float],
        fresh_every: int,
        frames_dir: Path | None = None,
        threads: int | None = None,
        save_at: Sequence[int] | None = None,
        display: Any = None,
    ) -> None:
        self.reader, self.layout, self.gt = reader, layout, ground_truth
        self.mlp_kind, self.reuse, self.order = mlp, reuse, order
        self.background = tuple(background)
        self.fresh_every = int(fresh_every)
        self.frames_dir = frames_dir
        # Video frames whose images to save (the first shown frame at or after each: a slow
        # policy skips video frames); None saves every shown frame.
        self._save_at = None if save_at is None else sorted(int(x) for x in save_at)
        self.threads = threads
        self.display = display  # a DisplayQuality, or None: no display-time scores
        self._image: np.ndarray | None = None  # the last shown frame's image
        self._image_lab: np.ndarray | None = None  # and its Lab (the display scores it again)
        self._govs: OrderedDict[int, Any] = OrderedDict()
        self._decoders: OrderedDict[tuple[int, int], Any] = OrderedDict()
        self.results: dict[int, _Result] = {}
        # Fresh results a probe (:mod:`.probe`) decoded for frame k, for compute() to take.
        self.prepared: dict[int, dict[int, _Result]] = {}
        self._res_frame: tuple[int, int] | None = None
        self._res: Any = None
        self._truth: tuple[np.ndarray, Reference] | None = None
        self.wall = {
            "decode_s": 0.0,
            "render_s": 0.0,
            "ground_truth_s": 0.0,
            "metrics_s": 0.0,
            "fresh_s": 0.0,
        }
        self.decoded_objects = 0

    # -- stream access -------------------------------------------------------------------
    def _gov(self, v: int) -> Any:
        g = self.layout.gov_of(v)
        gov = self._govs.get(g)
        if gov is None:
            gov = self.reader.load_gov(g)
            self._govs[g] = gov
            while len(self._govs) > 2:  # the current GOV and the previous one
                self._govs.popitem(last=False)
        else:
            self._govs.move_to_end(g)
        return gov

    def _decoder(self, gov: Any, v: int) -> EmbeddingCache:
        """The key colour's decoder (with its embedding cache) that frame ``v`` decodes with."""
        from ..codec.decode import ColourDecoder

        key = (gov.index, int(self.layout.colour_key[v]))
        dec = self._decoders.get(key)
        if dec is None:
            dec = EmbeddingCache(
                ColourDecoder(gov.spec, gov.big_colour(v), mlp=self.mlp_kind, threads=self.threads)
            )
            self._decoders[key] = dec
            while len(self._decoders) > 2:
                self._decoders.popitem(last=False)
        return dec

    def _geometry(self, v: int, obj: int) -> tuple[np.ndarray, ...]:
        return tuple(self._gov(v).geometry(v, obj))

    def _decode(self, v: int, obj: int, cam: Camera, means: np.ndarray) -> np.ndarray:
        gov = self._gov(v)
        self.decoded_objects += 1
        if self.layout.colour == "sh":
            return sh_colours(gov.sh(v, obj), means, cam)
        cache = self._decoder(gov, v)
        emb = cache.embed(obj, gov.key_positions(obj), self._residual(gov, v, obj))
        rgb: np.ndarray = cache.decoder.mlp(emb, unit_dirs(means, cam.position))
        return rgb

    def _residual(self, gov: Any, v: int, obj: int) -> Any:
        """Frame ``v``'s tiny hash where it applies to ``obj``, parsed once per frame; None at
        a key frame and for an object the frame does not store, which keeps its key-frame
        colours exactly (:func:`vegasim.codec.decode.tiny_applies`)."""
        from ..codec.decode import tiny_applies

        if not tiny_applies(gov, v, obj):
            return None
        if self._res_frame != (gov.index, v):
            self._res_frame, self._res = (gov.index, v), gov.residual_colour(v)
        return self._res

    def _fresh_result(self, v: int, obj: int, cam: Camera) -> _Result:
        geom = self._geometry(v, obj)
        colours = self._decode(v, obj, cam, geom[0])
        order, keys = depth_sort(geom[0], cam)
        return _Result(colours, order, keys, geom if self.reuse == "object" else None, v)

    # -- hooks ---------------------------------------------------------------------------
    def compute(self, frame: int, video_frame: int, camera: Camera, objects: Sequence[int]) -> None:
        t = time.perf_counter()
        ready = self.prepared.pop(frame, {})  # what this frame's probe already decoded
        for obj in objects:
            r = ready.get(obj)
            self.results[obj] = r if r is not None else self._fresh_result(video_frame, obj, camera)
        self.wall["decode_s"] += time.perf_counter() - t

    def probe(
        self,
        frame: int,
        video_frame: int,
        camera: Camera,
        visible: Sequence[int],
        truth_frame: int,
    ) -> Any:
        """Frame ``frame``'s image measurements for a policy that declares ``needs_probe``
        (an :class:`~.probe.ImageProbe`; nothing is rendered until it is asked)."""
        from .probe import ImageProbe

        return ImageProbe(self, frame, video_frame, camera, visible, truth_frame)

    def show(
        self,
        frame: int,
        video_frame: int,
        camera: Camera,
        visible: Sequence[int],
        drawn: Sequence[int],
        computed: Sequence[int],
        truth_frame: int,
    ) -> Quality:
        """Render what the player shows (``video_frame``'s decoded objects) and score it against
        the ground truth of ``truth_frame``: the media frame the viewer should see then. They
        differ on a concealed frame, which must cost what showing a stale frame costs, not be
        scored against the stale frame's own truth (that once made concealment raise PSNR)."""
        t0 = time.perf_counter()
        v = video_frame
        parts = []
        for obj in drawn:
            r = self.results[obj]
            geom = (
                r.geom
                if (self.reuse == "object" and r.geom is not None)
                else self._geometry(v, obj)
            )
            parts.append((obj, geom, r))
        image, tile_pairs = self._raster(parts, camera, exact=self.order == "exact")
        self._image = image
        t1 = time.perf_counter()
        gt, omap = self.gt.get(truth_frame, camera)
        t2 = time.perf_counter()
        ref = self._truth_terms(gt)
        self._image_lab = image_lab(image)
        m = score(image, ref, maps=True, lab=self._image_lab)
        p, s, de = m.psnr_db, m.ssim, m.delta_e
        obj_mse, obj_share = _object_mse(image, gt, omap, visible, err=m.error_map)
        t3 = time.perf_counter()
        fresh: tuple[float | None, float | None, float | None] = (None, None, None)
        fresh_img = None
        if self.fresh_every > 0 and frame % self.fresh_every == 0:
            now = set(computed)
            fparts = []
            for obj in visible:
                r = self.results[obj] if obj in now else self._fresh_result(v, obj, camera)
                fparts.append((obj, r.geom or self._geometry(v, obj), r))
            fresh_img, _ = self._raster(fparts, camera, exact=True)
            fresh = score(fresh_img, ref)[:3]
        t4 = time.perf_counter()
        if self.frames_dir is not None and self._wanted(v):
            _save_png(self.frames_dir / f"{frame:05d}-render.png", image)
            _save_png(self.frames_dir / f"{frame:05d}-truth.png", gt)
            if fresh_img is not None:
                _save_png(self.frames_dir / f"{frame:05d}-fresh.png", fresh_img)
        w = self.wall
        w["render_s"] += t1 - t0
        w["ground_truth_s"] += t2 - t1
        w["metrics_s"] += t3 - t2
        w["fresh_s"] += t4 - t3
        return Quality(
            p,
            s,
            de,
            tile_pairs,
            obj_mse,
            obj_share,
            psnr_fresh_db=fresh[0],
            ssim_fresh=fresh[1],
            delta_e2000_fresh=fresh[2],
            wall_render_ms=(t4 - t0) * 1e3,
        )

    def displayed(
        self, frame: int, start_ns: int, display_ns: int, t0_ns: int, stalled_ns: int
    ) -> None:
        """The frame just measured by :meth:`show` goes on screen at ``display_ns``: the
        display scores the refreshes the previous frame held (nothing without a display)."""
        if self.display is not None:
            self.display.frame(
                frame, start_ns, display_ns, t0_ns, stalled_ns, self._image, self._image_lab
            )

    def end_display(self, end_ns: int, stalled_ns: int) -> None:
        """Playback ended at ``end_ns`` after ``stalled_ns`` of stalls: the last frame's
        refreshes."""
        if self.display is not None:
            self.display.end(end_ns, stalled_ns)

    def _truth_terms(self, gt: np.ndarray) -> Reference:
        """The ground truth's own terms of the fused metrics, computed once per ground-truth
        image: the shown and the all-computed image share them, and so does the next frame when
        it has the same truth (a still camera); the next truth overwrites their arrays. Kept in
        memory, not beside the image in the ground-truth cache: in float64, which keeps the
        scores exact, they are 8x the cached uint16 image's bytes, and reading them back takes
        about as long as computing them (docs/benchmarks/render.md)."""
        if self._truth is None:
            self._truth = (gt, reference(gt))
        elif not np.array_equal(self._truth[0], gt):
            self._truth = (gt, reference(gt, reuse=self._truth[1]))
        return self._truth[1]

    def _wanted(self, v: int) -> bool:
        if self._save_at is None:
            return True
        hit = False
        while self._save_at and self._save_at[0] <= v:
            self._save_at.pop(0)
            hit = True
        return hit

    # -- raster --------------------------------------------------------------------------
    def _raster(
        self,
        parts: list[tuple[int, tuple[np.ndarray, ...], _Result]],
        camera: Camera,
        *,
        exact: bool,
    ) -> tuple[np.ndarray, int]:
        """Rasterize (object, geometry, result) parts; returns (image, real tile pairs)."""
        from ..render import render

        if not parts:
            return self._blank(camera), 0
        g, colours, order = self._assemble(parts, exact)
        out = render(g, camera, colors=colours, order=order, background=self.background)
        return out.image, int(out.stats.get("tile_pairs", 0))

    def _blank(self, camera: Camera) -> np.ndarray:
        h, w = camera.height, camera.width
        return np.broadcast_to(np.asarray(self.background, np.float32), (h, w, 3)).copy()

    def _project(self, part: tuple[int, tuple[np.ndarray, ...], _Result], camera: Camera) -> Splats:
        """One part's projected splats in this view, rows in the order :meth:`_raster`
        draws its Gaussians (its sort order, or all of them for the exact order)."""
        from ..render.fast import project

        g, colours, order = self._assemble([part], exact=self.order == "exact")
        return project(g, camera, colors=colours, order=order)

    def _draw(
        self,
        parts: Sequence[tuple[Splats, _Result]],
        camera: Camera,
        tiles: np.ndarray | None = None,
    ) -> np.ndarray:
        """The image :meth:`_raster` draws, from parts projected beforehand (:meth:`_project`:
        bit for bit the same), blending only ``tiles`` where given."""
        from ..render.fast import draw

        if not parts:
            return self._blank(camera)
        exact = self.order == "exact"
        sequence = None
        if not exact:  # the rows of the per-object sorted lists, merged as merge_order does
            sequence = merge_sequence([r.keys for _, r in parts])
        out = draw(
            [sp for sp, _ in parts],
            camera,
            by_depth=exact,
            sequence=sequence,
            background=self.background,
            tiles=tiles,
        )
        return out.image

    @staticmethod
    def _assemble(
        parts: list[tuple[int, tuple[np.ndarray, ...], _Result]], exact: bool
    ) -> tuple[Gaussians, np.ndarray, np.ndarray | None]:
        """The parts as one set of Gaussians, their colours and the drawing order (None:
        the rasterizer's depth sort, for ``exact``)."""
        means = np.concatenate([g[0] for _, g, _ in parts])
        quats = np.concatenate([g[1] for _, g, _ in parts])
        scales = np.concatenate([g[2] for _, g, _ in parts])
        opac = np.concatenate([np.asarray(g[3]).reshape(-1) for _, g, _ in parts])
        ids = np.concatenate([np.full(len(g[0]), o, np.int32) for o, g, _ in parts])
        colours = np.concatenate([r.colours for _, _, r in parts])
        n = means.shape[0]
        g = Gaussians(means, quats, scales, opac, np.zeros((n, 1, 3), np.float32), ids)
        order = None
        if not exact:
            offsets = np.cumsum([0] + [len(gm[0]) for _, gm, _ in parts])[:-1]
            order = merge_order(
                offsets, [r.order for _, _, r in parts], [r.keys for _, _, r in parts]
            )
        return g, colours, order


def _object_mse(
    image: np.ndarray,
    gt: np.ndarray,
    omap: np.ndarray,
    objects: Sequence[int],
    err: np.ndarray | None = None,
) -> tuple[dict[int, float], dict[int, float]]:
    """Per object, the MSE (over pixels and channels, images clipped to [0, 1]) over the
    pixels whose ground-truth dominant object it is, and its share of the image MSE (the same
    squared error summed over those pixels, divided by all pixels); objects that dominate no
    pixel are left out. ``err`` is the per-pixel squared error when the caller has it (the
    fused metrics' error map)."""
    if err is None:
        err = ((np.clip(image, 0, 1) - gt) ** 2).mean(axis=2)  # [H, W]
    flat = omap.reshape(-1)
    valid = flat >= 0
    ids = flat[valid]
    if ids.size == 0:
        return {}, {}
    top = int(ids.max()) + 1
    sums = np.bincount(ids, weights=err.reshape(-1)[valid], minlength=top)
    counts = np.bincount(ids, minlength=top)
    keep = [int(o) for o in objects if 0 <= o < top and counts[o] > 0]
    return (
        {o: float(sums[o] / counts[o]) for o in keep},
        {o: float(sums[o] / flat.size) for o in keep},
    )


def _save_png(path: Path, image: np.ndarray) -> None:
    from PIL import Image

    a = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    Image.fromarray(a).save(path, optimize=False)
