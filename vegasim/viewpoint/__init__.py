"""Viewpoint traces (:mod:`.trace`: the trace, its CSV file, slerp between samples) and the
generators that make them (:mod:`.generators`: orbit, walk, seated, and the viewpoint a
scenario asks for)."""

from .generators import LOOK_AHEAD_M, default_viewpoint, orbit, seated, viewpoint_for, walk
from .trace import COLUMNS, DEFAULT_RATE_HZ, FOV_COLUMN, ViewpointTrace, look_rotation, slerp

__all__ = [
    "COLUMNS",
    "DEFAULT_RATE_HZ",
    "FOV_COLUMN",
    "LOOK_AHEAD_M",
    "ViewpointTrace",
    "default_viewpoint",
    "look_rotation",
    "orbit",
    "seated",
    "slerp",
    "viewpoint_for",
    "walk",
]
