"""What the timeline needs to know about a stream: its layout, read from the manifest.

The DES side of the player never decodes anything: it needs each object's Gaussian count and
mean scale, its bounding box at every frame, the GOV structure (first frame, chunk bytes),
which key colour (big hash + MLP) each frame decodes with and its size (a switch loads it),
which objects each frame stores attributes of, the dynamicity per GOV and object, and a
sample of each object's Gaussians for its distance to the viewer. :class:`StreamLayout` holds
exactly that, as read-only arrays; :func:`vegasim.playback.content.layout_from_reader` fills
it from an encoded stream's manifest, and :func:`synthetic_layout` builds a hand-made one for
tests and benchmarks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Colour = Literal["hash", "sh"]


def _ro(a: np.ndarray, dtype: type) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class StreamLayout:
    """The manifest data the timeline uses (see the module docstring).

    ``colour = "hash"``: a Vega-style stream, computing an object is hash → MLP and sort.
    ``colour = "sh"``: explicit SH (per-frame 3DGS, the ``base`` ablation): computing an
    object is its sort only; nothing to decode.
    ``stored[v, k]``: frame ``v`` carries object ``k``'s non-colour attributes (every object
    at a key frame; the dynamic ones in a residual frame; all of them every frame in
    per-frame 3DGS). ``colour_key[v]`` is the frame whose key colour frame ``v`` decodes
    with (-1: none), ``colour_key_bytes[v]`` its size: the player pays a ``gov_switch`` when
    the key colour in use changes.
    """

    name: str
    content_hash: str
    fps: float
    object_ids: np.ndarray  # [K] int64, ascending
    gaussians: np.ndarray  # [K] int64
    mean_scale: np.ndarray  # [K] float64, mean largest linear scale
    boxes: np.ndarray  # [F, K, 2, 3] float64, per-frame (lo, hi)
    gov_start: np.ndarray  # [G] int64, first frame of each GOV, gov_start[0] = 0
    chunk_bytes: np.ndarray  # [G] int64
    dyn: np.ndarray  # [G, K] float64 in [0, 1]
    stored: np.ndarray  # [F, K] bool
    colour_key: np.ndarray  # [F] int64, -1 for none
    colour_key_bytes: np.ndarray  # [F] int64
    colour: Colour = "hash"
    chunk_names: tuple[str, ...] = ()
    object_names: tuple[str, ...] = ()
    """Each object's name, in ``object_ids`` order (empty: unnamed)."""
    scene_hash: str = ""
    """Content hash of the scene the stream was encoded from (the manifest's
    ``scene.content_hash``; empty where unknown, as for a hand-made layout)."""
    samples: np.ndarray | None = None
    """[K, S, 3] float64: positions of S of each object's Gaussians (an even stride over them,
    at the first frame) relative to the object's box centre there; they follow the box centre
    from frame to frame (:meth:`distance`). None: the box's 8 corners and its centre."""
    _gov_of: np.ndarray = field(init=False, repr=False)
    """[F] int64: each frame's GOV (set in ``__post_init__``, read by :meth:`gov_of`)."""

    def __post_init__(self) -> None:
        k = len(self.object_ids)
        f = int(np.asarray(self.boxes).shape[0])
        g = len(self.gov_start)
        for name, dtype in (
            ("object_ids", np.int64),
            ("gaussians", np.int64),
            ("mean_scale", np.float64),
            ("boxes", np.float64),
            ("gov_start", np.int64),
            ("chunk_bytes", np.int64),
            ("dyn", np.float64),
            ("stored", bool),
            ("colour_key", np.int64),
            ("colour_key_bytes", np.int64),
        ):
            object.__setattr__(self, name, _ro(getattr(self, name), dtype))
        assert self.gaussians.shape == (k,) and self.mean_scale.shape == (k,), (
            "gaussians, mean_scale: [K]"
        )
        assert self.boxes.shape == (f, k, 2, 3), f"boxes: [F, K, 2, 3], got {self.boxes.shape}"
        assert g >= 1 and self.gov_start[0] == 0 and (np.diff(self.gov_start) > 0).all(), (
            "gov_start"
        )
        assert self.gov_start[-1] < f, "every GOV needs a frame"
        assert self.chunk_bytes.shape == (g,), "chunk_bytes: [G]"
        assert self.dyn.shape == (g, k), "dyn: [G, K]"
        assert self.stored.shape == (f, k), "stored: [F, K]"
        assert self.colour_key.shape == (f,) and self.colour_key_bytes.shape == (f,), (
            "colour_key(_bytes): [F]"
        )
        samples = self.samples
        if samples is None:
            lo, hi = self.boxes[0, :, 0], self.boxes[0, :, 1]  # [K, 3]
            half = 0.5 * (hi - lo)
            signs = np.array(
                [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)] + [[0, 0, 0]], float
            )
            samples = signs[None] * half[:, None]
        samples = _ro(samples, np.float64)
        object.__setattr__(self, "samples", samples)
        assert samples.ndim == 3 and samples.shape[0] == k and samples.shape[2] == 3, (
            f"samples: [K, S, 3], got {samples.shape}"
        )
        assert not self.object_names or len(self.object_names) == k, "object_names: [K] or empty"
        if not self.chunk_names:
            object.__setattr__(self, "chunk_names", tuple(f"gov{i:04d}" for i in range(g)))
        object.__setattr__(
            self, "_gov_of", np.repeat(np.arange(g), np.diff(np.append(self.gov_start, f)))
        )

    @property
    def n_frames(self) -> int:
        return int(self.boxes.shape[0])

    @property
    def n_objects(self) -> int:
        return int(self.object_ids.shape[0])

    @property
    def n_govs(self) -> int:
        return int(self.gov_start.shape[0])

    def gov_of(self, frame: int) -> int:
        """The GOV holding video frame ``frame``."""
        return int(self._gov_of[frame])

    def gov_frames(self, g: int) -> tuple[int, int]:
        """``[first, end)`` video frames of GOV ``g``."""
        end = int(self.gov_start[g + 1]) if g + 1 < self.n_govs else self.n_frames
        return int(self.gov_start[g]), end

    def distance(self, frame: int, point: np.ndarray) -> np.ndarray:
        """Per object [K], the mean distance from ``point`` [3] to its sampled Gaussians at
        video frame ``frame`` (the samples moved with the object's box centre): "how close
        the Gaussians forming an object are to the viewpoint" (paper §6.3)."""
        b = self.boxes[frame]
        pts = 0.5 * (b[:, 0] + b[:, 1])[:, None, :] + self.samples  # [K, S, 3]
        d = pts - np.asarray(point, np.float64).reshape(1, 1, 3)
        dist: np.ndarray = np.sqrt((d * d).sum(axis=2)).mean(axis=1)
        return dist

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    def bitrate_mbps(self) -> float:
        """Mean bitrate of the stream (all chunks over the video's duration)."""
        return float(self.chunk_bytes.sum()) * 8e-6 / self.duration_s


def synthetic_layout(
    *,
    n_objects: int = 6,
    n_frames: int = 60,
    gaussians: Sequence[int] | int = 5000,
    gov_length: int = 30,
    fps: float = 30.0,
    chunk_bytes: Sequence[int] | int | None = None,
    switch_bytes: int = 24_400_000,
    dyn: Sequence[float] | None = None,
    dyn_threshold: float = 0.5,
    spacing: float = 1.5,
    size: float = 0.5,
    mean_scale: float = 0.01,
    motion: float = 0.2,
    colour: Colour = "hash",
    name: str = "synthetic",
) -> StreamLayout:
    """A hand-made layout: objects on a line along x at z = 4, ``spacing`` apart, boxes of
    side ``size``; dynamic objects (``dyn > dyn_threshold``) bob up and down by ``motion``.
    Chunk bytes default to a Vega-like GOV: 24.4 MB big hash + 0.125 MB per residual frame.
    """
    k = n_objects
    counts = (
        np.full(k, gaussians, np.int64)
        if np.isscalar(gaussians)
        else np.asarray(gaussians, np.int64)
    )
    dyn_v = np.linspace(1.0, 0.0, k) if dyn is None else np.asarray(dyn, np.float64)
    starts = np.arange(0, n_frames, gov_length)
    g = len(starts)
    x = (np.arange(k) - (k - 1) / 2) * spacing
    centres = np.stack([x, np.zeros(k), np.full(k, 4.0)], axis=1)  # [K, 3]
    t = np.arange(n_frames)[:, None] / fps  # [F, 1]
    moving = dyn_v > dyn_threshold
    dy = motion * np.sin(2 * np.pi * 0.5 * t) * moving[None]  # [F, K]
    c = np.repeat(centres[None], n_frames, 0)
    c[..., 1] += dy
    boxes = np.stack([c - size / 2, c + size / 2], axis=2)  # [F, K, 2, 3]
    if chunk_bytes is None:
        lens = np.diff(np.append(starts, n_frames))
        cb = switch_bytes + (lens - 1) * 125_000
    else:
        cb = (
            np.full(g, chunk_bytes, np.int64)
            if np.isscalar(chunk_bytes)
            else np.asarray(chunk_bytes)
        )
    gov = np.repeat(np.arange(g), np.diff(np.append(starts, n_frames)))
    key = starts[gov]
    stored = np.repeat(moving[None], n_frames, 0)
    stored[starts] = True
    return StreamLayout(
        name=name,
        content_hash=f"synthetic-{k}-{n_frames}-{int(counts.sum())}-{gov_length}",
        fps=fps,
        object_ids=np.arange(k),
        gaussians=counts,
        mean_scale=np.full(k, mean_scale),
        boxes=boxes,
        gov_start=starts,
        chunk_bytes=cb,
        dyn=np.repeat(dyn_v[None], g, 0),
        stored=stored,
        colour_key=key if colour == "hash" else np.full(n_frames, -1),
        colour_key_bytes=np.full(n_frames, switch_bytes if colour == "hash" else 0),
        colour=colour,
    )
