"""Scene sources: where each frame's Gaussians come from.

:func:`build_scene` turns a scenario's ``[scene]`` table into a
:class:`~vegasim.scene.base.SceneSource`:

- ``source = "preset"``: a built-in synthetic video (:func:`vegasim.scene.synth.build_preset`);
- ``source = "ply-sequence"``: a folder of per-frame 3DGS PLYs (:class:`~.sequence.PlySequence`);
- ``source = "ply-motion"``: one PLY animated by scripted motions (:class:`~.sequence.PlyMotion`).

Sources are imported lazily so that ``import vegasim.scene`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import ObjectInfo, SceneSource

if TYPE_CHECKING:
    from ..scenario import Scenario

__all__ = ["ObjectInfo", "SceneSource", "build_scene"]


def build_scene(scenario: Scenario) -> SceneSource:
    """The scene source a scenario describes, truncated to ``scene.frames`` (0: all)."""
    sc = scenario.scene
    where = scenario.source_file or None
    if sc.source == "preset":
        from .synth import build_preset

        return build_preset(sc.preset, seed=scenario.scene_seed, scale=sc.scale, frames=sc.frames)
    labels = scenario.resolve_path(sc.labels, "scene.labels") if sc.labels else None
    path = scenario.resolve_path(sc.path, "scene.path")
    if sc.source == "ply-sequence":
        from .sequence import PlySequence

        return PlySequence(
            path, labels, fps=sc.fps, frames=sc.frames,
            cluster_objects=sc.cluster_objects, seed=scenario.scene_seed, up=sc.up, front=sc.front,
        )  # fmt: skip
    if sc.source == "ply-motion":
        from .sequence import PlyMotion

        return PlyMotion(
            path, labels, sc.motions, fps=sc.fps, duration_s=sc.duration_s, frames=sc.frames,
            cluster_objects=sc.cluster_objects, seed=scenario.scene_seed, where=where,
            up=sc.up, front=sc.front,
        )  # fmt: skip
    raise AssertionError(f"unhandled scene.source {sc.source!r}")  # the schema forbids others
