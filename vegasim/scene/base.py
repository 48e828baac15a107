"""What every scene source gives the rest of vegasim.

A scene is a video of Gaussians grouped into objects. Frames are produced on demand
(``frame(i)``), never the whole video at once, and deterministically: the same source and
the same parameters give the same arrays, byte for byte.

Gaussian identity is stable: every frame holds the same Gaussians of each object in the same
order (object ``k``'s j-th Gaussian at frame 10 is the same Gaussian as at frame 0). The
encoder relies on this to look up key-frame (canonical) positions and to train residuals.
"""

from __future__ import annotations

import hashlib
import json
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians

Role = Literal["background", "static", "dynamic"]


@dataclass(frozen=True)
class ObjectInfo:
    """One object of a scene. ``role`` is what the scene's author meant (a generator knows
    which objects move); the encoder measures dynamicity itself and never reads it."""

    id: int
    name: str
    role: Role
    n_gaussians: int


class SceneSource(ABC):
    """A video of Gaussians: on-demand frames plus what is needed to film and encode it."""

    name: str
    fps: float
    n_frames: int

    @property
    @abstractmethod
    def objects(self) -> tuple[ObjectInfo, ...]:
        """The objects, in ascending id order."""

    @abstractmethod
    def frame(self, index: int) -> Gaussians:
        """Frame ``index`` (0 <= index < n_frames), Gaussians ordered by object then identity."""

    @abstractmethod
    def params(self) -> dict:
        """Everything that determines the frames, as JSON-able data (for the content hash)."""

    @abstractmethod
    def rig(self, width: int, height: int) -> list[Camera]:
        """The training camera rig the encoder supervises with (ground-truth views)."""

    @abstractmethod
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (lo [3], hi [3]) of the whole video, for placing cameras."""

    def content_hash(self) -> str:
        """A short hash of :meth:`params`: equal hashes mean equal frames."""
        blob = json.dumps({"type": type(self).__name__, **self.params()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def n_gaussians(self) -> int:
        """Gaussians per frame (constant over the video)."""
        return sum(o.n_gaussians for o in self.objects)

    def check_index(self, index: int) -> int:
        if not 0 <= index < self.n_frames:
            raise IndexError(f"frame {index} out of range 0..{self.n_frames - 1} for {self.name}")
        return index
