"""Reference renderer and image metrics.

``render(gaussians, camera, ...)`` rasterizes with the semantics of the original 3DGS CUDA
rasterizer (docs/architecture.md, "Renderer semantics") on one of three backends that agree with each other:

- ``"fast"``: numba on the CPU, parallel over tiles (:mod:`vegasim.render.fast`);
- ``"torch"``: a differentiable pure-torch twin (:mod:`vegasim.render.torch_twin`);
- ``"oracle"``: a brute-force float64 reference for small images (:mod:`vegasim.render.oracle`).

Metrics (PSNR, SSIM, CIEDE2000, optional FLIP) are in :mod:`vegasim.render.metrics`.
Heavy dependencies (numba, torch) are imported only when a backend is first used.
"""

from .api import render
from .common import RenderOutput

__all__ = ["render", "RenderOutput"]
