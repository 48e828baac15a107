"""The player's knobs, gathered from a scenario's tables into one frozen record."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..scenario import Scenario


@dataclass(frozen=True)
class PlayerSettings:
    """Everything the engine reads besides the device, stream, policy and viewpoint."""

    target_fps: float = 30.0
    safety_margin: float = 0.1
    vsync_hz: float = 0.0
    max_fps: float = 0.0
    width: int = 480
    height: int = 270
    startup_s: float = 0.5
    rtt_ms: float = 20.0
    buffer_s: float = 10.0
    stall_allowance_s: float = 30.0
    loops: int = 1
    early_cull: bool = True
    proximity: str = "box"

    @staticmethod
    def from_scenario(sc: Scenario) -> PlayerSettings:
        p, n, r = sc.player, sc.network, sc.render
        return PlayerSettings(
            target_fps=p.target_fps,
            safety_margin=p.safety_margin,
            vsync_hz=p.vsync_hz,
            max_fps=getattr(p, "max_fps", 0.0),
            width=r.width,
            height=r.height,
            startup_s=n.startup_s,
            rtt_ms=n.rtt_ms,
            buffer_s=n.buffer_s,
            stall_allowance_s=getattr(n, "stall_allowance_s", 30.0),
            loops=getattr(p, "loops", 1),
            early_cull=getattr(p, "early_cull", True),
            proximity=getattr(p, "proximity", "box"),
        )
