"""The renderer's single entry point, dispatching to a backend."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians
from .common import BACKENDS, RenderOutput


def render(
    gaussians: Gaussians,
    camera: Camera,
    *,
    colors: np.ndarray | None = None,  # [N, 3]
    order: np.ndarray | None = None,  # [M]
    background: Sequence[float] = (0.0, 0.0, 0.0),
    backend: str = "fast",
    depth: bool = False,
    alpha: bool = False,
    object_map: bool = False,
) -> RenderOutput:
    """Rasterize ``gaussians`` seen by ``camera``.

    :param colors: per-Gaussian RGB [N, 3] (the MLP's output) used instead of SH, clamped at
        0 (no +0.5: they are colours, not SH coefficients).
    :param order: indices [M] into ``gaussians``: draw only these, front to back in this
        sequence (the player's pipeline order, possibly stale). None: sort by view depth.
        Gaussians the rasterizer culls (behind the near plane, empty tile rectangle) are
        skipped in either case.
    :param background: RGB added with the remaining transmittance, ``C + T·background``.
    :param backend: ``"fast"`` (numba), ``"torch"`` (the differentiable twin, run without
        gradients) or ``"oracle"`` (float64 brute force, small images only).
    :param depth, alpha, object_map: also return these maps (see :class:`RenderOutput`).
    :raises ValueError: on malformed arrays, an unknown backend or a bad background.
    """
    kwargs: dict[str, Any] = dict(
        colors=colors,
        order=order,
        background=background,
        depth=depth,
        alpha=alpha,
        object_map=object_map,
    )
    if backend == "fast":
        from .fast import render_fast

        return render_fast(gaussians, camera, **kwargs)
    if backend == "torch":
        from .torch_twin import render_torch_output

        return render_torch_output(gaussians, camera, **kwargs)
    if backend == "oracle":
        from .oracle import render_oracle

        return render_oracle(gaussians, camera, **kwargs)
    raise ValueError(f"unknown render backend {backend!r}; expected one of {', '.join(BACKENDS)}")
