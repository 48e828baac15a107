"""From an encoded stream to what the player uses: the timeline's layout, chunk checks.

:func:`layout_from_reader` reads a :class:`vegasim.codec.container.StreamReader`'s manifest into
a :class:`~.layout.StreamLayout`. Everything comes from the manifest except the objects' mean
Gaussian scales (the raster's tile-pair estimate needs them) and a sample of their Gaussians'
positions (their distance to the viewer), which are measured once from GOV 0's key frame and
cached by the manifest's hash (``cache_dir("layouts")``).

:func:`check_chunks` verifies every chunk's sha256 before the run starts (what a real player
does on reception, done up front so that the timeline is not slowed by hashing): the
engine then stops at the first corrupt chunk it needs, or conceals it
(``network.on_corrupt``).
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path
from typing import Any

import numpy as np

from ..cache import cache_dir, discard, write_atomic
from ..errors import UserError
from .layout import StreamLayout

log = logging.getLogger(__name__)


def manifest_hash(reader: Any) -> str:
    """A short hash of the stream's manifest file (it names every chunk's sha256)."""
    return hashlib.sha256((Path(reader.path) / "manifest.json").read_bytes()).hexdigest()[:16]


SAMPLES = 64  # Gaussians per object kept for its distance to the viewer


def _stride(n: int, k: int = SAMPLES) -> np.ndarray:
    """``k`` indices spread evenly over ``range(n)`` (repeats where ``n < k``)."""
    return np.linspace(0, max(n - 1, 0), k).round().astype(np.int64)


def key_frame_shape(reader: Any, mhash: str) -> tuple[np.ndarray, np.ndarray]:
    """From GOV 0's key frame, per object: the mean over its Gaussians of their largest
    linear scale [K], and :data:`SAMPLES` of its Gaussians' positions relative to its box
    centre [K, S, 3] (zeros for an object without Gaussians); cached on disk by manifest
    hash."""
    path = cache_dir("layouts") / f"{mhash}-shape.npz"
    n_obj = len(reader.manifest.objects)
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                scales, samples = z["scales"], z["samples"]
            if scales.shape == (n_obj,) and samples.shape == (n_obj, SAMPLES, 3):
                return scales, samples
            raise ValueError(
                f"shapes {scales.shape} and {samples.shape} are not those of {n_obj} objects"
            )
        except Exception as e:  # noqa: BLE001 (whatever a damaged zip raises: it is only a cache)
            discard(path, f"{path}: {type(e).__name__}: {e}")
    m = reader.manifest
    gov = reader.load_gov(0)
    box0 = np.asarray(m.bboxes[0], np.float64)  # [K, 2, 3]
    scales = np.zeros(len(m.objects))
    samples = np.zeros((len(m.objects), SAMPLES, 3))
    for k, o in enumerate(m.objects):
        if not o.n_gaussians:
            continue
        means, _, sc = (np.asarray(a) for a in gov.geometry(gov.key_frame, o.id)[:3])
        scales[k] = float(sc.max(axis=1).mean())
        samples[k] = means[_stride(len(means))] - 0.5 * (box0[k, 0] + box0[k, 1])
    write_atomic(
        path, lambda f: np.savez(f, scales=scales, samples=samples)
    )  # safe with concurrent runs
    return scales, samples


def layout_from_reader(reader: Any, name: str = "") -> StreamLayout:
    """The timeline layout of an encoded stream (see the module docstring)."""
    m = reader.manifest
    mhash = manifest_hash(reader)
    scales, samples = key_frame_shape(reader, mhash)
    ids = np.array(m.object_ids, np.int64)
    order = np.argsort(ids, kind="stable")
    if (order != np.arange(len(ids))).any():
        raise UserError("manifest objects must be in ascending id order", where=str(reader.path))
    pos = {int(o): i for i, o in enumerate(ids)}
    f, k = m.n_frames, len(ids)
    stored = np.zeros((f, k), bool)
    colour_key = np.full(f, -1, np.int64)
    key_bytes = np.zeros(f, np.int64)

    gov_start, chunk_bytes, dyn = [], [], np.zeros((len(m.govs), k))
    for gi, g in enumerate(m.govs):
        frames = g.frames
        if list(frames) != list(range(g.key_frame, g.key_frame + len(frames))):
            raise UserError(
                f"govs[{gi}]: frames must be contiguous and start at the key frame",
                where=str(reader.path),
            )
        gov_start.append(g.key_frame)
        chunk_bytes.append(g.nbytes)
        if g.dynamicity is not None:
            dyn[gi] = np.asarray(g.dynamicity, np.float64)
        for v in frames:
            fr = m.frames[v]
            for o in fr.stored_objects:
                stored[v, pos[int(o)]] = True
            src = m.key_colour_frame(v) if m.colour == "hash" else None
            if src is not None:  # the frame's key colour, and its size for a gov_switch
                parts = m.frames[src].parts
                colour_key[v] = src
                key_bytes[v] = int(parts.get("big_hash", 0)) + int(parts.get("mlp", 0))
        stored[g.key_frame] = True
    return StreamLayout(
        name=name or m.codec,
        content_hash=mhash,
        scene_hash=str(m.scene.get("content_hash", "")),
        fps=m.fps,
        object_ids=ids,
        gaussians=np.array([o.n_gaussians for o in m.objects], np.int64),
        mean_scale=scales,
        samples=samples,
        object_names=tuple(o.name for o in m.objects),
        boxes=np.asarray(m.bboxes, np.float64),
        gov_start=np.array(gov_start, np.int64),
        chunk_bytes=np.array(chunk_bytes, np.int64),
        dyn=np.clip(dyn, 0.0, 1.0),
        stored=stored,
        colour_key=colour_key,
        colour_key_bytes=key_bytes,
        colour="hash" if m.colour == "hash" else "sh",
        chunk_names=tuple(g.chunk for g in m.govs),
    )


def check_chunks(reader: Any) -> dict[int, str]:
    """GOV index -> the one-line error of each chunk that fails its checksum (or is missing)."""
    bad: dict[int, str] = {}
    for g in range(reader.n_govs):
        try:
            reader.verify_chunk(g)
        except UserError as e:
            bad[g] = str(e)
    return bad


def layout_from_scene(
    scene: Any,
    *,
    gov_length: int = 30,
    key_bytes: int = 24_425_000,
    residual_bytes: int = 131_072,
    frames: int | None = None,
) -> StreamLayout:
    """An approximate layout straight from a scene source, without encoding: exact Gaussian
    counts, boxes (from every frame's means) and mean scales; fixed GOVs of ``gov_length``;
    Vega-like chunk sizes (a big hash per GOV, a tiny hash per residual frame, the moving
    objects' attributes); dyn 1 for objects whose role is ``dynamic``, else 0. For timeline
    estimates (benchmarks) before a stream exists; a run plays the encoded stream's layout."""
    n = scene.n_frames if frames is None else min(frames, scene.n_frames)
    objs = scene.objects
    ids = np.array([o.id for o in objs], np.int64)
    boxes = np.zeros((n, len(objs), 2, 3))
    scales = np.zeros(len(objs))
    samples = np.zeros((len(objs), SAMPLES, 3))
    for v in range(n):
        g = scene.frame(v)
        idx = g.object_index
        for k, o in enumerate(ids):
            m = g.means[idx[int(o)]]
            boxes[v, k, 0], boxes[v, k, 1] = m.min(0), m.max(0)
            if v == 0 and len(m):
                scales[k] = float(g.scales[idx[int(o)]].max(axis=1).mean())
                samples[k] = m[_stride(len(m))] - 0.5 * (boxes[0, k, 0] + boxes[0, k, 1])
    moving = np.array([o.role == "dynamic" for o in objs])
    counts = np.array([o.n_gaussians for o in objs], np.int64)
    starts = np.arange(0, n, gov_length)
    lens = np.diff(np.append(starts, n))
    attr_bytes = int(counts[moving].sum()) * 11 * 4
    chunk = key_bytes + counts.sum() * 11 * 4 + (lens - 1) * (residual_bytes + attr_bytes)
    gov = np.repeat(np.arange(len(starts)), lens)
    stored = np.repeat(moving[None], n, 0)
    stored[starts] = True
    return StreamLayout(
        name=f"{scene.name}-approx",
        content_hash=f"{scene.content_hash()}-approx{gov_length}",
        fps=scene.fps,
        scene_hash=scene.content_hash(),
        object_ids=ids,
        gaussians=counts,
        mean_scale=scales,
        boxes=boxes,
        gov_start=starts,
        chunk_bytes=chunk.astype(np.int64),
        dyn=np.repeat(moving[None].astype(float), len(starts), 0),
        stored=stored,
        colour_key=starts[gov],
        colour_key_bytes=np.full(n, key_bytes),
        colour="hash",
        samples=samples,
        object_names=tuple(o.name for o in objs),
    )
