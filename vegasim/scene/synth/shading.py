"""Baked lighting and view-dependent spherical harmonics.

A trained 3DGS scene stores the light it was captured under: the SH DC term is albedo times
shading, and the higher bands hold highlights that move with the view. The generator does
the same: :func:`object_sh` bakes a key light, a fill light and ambient into the DC term and
projects a Blinn-style specular lobe (mirror direction of the key light about the normal)
onto SH bands 1-3, with amplitude set by the material's gloss, plus a little noise.

The SH basis is the one 3DGS evaluates (``eval_sh`` of the original code) along the
direction from the camera to the Gaussian, so the projected lobes light up when the viewer
looks along the reflected ray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...gaussians import rgb_to_sh_dc
from .textures import Material

C0 = 0.28209479177387814
C1 = 0.4886025119029199
C2 = (
    1.0925484305920792,
    -1.0925484305920792,
    0.31539156525252005,
    -1.0925484305920792,
    0.5462742152960396,
)
C3 = (
    -0.5900435899266435,
    2.890611442640554,
    -0.4570457994644658,
    0.3731763325901154,
    -0.4570457994644658,
    1.445305721320277,
    -0.5900435899266435,
)


def sh_basis(dirs: np.ndarray) -> np.ndarray:
    """The 16 degree-3 SH basis values [M, 16] at unit directions ``dirs`` [M, 3], in the
    order and with the signs of 3DGS's ``eval_sh``."""
    x, y, z = dirs[:, 0], dirs[:, 1], dirs[:, 2]
    xx, yy, zz = x * x, y * y, z * z
    return np.stack(
        [
            np.full_like(x, C0),
            -C1 * y,
            C1 * z,
            -C1 * x,
            C2[0] * x * y,
            C2[1] * y * z,
            C2[2] * (2 * zz - xx - yy),
            C2[3] * x * z,
            C2[4] * (xx - yy),
            C3[0] * y * (3 * xx - yy),
            C3[1] * x * y * z,
            C3[2] * y * (4 * zz - xx - yy),
            C3[3] * z * (2 * zz - 3 * xx - 3 * yy),
            C3[4] * x * (4 * zz - xx - yy),
            C3[5] * z * (xx - yy),
            C3[6] * x * (xx - 3 * yy),
        ],
        axis=1,
    )


def fibonacci_dirs(m: int) -> np.ndarray:
    """``m`` near-uniform unit directions [m, 3] (a Fibonacci sphere)."""
    i = np.arange(m) + 0.5
    z = 1 - 2 * i / m
    r = np.sqrt(1 - z * z)
    phi = math.pi * (3 - math.sqrt(5)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


_DIRS = fibonacci_dirs(160)
_BASIS = sh_basis(_DIRS)  # [M, 16]
_PROJ = np.linalg.pinv(_BASIS)  # [16, M]: least-squares SH fit of values on _DIRS


@dataclass(frozen=True)
class Lighting:
    """The light a scene is "captured" under. Directions point towards the lights."""

    key_dir: tuple[float, float, float] = (-0.45, 0.80, 0.40)
    key: float = 0.55
    fill_dir: tuple[float, float, float] = (0.35, 0.60, 0.70)
    fill: float = 0.20
    ambient: float = 0.42
    bounce: float = 0.22  # light reflected up from the floor (ceilings, undersides)

    def shade(self, normals: np.ndarray) -> np.ndarray:
        """Diffuse shading factor [N] for unit normals [N, 3]."""
        k = np.asarray(self.key_dir) / np.linalg.norm(self.key_dir)
        f = np.asarray(self.fill_dir) / np.linalg.norm(self.fill_dir)
        # Half-Lambert for the fill keeps the unlit side from going flat black.
        return (
            self.ambient
            + self.key * np.maximum(normals @ k, 0)
            + self.fill * (0.5 + 0.5 * (normals @ f))
            + self.bounce * np.maximum(-normals[:, 1], 0)
        )


def object_sh(
    albedo: np.ndarray,  # [N, 3]
    normals: np.ndarray,  # [N, 3] world-facing (rest pose)
    material: Material,
    lighting: Lighting,
    rng: np.random.Generator,
) -> np.ndarray:
    """Degree-3 SH [N, 16, 3] for one part: baked diffuse DC plus a specular lobe."""
    n = len(albedo)
    sh = np.zeros((n, 16, 3), np.float32)
    if material.emissive:
        sh[:, 0] = rgb_to_sh_dc(np.clip(albedo, 0, 1.5))
        return sh
    rgb = np.clip(albedo * lighting.shade(normals)[:, None], 0, 1)
    sh[:, 0] = rgb_to_sh_dc(rgb)
    if material.gloss > 0:
        k = np.asarray(lighting.key_dir, np.float64)
        k /= np.linalg.norm(k)
        refl = 2 * (normals @ k)[:, None] * normals - k  # mirror of the key light
        for a in range(0, n, 32768):
            b = min(n, a + 32768)
            # Highlight when the view ray (camera -> Gaussian, what SH is evaluated on)
            # runs against the reflected ray: -d · refl close to 1.
            cos = np.maximum(-(refl[a:b] @ _DIRS.T), 0.0)  # [n, M]
            coef = (material.gloss * lighting.key * cos**material.shininess) @ _PROJ.T
            tint = (1 - material.spec_tint) + material.spec_tint * albedo[a:b] * 1.4
            sh[a:b, 1:] = (coef[:, 1:, None] * tint[:, None, :]).astype(np.float32)
    noise = rng.normal(0.0, 0.006 + 0.04 * material.gloss, (n, 15, 3))
    sh[:, 1:] += (
        noise.astype(np.float32)
        * np.array([1.0] * 3 + [0.6] * 5 + [0.35] * 7, np.float32)[None, :, None]
    )
    return sh
