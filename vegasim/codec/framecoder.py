"""Encoding frames into GOVs: the cost oracle that the GOV planner drives (paper §5.1-5.4).

:class:`GovCoder` encodes a frame when the planner asks (:meth:`GovCoder.key` starts a GOV,
:meth:`GovCoder.residual` adds to it), writes each GOV's chunk as soon as the next one starts,
and returns each frame's cost: R, the bytes of the frame's tensors, and D, the 8-bit SSE of
the frame as a player would reconstruct it (geometry from the key and residual frames, colours
from the decoder) against the ground-truth render, summed over the distortion views.

What each codec stores (:data:`MODES`):

======  ==================================  ==================================================
codec   key frame                           residual frame
======  ==================================  ==================================================
vega    geometry, big hash + MLP            tiny hash; changed attributes of dynamic objects
tiny    geometry, big hash + MLP            tiny hash; changed attributes, every object
big     geometry, big hash + MLP            own big hash + MLP; changed attributes, every object
base    geometry, explicit SH               explicit SH; changed attributes, every object
3dgs    geometry, explicit SH               every attribute and SH of every object (fp32)
======  ==================================  ==================================================

"Changed" is exact: in ``vega``, a dynamic object's attribute array equal to the key frame's
is not stored (the reader takes the key's); in the rungs without filtering, an attribute is
stored for every object when any object changed it (a synthetic scene's static objects are
bitwise static, where a per-frame trained model moves every Gaussian a little: skipping them
per object would be dynamicity filtering by another name). Residual geometry is quantised
as ``encoder.quantize`` says (not 3dgs).

A residual frame's tiny hash applies to the frame's stored objects only (Vega: the GOV's
dynamic objects and the static objects whose colours it measurably improves;
:func:`~vegasim.codec.decode.tiny_applies`) and is trained on their Gaussians' SH at the
key-frame positions (warm-started from the previous residual frame's). Every other object
decodes to exactly its key-frame colours, so recomputing a static object in a residual frame
gives what reusing it would. Where no colour it applies to changed since the key frame the
frame stores no tiny table at all (it could only add noise; an all-zero one would cost
128 KiB per frame with the paper's sizes). The ``big`` rung's per-frame big hash is
the key's fine-tuned for ``residual_iters`` steps on the frame's SH (training one from scratch
per frame would cost ``key_iters`` per frame and change nothing in what the rung shows).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians
from . import container as C
from .dynamicity import Dynamicity, displacement_dynamicity, gradient_dynamicity, spearman
from .gov import FrameCost
from .stream import sse_8bit, unit_dirs

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Mode:
    """What a codec stores (see the module docstring's table)."""

    codec: str
    colour: str  # "hash" | "sh"
    residual_colour: str  # "tiny" | "big" | "sh"
    filter: bool  # only dynamic objects' attributes in residual frames
    store_all: bool  # every attribute of every object in every frame, unquantised


MODES = {
    "vega": Mode("vega", "hash", "tiny", True, False),
    "tiny": Mode("tiny", "hash", "tiny", False, False),
    "big": Mode("big", "hash", "big", False, False),
    "base": Mode("base", "sh", "sh", False, False),
    "3dgs": Mode("3dgs", "sh", "sh", False, True),
}


@dataclass
class Rig:
    """The cameras the encoder uses."""

    rd: list[Camera]  # distortion views at the training resolution
    dyn: list[Camera]  # dynamicity views (K of them, cycled) at dyn_width
    quality: list[Camera]  # encoder-only quality at the display resolution
    origins: np.ndarray  # [V, 3] every rig camera centre (colour training directions)


@dataclass
class Job:
    """Everything fixed for one encode."""

    scene: Any  # SceneSource
    cfg: Any  # EncoderConfig
    mode: Mode
    rig: Rig
    background: tuple[float, float, float]
    seed: int
    aabb: np.ndarray  # [2, 3] the hash grids' box (whole video, so warm starts line up)
    extent: float  # scene half-diagonal, scaling the dynamicity position step
    spec: Any = None  # ColourSpec for hash codecs
    bar: Any = None  # tqdm over frames (or None)
    sub_bar: Callable[[str, int], Any] | None = None  # makes a nested bar for long steps


@dataclass
class _Gov:
    index: int
    key_frame: int
    key: Gaussians  # canonical order (objects ascending, identity)
    key_colour: Any = None
    decoder: Any = None
    emb_key: np.ndarray | None = None
    residuals: list[int] = field(default_factory=list)
    tensors: dict[str, np.ndarray] = field(default_factory=dict)
    stored: dict[int, list[int]] = field(default_factory=dict)
    dyn: Dynamicity | None = None
    dynamic: tuple[int, ...] = ()
    prev_res: Any = None


EVAL_POINTS = 2000
"""Gaussians the colour trainer samples for its (informational) colour PSNR: the encoder
measures quality on images, so the trainer's own figure is kept cheap."""
KEY_EVAL_POINTS = 20000
"""Gaussians (an even stride, 4 fixed random directions each) of every key frame's colour
fit in :meth:`GovCoder.key_report`."""
KEY_TOLERANCE_DB = 0.5
"""How far a key frame's image PSNR may fall below the first key frame's before the encoder
records why (summary ``key_quality``)."""
HELPS_POINTS = 8192
"""Gaussians per object (an even stride) on which a static object's colours with and without
the tiny table are compared."""
TINY_TRAINING = "domain"
"""What a tiny table is trained on: ``domain``, the Gaussians it applies to, or ``all``, every
Gaussian (the static ones as anchors that the decoder then leaves out). Same bytes; on
quickstart ``domain`` fitted the dynamic objects' colours with a quarter less error and gave
0.6 dB more mean PSNR (docs/codec-colour.md)."""
SMALL_PROBLEM = 100_000
"""Below this many Gaussians torch runs on one thread: the per-step work is too small to pay
for a second one, and on a busy machine two spinning threads can be 100 times slower."""


def torch_threads_for(n_gaussians: int) -> int:
    """Intra-op torch threads for training and dynamicity on ``n_gaussians``."""
    from .colour_train import default_threads

    return 1 if n_gaussians < SMALL_PROBLEM else default_threads()


def _seed(seed: int, frame: int, salt: int) -> int:
    return int(np.random.SeedSequence([seed, frame, salt]).generate_state(1)[0])


class GovCoder:
    """The encoder's :class:`~vegasim.codec.gov.CostOracle` (see the module docstring)."""

    def __init__(self, job: Job, writer: C.StreamWriter) -> None:
        self.job = job
        self.w = writer
        scene = job.scene
        self.ids = [o.id for o in scene.objects]
        self.counts = [o.n_gaussians for o in scene.objects]
        starts = np.concatenate([[0], np.cumsum(self.counts)]).astype(np.int64)
        self.slices = {
            o: slice(int(a), int(b)) for o, a, b in zip(self.ids, starts[:-1], starts[1:])
        }
        self.boxes = np.zeros((scene.n_frames, len(self.ids), 2, 3), np.float32)
        self.gov: _Gov | None = None
        self.timings: list[dict[str, Any]] = []
        self._cpu = time.process_time()  # CPU seconds (all threads) at the end of the last frame
        self.dyn_report: list[dict[str, Any]] = []
        self._prev_key_colour: Any = None
        self.key_quality: list[dict[str, Any]] = []  # per key frame: steps and colour fit
        self.threads = torch_threads_for(sum(self.counts))

    # -- frames ------------------------------------------------------------------------------
    def frame(self, i: int) -> Gaussians:
        """Frame ``i`` in canonical order: objects ascending, each in identity order."""
        g = self.job.scene.frame(i)
        none = np.zeros(0, np.int64)  # an object without Gaussians (allowed by the contract)
        order = np.concatenate([g.object_index.get(o, none) for o in self.ids])
        if g.n != sum(self.counts) or not np.array_equal(order, np.arange(g.n)):
            g = g.take(order)
        if g.n != sum(self.counts):
            raise ValueError(
                f"frame {i} has {g.n} Gaussians, the scene's objects {sum(self.counts)}"
            )
        return g

    def _ground_truth(self, g: Gaussians, cams: Sequence[Camera]) -> list[np.ndarray]:
        from ..render import render

        return [render(g, c, background=self.job.background).image for c in cams]

    # -- the oracle ----------------------------------------------------------------------------
    def key(self, i: int) -> FrameCost:
        """Encode frame ``i`` as the key frame of a new GOV (writing the previous GOV)."""
        t0 = time.perf_counter()
        self.close()
        job, cfg = self.job, self.job.cfg
        g = self.frame(i)
        gov = _Gov(index=len(self.w.govs), key_frame=i, key=g)
        self.gov = gov
        for o in self.ids:
            s = self.slices[o]
            for attr, v in zip(C.ATTRS, (g.means, g.quats, g.scales, g.opacities)):
                gov.tensors[C.geom_key(i, o, attr)] = np.ascontiguousarray(v[s])
        gov.stored[i] = list(self.ids)
        t1 = time.perf_counter()
        if job.mode.colour == "hash":
            from .colour import colour_psnr, train_key
            from .decode import ColourDecoder

            # Every key frame after the first starts from the previous key's tables and, by
            # default, trains as long as the first: a shorter warm run leaves the objects that
            # moved since the previous key at their old cells' colours (quickstart: 50 warm
            # steps were 10 dB short of the first key, 200 matched it; docs/codec-colour.md).
            warm = self._prev_key_colour
            iters = (cfg.key_warm_iters or cfg.key_iters) if warm is not None else cfg.key_iters
            bar = job.sub_bar(f"key {i}: big hash + MLP", iters) if job.sub_bar else None
            key = train_key(
                job.spec, g.means, g.sh, aabb=job.aabb, iters=iters, lr=cfg.lr,
                batch=cfg.batch, seed=_seed(job.seed, i, 1), view_origins=job.rig.origins,
                init=warm, progress=_tick(bar), threads=self.threads, eval_points=EVAL_POINTS,
            )  # fmt: skip
            _close(bar)
            self._prev_key_colour = key
            fit = colour_psnr(job.spec, key, g.means, g.sh, max_points=KEY_EVAL_POINTS, seed=0)
            self.key_quality.append(
                {
                    "frame": i,
                    "iters": iters,
                    "warm": warm is not None,
                    "colour_psnr_db": _finite(fit),
                }
            )
            gov.key_colour = key
            for k, v in key.tensors().items():
                gov.tensors[C.colour_prefix(i, "key") + k] = v
            gov.decoder = ColourDecoder(job.spec, key, threads=self.threads)
            gov.emb_key = gov.decoder.embed(g.means)
        else:
            for o in self.ids:
                gov.tensors[C.sh_key(i, o)] = np.ascontiguousarray(g.sh[self.slices[o]])
        t2 = time.perf_counter()
        self._boxes(i, g)
        d = self._distortion(i, g, g, gov.emb_key, gov.decoder)
        r = self._rate(i)
        self._log(i, "key", t0, train_s=t2 - t1, distortion_s=time.perf_counter() - t2, r=r, d=d)
        return FrameCost(r, d)

    def residual(self, i: int, key_frame: int) -> FrameCost:
        """Encode frame ``i`` as a residual frame of the current GOV."""
        t0 = time.perf_counter()
        gov = self.gov
        assert gov is not None and gov.key_frame == key_frame, "residual() before its key()"
        cfg, mode = self.job.cfg, self.job.mode
        g = self.frame(i)
        dyn_s = 0.0
        if not gov.residuals:
            td = time.perf_counter()
            self._dynamicity(gov, g)
            dyn_s = time.perf_counter() - td
        gov.residuals.append(i)
        stored = list(gov.dynamic) if mode.filter else list(self.ids)
        quant = "none" if mode.store_all else cfg.quantize
        rec = {
            a: np.array(v)
            for a, v in zip(
                C.ATTRS, (gov.key.means, gov.key.quats, gov.key.scales, gov.key.opacities)
            )
        }
        cur = dict(zip(C.ATTRS, (g.means, g.quats, g.scales, g.opacities)))
        # Without object filtering, a frame carries every object's copy of each attribute
        # that changed anywhere in the scene, as a per-frame model that moves every Gaussian
        # would; with it, only the dynamic objects' attributes that changed.
        changed = {a for a in C.ATTRS if mode.store_all or not np.array_equal(cur[a], rec[a])}
        for o in stored:
            s = self.slices[o]
            for attr in C.ATTRS:
                val, ref = cur[attr][s], rec[attr][s]
                if attr not in changed or (mode.filter and np.array_equal(val, ref)):
                    continue
                enc = C.encode_attr(attr, val, quant)
                name = C.geom_key(i, o, attr)
                for suffix, arr in enc.items():
                    gov.tensors[name + suffix] = arr
                dec = C.decode_attr(attr, enc[""], enc.get(".range"))
                rec[attr][s] = dec.reshape(rec[attr][s].shape)
        recon = Gaussians(
            rec["means"],
            rec["quats"],
            rec["scales"],
            rec["opacities"],
            g.sh if mode.colour == "sh" else gov.key.sh[:, :1],
            gov.key.object_ids,
        )
        t1 = time.perf_counter()
        emb, decoder, stored = self._residual_colour(gov, i, g, stored)
        gov.stored[i] = stored
        t2 = time.perf_counter()
        self._boxes(i, recon)
        d = self._distortion(i, g, recon, emb, decoder)
        r = self._rate(i)
        self._log(
            i,
            "residual",
            t0,
            train_s=t2 - t1,
            dyn_s=dyn_s,
            distortion_s=time.perf_counter() - t2,
            r=r,
            d=d,
        )
        return FrameCost(r, d)

    def close(self) -> None:
        """Write the current GOV's chunk (if any)."""
        gov = self.gov
        if gov is None:
            return
        dyn = (
            gov.dyn if gov.dyn is not None else Dynamicity.static(self.ids, self.job.cfg.dynamicity)
        )
        self.w.write_gov(
            gov.index, key_frame=gov.key_frame, residual_frames=gov.residuals,
            tensors=gov.tensors, stored_objects=gov.stored,
            dynamicity=[float(x) for x in dyn.dyn], dynamic_objects=gov.dynamic,
        )  # fmt: skip
        self.gov = None

    def key_report(self, image_psnr: Sequence[float]) -> list[dict[str, Any]]:
        """:func:`key_report` of this encode's key frames."""
        return key_report(self.key_quality, image_psnr, self.job.cfg.key_iters)

    # -- parts -------------------------------------------------------------------------------
    def _dynamicity(self, gov: _Gov, g: Gaussians) -> None:
        """dyn(O) of the GOV from its first residual frame; both methods are logged."""
        job, cfg = self.job, self.job.cfg
        disp = displacement_dynamicity(gov.key, g, self.ids)
        method = "displacement" if job.mode.codec == "3dgs" else cfg.dynamicity
        if method in ("gradient", "gradient-pixel"):
            targets = self._ground_truth(g, job.rig.dyn)
            bar = (
                job.sub_bar(f"GOV {gov.index}: dynamicity", cfg.dyn_iters) if job.sub_bar else None
            )
            dyn = gradient_dynamicity(
                gov.key, targets, job.rig.dyn, self.ids, iters=cfg.dyn_iters,
                background=job.background, extent=job.extent, threads=self.threads,
                per_pixel=method == "gradient-pixel",
                progress=(lambda n: bar.update(n)) if bar is not None else None,
            )  # fmt: skip
            _close(bar)
        else:
            dyn = disp
        gov.dyn = dyn
        gov.dynamic = dyn.dynamic(cfg.dyn_threshold)
        other = disp if method != "displacement" else None
        self.dyn_report.append(
            {
                "gov": gov.index,
                "frame": gov.key_frame + len(gov.residuals) + 1,
                "method": method,
                "dyn": [round(float(x), 4) for x in dyn.dyn],
                "dynamic": list(gov.dynamic),
                "displacement_dyn": [round(float(x), 4) for x in disp.dyn],
                "displacement_dynamic": list(disp.dynamic(cfg.dyn_threshold)),
                "spearman": None if other is None else _finite(spearman(dyn.dyn, disp.dyn)),
            }
        )

    def _residual_colour(
        self, gov: _Gov, i: int, g: Gaussians, stored: list[int]
    ) -> tuple[np.ndarray | None, Any, list[int]]:
        """Encode the frame's colour; returns (embedding, decoder) for the distortion and the
        objects the frame stores (``stored`` plus, in Vega, the objects whose colours the
        tiny table changes: see :meth:`_tiny_colour`)."""
        job, cfg, mode = self.job, self.job.cfg, self.job.mode
        if mode.residual_colour == "sh":
            for o in self.ids:
                gov.tensors[C.sh_key(i, o)] = np.ascontiguousarray(g.sh[self.slices[o]])
            return None, None, stored
        if mode.residual_colour == "tiny":
            return self._tiny_colour(gov, i, g, stored)
        from .colour import train_key
        from .decode import ColourDecoder

        pos = gov.key.means
        bar = job.sub_bar(f"frame {i}: big hash", cfg.residual_iters) if job.sub_bar else None
        kc = train_key(
            job.spec, pos, g.sh, aabb=gov.key_colour.aabb, iters=cfg.residual_iters, lr=cfg.lr,
            batch=cfg.batch, seed=_seed(job.seed, i, 2), view_origins=job.rig.origins,
            init=gov.key_colour, progress=_tick(bar), threads=self.threads, eval_points=EVAL_POINTS,
        )  # fmt: skip
        _close(bar)
        for k, v in kc.tensors().items():
            gov.tensors[C.colour_prefix(i, "key") + k] = v
        dec = ColourDecoder(job.spec, kc, threads=self.threads)
        return dec.embed(pos), dec, stored

    def _tiny_colour(
        self, gov: _Gov, i: int, g: Gaussians, stored: list[int]
    ) -> tuple[np.ndarray | None, Any, list[int]]:
        """The frame's tiny hash, and the objects it applies to.

        A tiny table adds to the embedding of the frame's stored objects only
        (:func:`~vegasim.codec.decode.tiny_applies`). In Vega those are the GOV's dynamic
        objects and the static objects whose SH changed since the key frame and whose colours
        the trained table brings closer to this frame's (measured along the distortion
        views); every other object keeps its key-frame colours exactly, so recomputing a
        static object never makes it worse than reusing it. The table is trained on the
        Gaussians it will apply to (:data:`TINY_TRAINING`). With no colour change in what it
        applies to it would only add noise, and the frame stores none (an all-zero table
        would be lossless to drop and costs 128 KiB per frame with the paper's sizes).
        """
        from .colour import train_residual

        job, cfg, mode = self.job, self.job.cfg, self.job.mode
        pos = gov.key.means
        moved = (g.sh != gov.key.sh).reshape(g.n, -1).any(axis=1)
        recoloured = [o for o in self.ids if moved[self.slices[o]].any()]
        domain = sorted(set(stored) | set(recoloured)) if mode.filter else list(stored)
        if not any(o in recoloured for o in domain):
            return gov.emb_key, gov.decoder, stored
        idx = self._indices(domain) if TINY_TRAINING == "domain" else np.arange(g.n)
        bar = (
            job.sub_bar(f"frame {i}: tiny hash ({len(recoloured)} recoloured)", cfg.residual_iters)
            if job.sub_bar
            else None
        )
        res = train_residual(
            job.spec, gov.key_colour, pos[idx], g.sh[idx], iters=cfg.residual_iters, lr=cfg.lr,
            batch=cfg.batch, seed=_seed(job.seed, i, 4), view_origins=job.rig.origins,
            init=gov.prev_res, progress=_tick(bar), threads=self.threads, eval_points=EVAL_POINTS,
        )  # fmt: skip
        _close(bar)
        emb = np.array(gov.emb_key)
        tiny = {o: gov.decoder.embed(pos[self.slices[o]], res) for o in domain}
        keep = set(stored)
        for o in domain:
            if o not in keep and self._tiny_helps(gov, g, o, tiny[o]):
                keep.add(o)
        if not any(o in recoloured for o in keep):
            return gov.emb_key, gov.decoder, stored
        for o in keep:
            emb[self.slices[o]] = tiny[o]
        gov.prev_res = res
        for k, v in res.tensors().items():
            gov.tensors[C.colour_prefix(i, "residual") + k] = v
        return emb, gov.decoder, sorted(keep)

    def _indices(self, objects: Sequence[int]) -> np.ndarray:
        """Gaussian indices [n] of ``objects`` (canonical order)."""
        parts = [np.arange(self.slices[o].start, self.slices[o].stop) for o in objects]
        return np.concatenate(parts) if parts else np.zeros(0, np.int64)

    def _tiny_helps(self, gov: _Gov, g: Gaussians, o: int, emb_tiny: np.ndarray) -> bool:
        """Whether object ``o``'s colours with the tiny table (``emb_tiny``) are closer to frame
        ``g``'s SH colours than its key-frame colours, per Gaussian along the distortion
        views (both clipped to [0, 1], as displayed)."""
        from ..render.common import eval_sh

        s = self.slices[o]
        pick = (
            np.linspace(s.start, s.stop - 1, min(s.stop - s.start, HELPS_POINTS))
            .round()
            .astype(np.int64)
        )
        assert gov.emb_key is not None, "the key frame's embedding comes first"
        with_tiny, key_only = emb_tiny[pick - s.start], gov.emb_key[pick]
        err_tiny = err_key = 0.0
        for cam in self.job.rig.rd:
            dirs = unit_dirs(gov.key.means[pick], cam.position)
            truth = np.clip(
                eval_sh(g.sh[pick], unit_dirs(g.means[pick], cam.position)) + 0.5, 0.0, 1.0
            )

            def err(emb: np.ndarray, dirs: np.ndarray = dirs, truth: np.ndarray = truth) -> float:
                return float(np.mean((np.clip(gov.decoder.mlp(emb, dirs), 0.0, 1.0) - truth) ** 2))

            err_tiny += err(with_tiny)
            err_key += err(key_only)
        return err_tiny < err_key

    def _distortion(
        self, i: int, truth: Gaussians, recon: Gaussians, emb: np.ndarray | None, decoder: Any
    ) -> float:
        """D: 8-bit SSE of the reconstruction against the ground truth over the rd views."""
        from ..render import render

        total = 0.0
        for cam in self.job.rig.rd:
            ref = render(truth, cam, background=self.job.background).image
            if decoder is None:
                img = render(recon, cam, background=self.job.background).image
            else:
                rgb = decoder.mlp(emb, unit_dirs(recon.means, cam.position))
                img = render(recon, cam, colors=rgb, background=self.job.background).image
            total += sse_8bit(img, ref)
        return total

    def _rate(self, i: int) -> float:
        gov = self.gov
        assert gov is not None
        return float(sum(v.nbytes for k, v in gov.tensors.items() if C.part_of(k)[0] == i))

    def _boxes(self, i: int, g: Gaussians) -> None:
        """Per-object boxes of means ± 3 × the largest scale (what culling must enclose)."""
        r = 3.0 * g.scales.max(axis=1, keepdims=True)
        lo, hi = g.means - r, g.means + r
        for k, o in enumerate(self.ids):
            s = self.slices[o]
            if s.stop > s.start:
                self.boxes[i, k, 0] = lo[s].min(axis=0)
                self.boxes[i, k, 1] = hi[s].max(axis=0)

    def _log(self, i: int, kind: str, t0: float, *, r: float, d: float, **parts: float) -> None:
        cpu = time.process_time()
        self.timings.append(
            {
                "frame": i,
                "kind": kind,
                "seconds": round(time.perf_counter() - t0, 4),
                "cpu_s": round(cpu - self._cpu, 4),
                **{k: round(v, 4) for k, v in parts.items()},
                "rate_bytes": r,
                "distortion_sse": d,
            }
        )
        self._cpu = cpu
        bar = self.job.bar
        if bar is not None:
            bar.set_postfix_str(f"{kind} {i}", refresh=False)
            bar.update(1)


def _tick(bar: Any) -> Callable[[int, int], None] | None:
    if bar is None:
        return None
    return lambda done, total: bar.update(done - bar.n)


def _close(bar: Any) -> None:
    if bar is not None:
        bar.close()


def _finite(x: float) -> float | None:
    return None if not np.isfinite(x) else round(float(x), 4)


def key_report(
    key_quality: Sequence[dict[str, Any]], image_psnr: Sequence[float], key_iters: int
) -> list[dict[str, Any]]:
    """Each key frame's record (``frame``, training ``iters``, ``warm``, ``colour_psnr_db``:
    per-Gaussian colour PSNR on the same stride of 20,000 Gaussians and directions for every
    key) with its ``image_psnr_db`` (``image_psnr[frame]``, the encoder-only quality) and
    ``short_db``, how far that falls below the first key frame's; where it is more than
    :data:`KEY_TOLERANCE_DB`, a ``reason`` says why (the summary's ``key_quality``)."""
    out: list[dict[str, Any]] = []
    if not key_quality:
        return out
    first = key_quality[0]
    img0 = float(image_psnr[first["frame"]])
    for k in key_quality:
        img = float(image_psnr[k["frame"]])
        short = img0 - img if np.isfinite(img0) and np.isfinite(img) else 0.0
        rec = {**k, "image_psnr_db": _finite(img), "short_db": round(max(0.0, short), 3)}
        if k is not first and short > KEY_TOLERANCE_DB:
            rec["reason"] = _key_reason(k, first, short, key_iters)
        out.append(rec)
    return out


def _key_reason(k: dict[str, Any], first: dict[str, Any], short: float, key_iters: int) -> str:
    """Why key frame ``k``'s image PSNR is ``short`` dB below the ``first`` key frame's."""
    fit, fit0 = (
        math.inf if x is None else float(x) for x in (k["colour_psnr_db"], first["colour_psnr_db"])
    )
    dc = fit0 - fit if math.isfinite(fit0) else 0.0
    if dc > KEY_TOLERANCE_DB and k["iters"] < key_iters:
        return (
            f"trained {k['iters']} warm steps, fewer than key_iters = {key_iters} "
            f"(encoder.key_warm_iters): its colour fit is {dc:.2f} dB below the first key frame's"
        )
    if dc > KEY_TOLERANCE_DB:
        return (
            f"trained as long as the first key frame ({k['iters']} steps) and its colour fit "
            f"is still {dc:.2f} dB below the first's: this frame's colours are harder to fit "
            "in that many steps"
        )
    return (
        f"its colour fit is within {KEY_TOLERANCE_DB} dB of the first key frame's "
        f"({fit:.2f} against {fit0:.2f} dB per Gaussian): the {short:.2f} dB are in what the "
        "quality cameras see at this frame, not in the key colour"
    )
