"""What ``vegasim paper`` runs: the paper's protocol as sweeps, at full size or ``--quick``.

Each dataset's analogue is played from its fixed, held-out test camera
(``scenarios/<preset>-testcam.toml``: one pose for the whole video, the S24, a 30 FPS target;
docs/paper.md says how the camera was chosen). Two sweeps per scene:

* **main**: (policy, configuration) in ``all`` on CPU+GPU+NPU (Vega (Base): every object
  computed every frame), ``vega`` on CPU, CPU+GPU and CPU+GPU+NPU, ``random`` on CPU+GPU+NPU;
  × both phones × the run seeds (replicates of the run on one stream, paired across policies
  by seed). Table 1, Table 2 and Fig. 12 are read from it.
* **ablation**: ``all`` on the S24 playing each rung of the encoder ladder (``base``, ``big``,
  ``tiny``, ``vega``: :mod:`vegasim.codec.ablation`), one seed: Fig. 11's size per frame and
  PSNR from the test camera.

Fig. 17 needs no run: it is read from the device profiles' latency models.

``--quick`` keeps every experiment and shrinks the work (:data:`QUICK`): fewer video frames,
a twentieth of the Gaussians, a quarter of the display's width and height, a smaller and
shorter-trained codec, two seeds. Nothing is tuned towards the paper's numbers: both settings
are fixed here and the page prints them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

SCENARIOS = MappingProxyType({"kitchen": "kitchen-testcam", "court": "court-testcam"})
"""vegasim preset -> its test-camera scenario (the paper's protocol)."""

DEVICES = ("galaxy-s24", "galaxy-s25")
CONFIGS = ("cpu", "cpu+gpu", "cpu+gpu+npu")
TARGET = "cpu+gpu+npu"
MAIN_POINTS = (
    ("all", TARGET),
    ("vega", "cpu"),
    ("vega", "cpu+gpu"),
    ("vega", TARGET),
    ("random", TARGET),
)
"""(player.policy, device.config) of the main sweep: Base, Table 2's three, Fig. 12's random."""
RUNGS = ("base", "big", "tiny", "vega")
"""Fig. 11's ladder: Base (explicit SH), +big hash, +tiny hash, +dynamicity filtering (Vega)."""


@dataclass(frozen=True)
class Settings:
    """One size of the experiments: seeds, per-scene overrides, and what was reduced."""

    name: str
    seeds: int
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    reduced: tuple[str, ...] = ()

    def scene_overrides(self, scene: str, extra: Mapping[str, Any] | None = None) -> dict:
        return {**dict(self.overrides.get(scene, {})), **dict(extra or {})}


FULL = Settings("full", seeds=5)
"""The shipped test-camera scenarios as they are (every frame, every Gaussian, the display's
resolution, the shipped codec), five run seeds."""

_QUICK_CODEC = {
    # The codec quickstart.toml ships for a 50K-Gaussian demo (docs/benchmarks/encode.md).
    "encoder.big_log2_table": 16,
    "encoder.key_iters": 200,
    "encoder.residual_iters": 10,
    "encoder.batch": 8192,
    "encoder.rd_views": 2,
    "encoder.quality_views": 1,
    "encoder.dyn_width": 160,
    "encoder.dyn_iters": 4,
    "encoder.rig_width": 160,
}
QUICK_FRAMES = 12
QUICK_SCALE = 0.05
QUICK = Settings(
    "quick",
    seeds=2,
    overrides={
        "kitchen": {
            "scene.frames": QUICK_FRAMES,
            "scene.scale": QUICK_SCALE,
            "render.width": 338,
            "render.height": 254,
            **_QUICK_CODEC,
        },
        "court": {
            "scene.frames": QUICK_FRAMES,
            "scene.scale": QUICK_SCALE,
            "render.width": 160,
            "render.height": 90,
            **_QUICK_CODEC,
        },
    },
    reduced=(
        f"{QUICK_FRAMES} video frames of each scene (kitchen has 300, court 150)",
        f"scene.scale {QUICK_SCALE}: a twentieth of the Gaussians (each object keeps at least 64)",
        "a quarter of the display's width and height (kitchen 338x254, court 160x90)",
        "quickstart's small codec: a 2^16 big hash, 200 key / 10 residual iterations, "
        "2 distortion and 1 quality views, 160-pixel rig and dynamicity images",
        "2 run seeds instead of 5",
        "with a twentieth of the Gaussians a frame is far less work than the paper's, so the "
        "frame rates, and what the policies must leave out at 30 FPS, are not the paper's",
    ),
)
