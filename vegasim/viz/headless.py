"""pyvista for offscreen rendering, on machines with or without a display.

VTK picks its render window when it is first imported. Without an X display its default
(``vtkXOpenGLRenderWindow``) fails to connect, warns and falls back; asking for the EGL window
(``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``, Mesa's software EGL with ``libegl1
libegl-mesa0 libgl1-mesa-dri``) renders offscreen directly. A value the user set is kept.
"""

from __future__ import annotations

import os
from typing import Any


def pyvista() -> Any:
    """The ``pyvista`` module, set to render offscreen (see the module docstring)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    pv.OFF_SCREEN = True
    return pv
