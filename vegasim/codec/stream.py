"""Reading a stream back: reconstructed frames, encoder-only quality, size summaries.

What a player does with every object computed (no scheduling): per GOV, the geometry of each
frame from :meth:`GovData.geometry`, colours from the decoder at the key-frame positions and
the current view direction (or explicit SH), rasterized. :func:`evaluate_quality` renders that
against the ground truth (the uncompressed frame from the same camera) for the encoder-only
quality of ``vegasim encode``; :func:`summarise` turns the manifest's sizes into the figures
of its summary table (which the manifest's reader checks against it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians, row_norms
from .container import GovData, Manifest, StreamReader

if TYPE_CHECKING:
    from .decode import MlpKind

BYTES_3DGS = 59 * 4  # per Gaussian per frame, as the paper counts per-frame 3DGS
COLOUR_SHARE_3DGS = 48 / 59  # SH floats of the 59


def unit_dirs(means: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Unit view directions [N, 3] float32 from a camera centre ``origin`` [3] to each mean
    [N, 3]: what the MLP (and explicit SH) is evaluated along. The one owner of this rule for
    the encoder's quality check and the player alike (:mod:`vegasim.tasks.colour`).

    Computed in float32, as the phone's GPU or NPU would from the stream's float32 means:
    the result is float32 either way (the MLP's input), and a float64 pass would add an
    [N, 3] float64 temporary (24 bytes a Gaussian) for a difference of an ulp or two
    (about 1e-7), far below the int8 MLP's steps and the tests' colour tolerances (1e-6).

    The length is :func:`~vegasim.gaussians.row_norms` in float32: the bits of
    ``np.linalg.norm(d, axis=1)`` at a fraction of its cost.
    """
    d = np.asarray(means, np.float32) - np.asarray(origin, np.float32)
    n = row_norms(d)[:, None]
    return d / np.where(n > 0, n, np.float32(1.0))


def sse_8bit(img: np.ndarray, ref: np.ndarray) -> float:
    """Sum of squared errors of two [H, W, 3] images on the 8-bit scale: both clipped to
    [0, 1] and multiplied by 255 (no rounding), summed over pixels and channels."""
    d = (np.clip(img, 0, 1).astype(np.float64) - np.clip(ref, 0, 1).astype(np.float64)) * 255.0
    return float(np.sum(d * d))


class FrameDecoder:
    """Reconstructs frames of one GOV: geometry, colours per camera, images.

    Holds the GOV's colour decoder and the key frame's embedding (static while no tiny hash
    is added), so that each frame costs one lookup at most and one MLP pass per view. A
    residual frame's tiny table is added only to the objects it applies to
    (:func:`~vegasim.codec.decode.tiny_applies`); the others keep the key embedding.
    """

    def __init__(self, gov: GovData, mlp: MlpKind = "fp32") -> None:
        self.gov = gov
        self.ids = gov.manifest.object_ids
        self.key_pos = (
            np.concatenate([gov.key_positions(o) for o in self.ids])
            if self.ids
            else np.zeros((0, 3), np.float32)
        )
        ends = np.cumsum([len(gov.key_positions(o)) for o in self.ids]).astype(np.int64)
        self.slices = {
            o: slice(int(b - len(gov.key_positions(o))), int(b)) for o, b in zip(self.ids, ends)
        }
        self._mlp = mlp
        self._decoders: dict[int | None, Any] = {}
        self._emb_key: dict[int | None, np.ndarray] = {}

    def geometry(self, frame: int) -> Gaussians:
        """Every object's Gaussians at ``frame`` (manifest order), with explicit SH for
        ``sh`` streams and a zero DC placeholder for ``hash`` streams."""
        parts = [self.gov.geometry(frame, o) for o in self.ids]
        n = sum(len(p[3]) for p in parts)
        oid = (
            np.concatenate([np.full(len(p[3]), o, np.int32) for o, p in zip(self.ids, parts)])
            if parts
            else np.zeros(0, np.int32)
        )
        if self.gov.colour == "sh":
            sh = np.concatenate([self.gov.sh(frame, o) for o in self.ids])
        else:
            sh = np.zeros((n, 1, 3), np.float32)
        cat = (
            (lambda i: np.concatenate([p[i] for p in parts]))
            if parts
            else (lambda i: np.zeros((0, 3)))
        )
        return Gaussians(cat(0), cat(1), cat(2), cat(3), sh, oid)

    def _decoder(self, frame: int) -> Any:
        from .decode import ColourDecoder

        big_frame = self.gov.manifest.key_colour_frame(frame)
        dec = self._decoders.get(big_frame)
        if dec is None:
            self._decoders = {
                big_frame: ColourDecoder(self.gov.spec, self.gov.big_colour(frame), mlp=self._mlp)
            }
            dec = self._decoders[big_frame]
        return dec

    def embedding(self, frame: int) -> np.ndarray:
        """Embeddings [N, L·F] of every Gaussian at ``frame`` (hash streams)."""
        from .decode import tiny_applies

        dec = self._decoder(frame)
        big_frame = self.gov.manifest.key_colour_frame(frame)
        if big_frame not in self._emb_key:
            self._emb_key = {big_frame: dec.embed(self.key_pos)}
        emb = self._emb_key[big_frame]
        res = self.gov.residual_colour(frame)
        if res is None:
            return emb
        emb = emb.copy()
        for o in self.ids:
            s = self.slices[o]
            if s.stop > s.start and tiny_applies(self.gov, frame, o):
                emb[s] = dec.embed(self.key_pos[s], res)
        return emb

    def render(
        self,
        frame: int,
        cameras: Sequence[Camera],
        background: Sequence[float],
        geometry: Gaussians | None = None,
    ) -> list[np.ndarray]:
        """Images [H, W, 3] of ``frame`` from each camera, every object computed."""
        from ..render import render

        g = geometry if geometry is not None else self.geometry(frame)
        if self.gov.colour == "sh":
            return [render(g, c, background=background).image for c in cameras]
        emb = self.embedding(frame)
        dec = self._decoder(frame)
        out = []
        for c in cameras:
            rgb = dec.mlp(emb, unit_dirs(g.means, c.position))
            out.append(render(g, c, colors=rgb, background=background).image)
        return out


@dataclass(frozen=True)
class EncoderQuality:
    """Encoder-only quality of a whole stream: PSNR and SSIM per frame, each the mean over the
    quality cameras (the manifest's summary). Not the player's per-shown-frame record,
    :class:`vegasim.playback.records.Quality`, the one ``Quality``: that one scores one image
    with the fused metric pass and per-object errors; this one a series for ``vegasim encode``.
    """

    psnr_db: tuple[float, ...]
    ssim: tuple[float, ...]
    cameras: int

    def stats(self) -> dict[str, float]:
        p, s = np.asarray(self.psnr_db), np.asarray(self.ssim)
        return {
            "encoder_psnr_mean": float(p.mean()) if p.size else math.nan,
            "encoder_psnr_min": float(p.min()) if p.size else math.nan,
            "encoder_ssim_mean": float(s.mean()) if s.size else math.nan,
            "encoder_ssim_min": float(s.min()) if s.size else math.nan,
        }


def evaluate_quality(
    reader: StreamReader,
    frame_source: Callable[[int], Gaussians],
    cameras: Sequence[Camera],
    *,
    background: Sequence[float] = (0.0, 0.0, 0.0),
    frames: Iterable[int] | None = None,
    progress: Callable[[int], None] | None = None,
) -> EncoderQuality:
    """PSNR and SSIM per frame of the stream against the uncompressed frames
    (``frame_source(i)``) rendered from the same ``cameras``; one GOV in memory at a time."""
    from ..render import render
    from ..render.metrics import psnr, ssim

    want = sorted(set(range(reader.n_frames) if frames is None else frames))
    ps, ss = [], []
    cur, dec = -1, None
    for f in want:
        g = reader.gov_of(f)
        if dec is None or g != cur:
            dec, cur = FrameDecoder(reader.load_gov(g)), g
        imgs = dec.render(f, cameras, background)
        truth = frame_source(f)
        fp, fs = [], []
        for img, cam in zip(imgs, cameras):
            ref = render(truth, cam, background=background).image
            fp.append(psnr(img, ref))
            fs.append(ssim(img, ref))
        ps.append(float(np.mean(fp)))
        ss.append(float(np.mean(fs)))
        if progress is not None:
            progress(1)
    return EncoderQuality(tuple(ps), tuple(ss), len(cameras))


def summarise(m: Manifest) -> dict[str, Any]:
    """Size figures of a stream from its manifest: bytes per frame (mean over all frames, and
    over key and residual frames, chunk headers included in the mean), the compression rate
    against per-frame 3DGS (59 float32 per Gaussian, the paper's count), sizes by part, GOV
    structure and the dynamic share of objects. A manifest's summary must agree with these
    (:func:`vegasim.codec.manifest_parse.parse_manifest` checks it)."""
    n = m.n_frames
    total = sum(g.nbytes for g in m.govs)
    payload = sum(f.nbytes for f in m.frames)
    key = [f.nbytes for f in m.frames if f.kind == "key"]
    res = [f.nbytes for f in m.frames if f.kind == "residual"]
    ref = m.n_gaussians * BYTES_3DGS
    parts: dict[str, int] = {}
    for f in m.frames:
        for k, v in f.parts.items():
            parts[k] = parts.get(k, 0) + v
    colour = sum(v for k, v in parts.items() if k in ("big_hash", "tiny_hash", "mlp", "sh"))
    dyn = [
        len(g.dynamic_objects) / max(1, len(m.objects)) for g in m.govs if g.dynamicity is not None
    ]
    mean = total / n if n else 0.0
    return {
        "frames": n,
        "gaussians": m.n_gaussians,
        "objects": len(m.objects),
        "bytes_total": total,
        "bytes_per_frame_mean": mean,
        "bytes_per_key_frame": float(np.mean(key)) if key else 0.0,
        "bytes_per_residual_frame": float(np.mean(res)) if res else 0.0,
        "bytes_header_overhead": total - payload,
        "bytes_3dgs_per_frame": ref,
        "compression_rate": 1.0 - mean / ref if ref else math.nan,
        "colour_share_3dgs": COLOUR_SHARE_3DGS,
        "colour_share": colour / payload if payload else 0.0,
        "bytes_by_part": dict(sorted(parts.items())),
        "key_frames": [g.key_frame for g in m.govs],
        "gov_lengths": [len(g.frames) for g in m.govs],
        "dynamic_share": float(np.mean(dyn)) if dyn else math.nan,
    }
