"""A small synthetic object for the colour codec's tests and benchmarks.

:func:`textured_sphere` gives Gaussians on a unit sphere whose diffuse colour is a smooth
pattern of the surface coordinates (what a hash grid can learn) and whose view dependence is
a spatially smooth specular-like lobe in SH bands 1-3, plus a little per-Gaussian noise (what
no smooth model can learn, as in a real 3DGS capture). Degree 3, seeded.
"""

from __future__ import annotations

import numpy as np

from ..gaussians import rgb_to_sh_dc


def textured_sphere(
    n: int,
    seed: int = 0,
    *,
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0),
    radius: float = 1.0,
    freq: float = 4.0,
    view_amp: float = 0.15,
    noise: float = 0.01,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions [n, 3] float32 and degree-3 SH [n, 16, 3] float32 of a textured sphere."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    pos = (np.asarray(centre) + radius * v).astype(np.float32)
    theta = np.arccos(np.clip(v[:, 2], -1, 1))
    phi = np.arctan2(v[:, 1], v[:, 0])
    rgb = np.stack(
        [
            0.5 + 0.35 * np.sin(freq * phi) * np.sin(freq * theta),
            0.5 + 0.35 * np.cos(1.5 * freq * theta),
            0.5 + 0.30 * np.tanh(3 * np.sin(freq * phi + 1.0)),
        ],
        axis=1,
    )
    sh = np.zeros((n, 16, 3), np.float32)
    sh[:, 0] = rgb_to_sh_dc(rgb)
    # View dependence varying smoothly over the surface: band-1 terms along the normal
    # (brighter when seen from the front), band 2 modulated by the texture coordinate.
    sh[:, 1:4] = (-view_amp * v[:, [1, 2, 0]] * np.array([1.0, -1.0, 1.0]))[:, :, None]
    sh[:, 4:9] = (0.5 * view_amp * np.sin(freq * phi))[:, None, None]
    sh[:, 1:] += rng.normal(0.0, noise, (n, 15, 3))
    return pos, sh
