"""Training camera rigs: where the ground-truth views the encoder supervises with come from.

- :func:`front_arc`: the Neu3D capture, about 20 cameras on an arc in front of the scene,
  all looking at its centre;
- :func:`dome`: the Panoptic Studio capture, cameras spread over the upper part of a sphere
  around the scene, looking in.

Both return :class:`vegasim.camera.Camera` s named ``cam_00``, ``cam_01``, ... built with
``Camera.look_at`` (y-up by default; pass ``up=(0, -1, 0)`` for COLMAP-style y-down scenes).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..camera import Camera


def _basis(up: ArrayLike, facing: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit up, front (``facing`` made orthogonal to up) and side vectors."""
    u = np.asarray(up, np.float64)
    u = u / np.linalg.norm(u)
    f = np.asarray(facing, np.float64)
    f = f - (f @ u) * u
    if np.linalg.norm(f) < 1e-9:
        raise ValueError("rig: facing direction is parallel to up")
    f = f / np.linalg.norm(f)
    return u, f, np.cross(u, f)


def front_arc(
    center: ArrayLike,
    radius: float,
    *,
    n: int = 20,
    width: int,
    height: int,
    fov_x_deg: float = 60.0,
    arc_deg: float = 120.0,
    height_offset: float = 0.0,
    up: ArrayLike = (0.0, 1.0, 0.0),
    facing: ArrayLike = (0.0, 0.0, 1.0),
) -> list[Camera]:
    """``n`` cameras evenly spread over an ``arc_deg`` arc of ``radius`` around ``center``,
    on the ``facing`` side (the scene's front), ``height_offset`` above the centre along
    ``up``, each looking at ``center``."""
    if n < 1 or radius <= 0:
        raise ValueError("front_arc needs n >= 1 and radius > 0")
    c = np.asarray(center, np.float64)
    u, f, s = _basis(up, facing)
    angles = np.radians(np.linspace(-arc_deg / 2, arc_deg / 2, n)) if n > 1 else np.zeros(1)
    cams = []
    for k, a in enumerate(angles):
        eye = c + radius * (math.cos(a) * f + math.sin(a) * s) + height_offset * u
        cams.append(
            Camera.look_at(
                eye, c, width=width, height=height, fov_x_deg=fov_x_deg, up=u, name=f"cam_{k:02d}"
            )
        )
    return cams


def dome(
    center: ArrayLike,
    radius: float,
    *,
    n: int = 31,
    width: int,
    height: int,
    fov_x_deg: float = 60.0,
    min_elev_deg: float = 5.0,
    max_elev_deg: float = 65.0,
    up: ArrayLike = (0.0, 1.0, 0.0),
) -> list[Camera]:
    """``n`` cameras spread evenly (a Fibonacci spiral, equal area per camera) over the
    zone of a sphere of ``radius`` between two elevations above ``center``, looking at it.
    The top is left open: a camera straight overhead has no defined "up"."""
    if n < 1 or radius <= 0:
        raise ValueError("dome needs n >= 1 and radius > 0")
    if not -90 < min_elev_deg < max_elev_deg < 90:
        raise ValueError("dome needs -90 < min_elev_deg < max_elev_deg < 90")
    c = np.asarray(center, np.float64)
    up_z = float(np.asarray(up, np.float64)[2])
    u, f, s = _basis(up, (0.0, 0.0, 1.0) if abs(up_z) < 0.9 else (1.0, 0.0, 0.0))
    z0, z1 = math.sin(math.radians(min_elev_deg)), math.sin(math.radians(max_elev_deg))
    golden = math.pi * (3 - math.sqrt(5))
    cams = []
    for k in range(n):
        h = z0 + (z1 - z0) * (k + 0.5) / n  # equal-area bands
        ring = math.sqrt(1 - h * h)
        a = k * golden
        eye = c + radius * (h * u + ring * (math.cos(a) * f + math.sin(a) * s))
        cams.append(
            Camera.look_at(
                eye, c, width=width, height=height, fov_x_deg=fov_x_deg, up=u, name=f"cam_{k:02d}"
            )
        )
    return cams
