"""What vegasim can represent: the ranges every input is checked against where it comes in.

Every number a scenario, a device profile, a bandwidth or viewpoint trace, a PLY or a
``cameras.json`` brings in is checked at the edge (where it is read) against these limits, so
that a value the code cannot represent is a one-line :class:`~vegasim.errors.UserError`
naming the file and the key, never an overflow, a hang or a crash deep inside a run
(docs/reliability.md, "What is checked where"). The limits are far beyond any real input:
they exist to stop the absurd (``inf``, ``1e300``), not to second-guess experiments.
"""

from __future__ import annotations

import math
import os

MAX_SIM_NS = 1 << 53
"""Simulated time is integer nanoseconds held exactly in float64 up to 2**53 ns (104 days)."""
MAX_SIM_S = MAX_SIM_NS / 1e9

MAX_COORD_M = 1e6
"""World coordinates (Gaussian means, camera and viewpoint positions) within ±1000 km: float32
still resolves 6 cm there, so depth sorting and projection stay meaningful."""
LOG_SCALE_MIN = -80.0
"""Smallest PLY log-scale (e^-80 ≈ 1.8e-35 m; ``write_ply`` stores a scale of 0 as log 1e-30 = -69)."""
LOG_SCALE_MAX = math.log(1e6)
"""Largest PLY log-scale (a Gaussian a million metres across, ≈ 13.8): beyond it the projected
covariance of a Gaussian near the camera overflows float32."""
MAX_SH = 1e6
"""Largest |SH coefficient| of a PLY: colours stay finite in float32 for any view direction."""

MAX_TRACE_TIME_S = 1e6
"""Trace times (bandwidth and viewpoint) within 11.6 days: far inside :data:`MAX_SIM_S`."""
MAX_MBPS = 1e7
"""Fastest bandwidth trace rate (10 Tbit/s)."""
MIN_MBPS = 1e-6
"""Slowest non-zero rate (1 bit/s); a rate of exactly 0 is a dead stretch of link."""

MAX_IMAGE_SIDE = 16_384
"""Widest or tallest image rendered (display, training rig, ``cameras.json``)."""
RENDER_BYTES_PER_PIXEL = 24
"""Memory one render takes per pixel: 18 B measured (image, transmittance, object map), with
headroom."""
RUN_BYTES_PER_PIXEL = 120
"""Memory a rendering run holds per display pixel (render, ground truth, the all-fresh image,
error maps and metric windows, with headroom)."""
MIN_FOV_DEG = 0.01
MAX_FOV_DEG = 179.0

MAX_FRAMES = 10_000_000
"""Most video frames a scene may have (5.8 days at 20 fps)."""
MAX_FPS = 1000.0
MIN_FPS = 0.1


def physical_memory_bytes() -> int:
    """The machine's physical memory (what a run must fit in); 0 when it cannot be read."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0


def human_bytes(nbytes: float) -> str:
    """``1.23 GB`` (decimal units, as ``vegasim scene`` prints sizes)."""
    for unit, div in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= div:
            return f"{nbytes / div:.2f} {unit}"
    return f"{int(nbytes)} B"


def human_seconds(s: float) -> str:
    """``45 s``, ``12 min``, ``3.5 h``, ``2.1 days``."""
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.1f} days"


def image_bytes(width: int, height: int, per_pixel: int = RENDER_BYTES_PER_PIXEL) -> int:
    """Memory an image of ``width`` x ``height`` takes to render."""
    return int(width) * int(height) * per_pixel


def check_image_size(width: int, height: int) -> str | None:
    """Why a ``width`` x ``height`` image cannot be rendered here (too wide, or more memory than
    the machine has), or None when it can."""
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
        return f"image {width}x{height} is beyond {MAX_IMAGE_SIDE} pixels a side"
    need, have = image_bytes(width, height), physical_memory_bytes()
    if have and need > have:
        return (
            f"image {width}x{height} needs {human_bytes(need)} to render; "
            f"this machine has {human_bytes(have)}"
        )
    return None
