"""The synthetic scene source: canonical Gaussians built once, frames posed on demand.

The canonical Gaussians are built on first use (a frame, the objects, the bounds), not when
the scene is made: a run whose stream and ground truth are all cached needs only the scene's
content hash, its size and its rig, and building quickstart's Gaussians costs about a CPU
second. The build depends only on the scene's parameters, so when it happens changes nothing.

Memory is the canonical arrays (one frame's worth) plus the last frame made. Per frame,
static objects cost a copy of their slice; each moving object gets one rigid transform per
bone, applied to contiguous slices with a matrix product (means) and a 4x4 quaternion
product (rotations), plus its deformation and recolouring if it has them. Arrays no object
changes (opacities always; scales and SH when nothing deforms or recolours) are shared,
read-only, between frames.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ...camera import Camera
from ...gaussians import Gaussians
from ..base import ObjectInfo, SceneSource
from .objects import CanonObject, Motion, ObjectSpec, build_object
from .shading import Lighting
from .xform import quat_mul_left, rotmats_to_quats

log = logging.getLogger(__name__)

# Bump when the generator's output changes for the same parameters (enters the content hash).
GENERATOR_VERSION = 1


@dataclass(frozen=True, eq=False)
class _Dyn:
    """A moving object's place in the frame arrays and its canonical (local) data."""

    index: int
    start: int
    canon: CanonObject
    spec: ObjectSpec

    @property
    def motion(self) -> Motion:
        """The object's motion (a _Dyn is only made for an object that has one)."""
        m = self.spec.motion
        assert m is not None, "a _Dyn is made only for a moving object"
        return m


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class _Canon:
    """The canonical Gaussians of every object, concatenated (read-only), and the moving ones."""

    objects: tuple[ObjectInfo, ...]
    dyn: tuple[_Dyn, ...]
    means: np.ndarray  # [N, 3]
    quats: np.ndarray  # [N, 4]
    scales: np.ndarray  # [N, 3]
    opacities: np.ndarray  # [N]
    sh: np.ndarray  # [N, K, 3]
    ids: np.ndarray  # [N] int32
    deforms: bool
    recolours: bool


class SynthScene(SceneSource):
    """A synthetic video built from object specs (see :mod:`vegasim.scene.synth`)."""

    def __init__(
        self,
        name: str,
        specs: Sequence[ObjectSpec],
        *,
        seed: int,
        scale: float,
        fps: float,
        n_frames: int,
        rig: Callable[[int, int], list[Camera]],
        lighting: Lighting = Lighting(),  # noqa: B008 (a frozen dataclass)
        params: dict | None = None,
    ) -> None:
        self.name = name
        self.fps = float(fps)
        self.n_frames = int(n_frames)
        self._rig = rig
        self._params = {
            "generator": "vegasim.synth",
            "version": GENERATOR_VERSION,
            "preset": name,
            "seed": int(seed),
            "scale": float(scale),
            "frames": self.n_frames,
            "fps": self.fps,
            **(params or {}),
        }
        self._specs, self._seed, self._scale, self._lighting = tuple(specs), seed, scale, lighting
        self._last: tuple[int, Gaussians] | None = None

    @cached_property
    def _canon(self) -> _Canon:
        """Every object sampled, textured and shaded (module docstring: built on first use)."""
        t0 = time.perf_counter()
        specs = self._specs
        canons: list[CanonObject] = []
        for k, spec in enumerate(specs):
            rng = np.random.default_rng(np.random.SeedSequence([int(self._seed), k]))
            n = max(64, int(round(spec.n * self._scale)))
            canons.append(build_object(spec, n, rng, self._lighting))
        starts = np.cumsum([0] + [c.n for c in canons])
        dyn = tuple(
            _Dyn(k, int(starts[k]), c, s)
            for k, (s, c) in enumerate(zip(specs, canons))
            if s.motion is not None
        )
        cat = lambda f: _readonly(np.concatenate([getattr(c, f) for c in canons]))  # noqa: E731
        canon = _Canon(
            objects=tuple(
                ObjectInfo(k, s.name, s.role, c.n) for k, (s, c) in enumerate(zip(specs, canons))
            ),
            dyn=dyn,
            means=cat("means"),
            quats=cat("quats"),
            scales=cat("scales"),
            opacities=cat("opacities"),
            sh=cat("sh"),
            ids=_readonly(np.repeat(np.arange(len(canons), dtype=np.int32), [c.n for c in canons])),
            deforms=any(d.motion.deforms for d in dyn),
            recolours=any(d.motion.recolours for d in dyn),
        )
        log.info(
            "built %s: %d objects, %d Gaussians in %.2f s",
            self.name,
            len(canons),
            sum(c.n for c in canons),
            time.perf_counter() - t0,
        )
        return canon

    # -- SceneSource --------------------------------------------------------------------
    @property
    def objects(self) -> tuple[ObjectInfo, ...]:
        return self._canon.objects

    def params(self) -> dict:
        return dict(self._params)

    def rig(self, width: int, height: int) -> list[Camera]:
        return self._rig(width, height)

    def frame(self, index: int) -> Gaussians:
        # The last frame is kept (the record is immutable): the encoder and the player ask
        # for the same frame several times in a row (ground truth, training, dynamicity).
        if self._last is not None and self._last[0] == index:
            return self._last[1]
        t = self.check_index(index) / self.fps
        c = self._canon
        means = c.means.copy()
        quats = c.quats.copy()
        scales = c.scales.copy() if c.deforms else c.scales
        sh = c.sh.copy() if c.recolours else c.sh
        for d in c.dyn:
            self._pose(d, t, means, quats, scales, sh)
        g = Gaussians(means, quats, scales, c.opacities, sh, c.ids)
        self._last = (index, g)
        return g

    def _pose(self, d: _Dyn, t: float, means, quats, scales, sh) -> None:
        """Write object ``d`` at time ``t`` into the frame arrays (in place)."""
        m = d.motion
        c = d.canon
        lm = c.means
        if m.deforms:
            lm, ls = m.deform(t, c.means, c.scales)
            scales[d.start : d.start + c.n] = ls
        if m.recolours:
            sh[d.start : d.start + c.n, 0] = m.recolour(t, c.sh[:, 0], c.means)
        rots, trans = m.bones(t)
        qs = rotmats_to_quats(rots)
        for b, (a, z) in enumerate(c.bone_slices):
            if z == a:
                continue
            r = rots[b].astype(np.float32)
            g0, g1 = d.start + a, d.start + z
            np.matmul(lm[a:z], r.T, out=means[g0:g1])
            means[g0:g1] += trans[b].astype(np.float32)
            quat_mul_left(qs[b], c.quats[a:z], out=quats[g0:g1])

    @property
    def canonical_nbytes(self) -> int:
        """Bytes held for the whole video: the canonical arrays (one frame's worth)."""
        c = self._canon
        return sum(a.nbytes for a in (c.means, c.quats, c.scales, c.opacities, c.sh, c.ids))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of every frame's means: static Gaussians directly; moving objects by the
        corners of each bone's local box, posed at every frame (cheap and conservative)."""
        if not hasattr(self, "_bounds"):
            c = self._canon
            moving = np.zeros(len(c.ids), bool)
            for d in c.dyn:
                moving[d.start : d.start + d.canon.n] = True
            pts = [c.means[~moving]] if (~moving).any() else []
            times = np.arange(self.n_frames) / self.fps
            for d in c.dyn:
                pts.append(self._dyn_corners(d, times))
            allp = np.concatenate(pts)
            self._bounds = (allp.min(0).astype(np.float64), allp.max(0).astype(np.float64))
        lo, hi = self._bounds
        return lo.copy(), hi.copy()

    def _dyn_corners(self, d: _Dyn, times: np.ndarray) -> np.ndarray:
        c, m = d.canon, d.motion
        out = []
        boxes: list[np.ndarray | None] = []
        for a, z in c.bone_slices:
            if z == a:
                boxes.append(None)
                continue
            lo, hi = c.means[a:z].min(0), c.means[a:z].max(0)
            if m.deforms:  # a flame stretches and sways: pad its box by half its size
                pad = 0.5 * (hi - lo)
                lo, hi = lo - pad, hi + pad
            boxes.append(
                np.array(
                    [
                        [x, y, z_]
                        for x in (lo[0], hi[0])
                        for y in (lo[1], hi[1])
                        for z_ in (lo[2], hi[2])
                    ]
                )
            )
        for t in times:
            rots, trans = m.bones(float(t))
            for b, box in enumerate(boxes):
                if box is not None:
                    out.append(box @ rots[b].T + trans[b])
        return np.concatenate(out)
