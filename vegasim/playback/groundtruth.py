"""Ground truth: the uncompressed Gaussians of a video frame rendered from the same viewpoint.

The scene's own Gaussians (explicit SH, every object) are rendered with the reference
renderer's fast path at the run's resolution, with the object map (the object of the
Gaussian with the largest blend weight per pixel) that per-object errors need.

Entries are cached on disk under ``cache_dir("groundtruth")/<scene hash>/`` by video frame
and an exact hash of the camera (pose, intrinsics, size) and background, so that reruns and
policies that see the same viewpoint at the same frame share them. Images are stored clipped
to [0, 1] as uint16 (every metric clips to [0, 1] first, so this loses nothing a metric
can see: 1/65535 is far below 8-bit display precision), object maps as int16 (int32 where
an object id does not fit).

An entry is written to a temporary name unique to the process and renamed into place
(:func:`vegasim.cache.write_atomic`), so concurrent runs sharing a cache never collide; one
that cannot be read back as a frame of the camera's size (a damaged or truncated file) is
discarded with a warning and rendered again.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..cache import cache_dir, discard, remove_stale_temps, write_atomic
from ..camera import Camera


def camera_key(camera: Camera) -> str:
    """An exact hash of everything about a camera that changes its image."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(camera.rotation, np.float64).tobytes())
    h.update(np.ascontiguousarray(camera.position, np.float64).tobytes())
    h.update(np.array([camera.width, camera.height, camera.fx, camera.fy], np.float64).tobytes())
    return h.hexdigest()[:24]


class GroundTruth:
    """Ground-truth images of ``scene`` (a :class:`vegasim.scene.SceneSource`), cached."""

    def __init__(self, scene: Any, background: Sequence[float], *, use_cache: bool = True) -> None:
        self.scene = scene
        self.background = tuple(float(x) for x in background)
        self.dir: Path | None = None
        if use_cache:
            bg = hashlib.sha256(np.array(self.background).tobytes()).hexdigest()[:8]
            self.dir = cache_dir("groundtruth") / f"{scene.content_hash()}-{bg}"
            self.dir.mkdir(parents=True, exist_ok=True)
            remove_stale_temps(self.dir)
        self._frame: tuple[int, Any] | None = None
        self.hits = self.misses = 0

    def _gaussians(self, v: int) -> Any:
        if self._frame is None or self._frame[0] != v:
            self._frame = (v, self.scene.frame(v))
        return self._frame[1]

    def get(self, v: int, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """``(image [H, W, 3] float32 in [0, 1], object_map [H, W] int32)`` of frame ``v``."""
        path = self.dir / f"{v:05d}-{camera_key(camera)}.npz" if self.dir is not None else None
        if path is not None:
            hit = _load(path, camera)
            if hit is not None:
                self.hits += 1
                return hit
        from ..render import render

        out = render(self._gaussians(v), camera, background=self.background, object_map=True)
        img = np.clip(out.image, 0.0, 1.0)
        omap = out.object_map
        assert omap is not None  # asked for above
        self.misses += 1
        if path is not None:
            q = np.round(img * 65535.0).astype(np.uint16)
            small = omap.size == 0 or (omap.min() >= -32768 and omap.max() <= 32767)
            stored = omap.astype(np.int16 if small else np.int32)
            write_atomic(path, lambda f: np.savez(f, image=q, object_map=stored))
            img = _unquantize(q)  # what a cache hit would give: reruns agree
        return img, omap


def _load(path: Path, camera: Camera) -> tuple[np.ndarray, np.ndarray] | None:
    """A cached entry as (image, object map), or None: absent, or damaged (then discarded)."""
    if not path.exists():
        return None
    shape = (int(camera.height), int(camera.width))
    try:
        with np.load(path, allow_pickle=False) as z:
            img, omap = z["image"], z["object_map"]
        if (
            img.dtype != np.uint16
            or img.shape != (*shape, 3)
            or omap.dtype not in (np.int16, np.int32)
            or omap.shape != shape
        ):
            raise ValueError(
                f"holds {img.dtype} {img.shape} and {omap.dtype} {omap.shape}, "
                f"not a {shape[1]}x{shape[0]} frame"
            )
    # Whatever a damaged zip raises (BadZipFile, EOFError, zlib.error, OSError, ValueError,
    # KeyError, ...), the entry is only a cache: it is rendered again.
    except Exception as e:  # noqa: BLE001
        discard(path, f"{path}: {type(e).__name__}: {e}")
        return None
    return _unquantize(img), omap.astype(np.int32)


def _unquantize(q: np.ndarray) -> np.ndarray:
    """A stored uint16 image as float32 in [0, 1]: ``float32(q) / 65535`` in float32 (the
    same bits as ``q.astype(np.float32) / 65535.0``), converted inside the division's loop
    rather than into a second frame-sized temporary."""
    out: np.ndarray = np.divide(q, np.float32(65535.0), dtype=np.float32)
    return out
