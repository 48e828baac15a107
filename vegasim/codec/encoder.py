"""The encoder pipeline behind ``vegasim encode``: a scenario in, a stream on disk out.

1. Build the scene (:func:`vegasim.scene.build_scene`) and the encoder's cameras from its
   training rig: ``rd_views`` evenly spaced views at ``rig_width`` for the distortion D,
   ``dyn_iters`` evenly spaced views at ``dyn_width`` for the gradient dynamicity, and
   ``quality_views`` views between the distortion views at the display resolution for the
   encoder-only quality.
2. Plan GOVs (:mod:`vegasim.codec.gov`: greedy RD, or fixed length) while encoding each frame
   through :class:`~vegasim.codec.framecoder.GovCoder`, which writes each GOV's chunk as the
   next one starts (memory is bounded by a GOV).
3. Read the finished stream back, GOV by GOV, and measure its encoder-only quality: every
   object decoded and rendered against the uncompressed frame from the same camera.
4. Write the manifest with the summary and rename the stream into place.

Streams are cached under ``vegasim.cache.cache_dir("streams")`` by a hash of the scene's
content, the encoder settings, the display size and background (the rig's aspect and the
quality cameras depend on them), the encoder's seed, the codec and :data:`ENCODER_VERSION`; a second
run with the same inputs encodes nothing. ``--out`` gets a copy of the cached stream.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import outdir
from ..cache import cache_dir
from ..errors import UserError
from . import container as C
from .framecoder import MODES, GovCoder, Job, Rig
from .gov import Plan, govs_from_keys, plan_fixed, plan_rd
from .stream import evaluate_quality, summarise

log = logging.getLogger(__name__)

ENCODER_VERSION = 4
"""Bump when the same inputs would encode to different bytes (invalidates cached streams)."""


@dataclass(frozen=True)
class EncodeResult:
    """What :func:`encode_scenario` produced."""

    path: Path
    manifest: C.Manifest
    cached: bool
    """True when nothing was encoded (the stream came from the cache or was already there)."""
    timings: list[dict[str, Any]] | None

    @property
    def summary(self) -> dict[str, Any]:
        return self.manifest.summary


def evenly(n: int, k: int, offset: float = 0.0) -> list[int]:
    """``k`` indices spread evenly over ``range(n)`` (all of them when k >= n), starting at
    ``offset`` of a step."""
    if k >= n:
        return list(range(n))
    return sorted({int(np.floor((j + offset) * n / k)) % n for j in range(k)})


def build_rig(scene: Any, scenario: Any) -> Rig:
    """The encoder's cameras (module docstring, step 1)."""
    cfg, r = scenario.encoder, scenario.render
    aspect = r.height / r.width

    def size(w: int) -> tuple[int, int]:
        return w, max(16, int(round(w * aspect)))

    full = scene.rig(*size(cfg.rig_width))
    if not full:
        raise UserError("the scene's training rig has no cameras", where="scene")
    rd = [full[i] for i in evenly(len(full), cfg.rd_views)]
    dyn_rig = scene.rig(*size(cfg.dyn_width))
    dyn = [dyn_rig[i] for i in evenly(len(dyn_rig), cfg.dyn_iters)]
    q_rig = scene.rig(r.width, r.height)
    quality = [q_rig[i] for i in evenly(len(q_rig), cfg.quality_views, offset=0.5)]
    origins = np.array([c.position for c in full], np.float32)
    return Rig(rd=rd, dyn=dyn, quality=quality, origins=origins)


def _display(scenario: Any) -> list:
    """The display settings an encode depends on: the rig's aspect and the quality views
    (width, height) and the background."""
    r = scenario.render
    return [r.width, r.height, list(r.background)]


def stream_key(
    scenario: Any, scene: Any, codec: str, key_frames: Sequence[int] | None = None
) -> str:
    """The cache key of a stream: a hash of everything that determines its bytes."""
    blob = json.dumps(
        {
            "encoder_version": ENCODER_VERSION,
            "format_version": C.FORMAT_VERSION,
            "codec": codec,
            "scene": scene.content_hash(),
            "encoder": scenario.encoder.model_dump(mode="json", exclude={"seed"}),
            "render": _display(scenario),
            "seed": scenario.encoder_seed,
            "key_frames": list(key_frames) if key_frames is not None else None,
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _cached_ok(path: Path, key: str, *, cache: bool = False) -> C.Manifest | None:
    """The manifest of a finished, intact stream at ``path`` with cache key ``key``, else
    None; a damaged cache entry (``cache``) is discarded with a warning, so it is rebuilt."""
    return C.verified_manifest(path, key, discard_damaged=cache)


def encode_scenario(
    scenario: Any,
    *,
    codec: str = "vega",
    out: str | Path | None = None,
    force: bool = False,
    progress: bool = True,
    key_frames: Sequence[int] | None = None,
    scene: Any = None,
) -> EncodeResult:
    """Encode ``scenario``'s scene with ``codec`` (``vega``, ``3dgs``, ``base``, ``big``,
    ``tiny``), or find it in the cache.

    :param out: also place the stream there (a copy of the cached one).
    :param force: encode again even when a cached stream exists.
    :param key_frames: use these key frames instead of planning (``base``, ``big`` and ``tiny``
        default to Vega's, encoding Vega first if it is not cached).
    :param scene: the scenario's scene (:func:`vegasim.scene.build_scene`) when the caller
        has built it already, as the player has: building a preset's Gaussians costs about a
        CPU-second, and a cached stream needs only the scene's content hash.
    """
    from ..scene import build_scene

    if codec not in MODES:
        raise UserError(
            f"unknown codec {codec!r} (expected one of {', '.join(MODES)})", where="--codec"
        )
    if codec in ("base", "big", "tiny") and key_frames is None:
        # Ablation rungs always take Vega's GOVs, so that they differ from it only in coding.
        vega = encode_scenario(scenario, codec="vega", progress=progress, scene=scene)
        key_frames = vega.summary["key_frames"]
    if scene is None:
        scene = build_scene(scenario)
    key = stream_key(scenario, scene, codec, key_frames)
    cached = cache_dir("streams") / f"{scene.name}-{codec}-{key}"
    target = Path(out) if out is not None else None
    # --out: only an empty folder or a stream is ever replaced, --force or not (vegasim.outdir).
    if target is not None and outdir.check(target, outdir.STREAM) == "ours" and not force:
        m = _cached_ok(target, key)
        if m is not None:
            return EncodeResult(target, m, True, None)
        raise UserError(
            "exists and holds a different stream (use --force to replace it)", where=str(target)
        )
    m = None if force else _cached_ok(cached, key, cache=True)
    timings = None
    was_cached = m is not None
    if m is None:
        m, timings = _encode(scenario, scene, codec, key, cached, progress, key_frames)
    if target is not None:
        _copy_stream(cached, target)
        m = C.StreamReader(target).manifest
        return EncodeResult(target, m, was_cached, timings)
    return EncodeResult(cached, m, was_cached, timings)


def _copy_stream(src: Path, dst: Path) -> None:
    """Copy a finished stream atomically (temporary name, then rename), marked as a stream
    export; a full or read-only disk is one line and leaves ``dst`` as it was."""
    with outdir.StagedDir(dst, outdir.STREAM) as staged, staged.writing():
        shutil.copytree(src, staged.tmp, dirs_exist_ok=True)
        staged.commit()


def _bars(enabled: bool):
    """(make_main_bar, make_sub_bar) for tqdm on stderr, or no-ops."""
    if not enabled:
        return (lambda desc, total: None), None
    from tqdm import tqdm

    def main(desc: str, total: int):
        return tqdm(
            total=total, desc=desc, unit="frame", file=sys.stderr, dynamic_ncols=True, position=0
        )

    def sub(desc: str, total: int):
        return tqdm(
            total=total,
            desc=desc,
            unit="it",
            file=sys.stderr,
            dynamic_ncols=True,
            leave=False,
            position=1,
        )

    return main, sub


def _encode(scenario, scene, codec, key, path, progress, key_frames) -> tuple[C.Manifest, list]:
    cfg = scenario.encoder
    mode = MODES[codec]
    t_start = time.perf_counter()
    rig = build_rig(scene, scenario)
    lo, hi = scene.bounds()
    from .colour import ColourSpec, padded_aabb

    spec = ColourSpec.from_config(cfg) if mode.colour == "hash" else None
    main_bar, sub_bar = _bars(progress)
    bar = main_bar(f"encode {scene.name} ({codec})", scene.n_frames)
    job = Job(
        scene=scene, cfg=cfg, mode=mode, rig=rig, background=tuple(scenario.render.background),
        seed=scenario.encoder_seed, aabb=padded_aabb(np.stack([lo, hi])),
        extent=float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)) / 2), spec=spec,
        bar=bar, sub_bar=sub_bar,
    )  # fmt: skip
    n = scene.n_frames
    with C.StreamWriter(path, force=True) as w:
        coder = GovCoder(job, w)
        plan = _plan(coder, n, cfg, codec, key_frames)
        coder.close()
        if bar is not None:
            bar.close()
        t_enc = time.perf_counter() - t_start
        settings = {
            "encoder": cfg.model_dump(mode="json"),
            "codec": codec,
            "colour_spec": spec.to_dict() if spec is not None else None,
            "render": _display(scenario),
            "seed": scenario.encoder_seed,
        }
        scene_info = {
            "name": scene.name,
            "content_hash": scene.content_hash(),
            "fps": scene.fps,
            "n_frames": n,
            "sh_degree": int(coder.frame(0).sh_degree),
        }
        objects = [C.ObjectEntry(o.id, o.name, o.n_gaussians) for o in scene.objects]

        def manifest(summary: dict) -> dict:
            return C.build_manifest(
                codec=codec, colour=mode.colour, settings=settings, scene=scene_info,
                objects=objects, govs=w.govs, frames=w.frames, bboxes=coder.boxes, summary=summary,
            )  # fmt: skip

        w.write_manifest(manifest({}))
        reader = C.StreamReader(w.tmp)
        qbar = main_bar(f"quality {scene.name} ({codec})", n)
        q = evaluate_quality(
            reader, scene.frame, rig.quality, background=job.background,
            progress=(lambda k: qbar.update(k)) if qbar is not None else None,
        )  # fmt: skip
        if qbar is not None:
            qbar.close()
        summary = _summary(reader.manifest, q, plan, coder, cfg, codec, key)
        w.write_manifest(manifest(summary))
        total_s = time.perf_counter() - t_start
        times = {"encode_s": round(t_enc, 3), "total_s": round(total_s, 3), "frames": coder.timings}
        (w.tmp / "timings.json").write_text(json.dumps(times, indent=1) + "\n")
        w.commit()
    m = C.StreamReader(path).manifest
    log.info("encoded %s (%s) in %.1f s: %s", scene.name, codec, total_s, path)
    return m, coder.timings


def _plan(coder: GovCoder, n: int, cfg: Any, codec: str, key_frames: Sequence[int] | None) -> Plan:
    if key_frames is not None:
        from .gov import Decision

        govs = govs_from_keys(n, list(key_frames))  # replayed through the oracle in order

        decisions = []
        for g in govs:
            c = coder.key(g.key_frame).cost(cfg.rd_lambda)
            decisions.append(Decision(g.key_frame, "key", "given", None, None, c))
            for f in g.residual_frames:
                c2 = coder.residual(f, g.key_frame).cost(cfg.rd_lambda)
                decisions.append(Decision(f, "residual", "given", None, c, c2))
        return Plan(govs, tuple(decisions))
    if codec == "3dgs" or cfg.gov == "fixed":
        return plan_fixed(n, coder, length=cfg.gov_length, lam=cfg.rd_lambda)
    return plan_rd(n, coder, lam=cfg.rd_lambda, window=cfg.rd_window, max_len=cfg.gov_length)


def _summary(
    m: C.Manifest, q: Any, plan: Plan, coder: GovCoder, cfg: Any, codec: str, key: str
) -> dict:
    s = summarise(m)
    s.update(q.stats())
    s["encoder_psnr_db"] = [round(x, 3) for x in q.psnr_db]
    s["encoder_ssim"] = [round(x, 5) for x in q.ssim]
    s["quality_cameras"] = q.cameras
    s["cache_key"] = key
    s["codec"] = codec
    s["gov_planner"] = (
        "given"
        if plan.decisions and plan.decisions[0].reason == "given"
        else ("fixed" if codec == "3dgs" or cfg.gov == "fixed" else "rd")
    )
    s["rd_lambda"] = cfg.rd_lambda
    s["rd_window"] = cfg.rd_window
    s["rd_costs"] = [
        {
            "frame": d.frame,
            "kind": d.kind,
            "reason": d.reason,
            "cost": round(d.cost, 1),
            "estimate": None if d.estimate is None else round(d.estimate, 1),
            "c_key": None if d.c_key is None else round(d.c_key, 1),
        }
        for d in plan.decisions
    ]
    s["distortion_sse"] = [t["distortion_sse"] for t in coder.timings]
    s["dynamicity_method"] = "displacement" if codec == "3dgs" else cfg.dynamicity
    s["dynamicity_report"] = coder.dyn_report
    s["key_quality"] = coder.key_report(q.psnr_db)
    return s
