"""Synthetic full-scene 3DGS videos: rooms with furniture, people, a dog, balls and flames.

The generator places flat, surface-aligned Gaussians on procedural shapes
(:mod:`.surfaces`) with procedural textures (:mod:`.textures`) and baked lighting plus
view-dependent SH (:mod:`.shading`), groups them into objects (:mod:`.objects`,
:mod:`.props`, :mod:`.actors`) and poses the moving ones per frame (:mod:`.scene`). The
presets (:mod:`.presets`) are analogues of the paper's Neu3D and Panoptic videos.

Entry point: :func:`build_preset` (``vegasim.scene.build_scene`` calls it for
``scene.source = "preset"``).
"""

from .presets import PRESETS, build_preset
from .scene import GENERATOR_VERSION, SynthScene

__all__ = ["PRESETS", "build_preset", "SynthScene", "GENERATOR_VERSION"]
