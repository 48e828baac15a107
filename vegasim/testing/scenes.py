"""Synthetic scenes for renderer tests and benchmarks.

:func:`surface_scene` imitates what a trained 3DGS scene looks like to a rasterizer: flat
Gaussians lying on a few surfaces (a bumpy back wall, a floor and some spheres) that fill
the view, with on-screen sizes of a few pixels (log-normal), a mix of nearly opaque and faint
opacities, SH colours up to degree 3, and a share of Gaussians outside the view (behind the
camera or beside the frustum) that the rasterizer must cull. A uniform cloud is all tiny or
all huge and says little about real frame times; this does not pretend to be a real capture
either, so benchmark figures say which generator made them.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians, normalize_quats


def _quat_from_normal(normal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Quaternions [N, 4] (wxyz) whose local z axis is ``normal`` [N, 3], random spin."""
    n = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    # Rotation taking +z to n (half-way quaternion), then a random spin about z.
    z = np.array([0.0, 0.0, 1.0])
    h = n + z
    bad = np.linalg.norm(h, axis=1) < 1e-6
    h[bad] = [1.0, 0.0, 0.0]
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    q1 = np.concatenate([np.sum(z * h, 1, keepdims=True), np.cross(z, h)], axis=1)
    ang = rng.uniform(0, np.pi, size=len(n))
    q2 = np.stack([np.cos(ang), np.zeros_like(ang), np.zeros_like(ang), np.sin(ang)], 1)
    w1, v1 = q1[:, :1], q1[:, 1:]
    w2, v2 = q2[:, :1], q2[:, 1:]
    w = w1 * w2 - np.sum(v1 * v2, 1, keepdims=True)
    v = w1 * v2 + w2 * v1 + np.cross(v1, v2)
    return normalize_quats(np.concatenate([w, v], axis=1))


def surface_scene(
    n: int,
    camera: Camera,
    *,
    seed: int = 0,
    sigma_px: float = 1.5,
    sh_degree: int = 3,
    outside_fraction: float = 0.15,
    n_spheres: int = 6,
) -> Gaussians:
    """``n`` surface-like Gaussians filling ``camera``'s view (see the module docstring).

    :param sigma_px: median on-screen standard deviation of the long axes, in pixels.
    :param outside_fraction: share of Gaussians placed behind the camera or off-screen.
    """
    rng = np.random.default_rng(seed)
    w, h, fx, fy = camera.width, camera.height, camera.fx, camera.fy
    n_out = int(round(n * outside_fraction))
    n_in = n - n_out
    # Image-plane samples over a margin of 15% around the view.
    u = rng.uniform(-0.15 * w, 1.15 * w, n_in)
    v = rng.uniform(-0.15 * h, 1.15 * h, n_in)
    rx, ry = (u - w / 2) / fx, (v - h / 2) / fy  # view rays (x/z, y/z)
    # Back wall at depth ~8 with bumps; floor in the lower third; spheres in between.
    depth = 8.0 + 0.6 * np.sin(3.0 * rx) * np.cos(2.0 * ry)
    # (the wall's normal tilts with its bumps; facing the camera, -z in view space)
    normal = np.stack(
        [
            0.18 * np.cos(3 * rx) * np.cos(2 * ry),
            -0.12 * np.sin(3 * rx) * np.sin(2 * ry),
            -np.ones(n_in),
        ],
        1,
    )
    obj = np.zeros(n_in, np.int32)
    floor_y = 1.5  # view-space y of the floor plane (y down)
    on_floor = ry > floor_y / 8.0
    zf = floor_y / np.maximum(ry, 1e-6)
    take = on_floor & (zf < depth)
    depth = np.where(take, zf, depth)
    normal[take] = [0.0, -1.0, 0.0]
    obj[take] = 1
    centres = np.stack(
        [
            rng.uniform(-2.0, 2.0, n_spheres),
            rng.uniform(-1.2, 1.0, n_spheres),
            rng.uniform(3.0, 7.0, n_spheres),
        ],
        1,
    )
    radii = rng.uniform(0.4, 1.1, n_spheres)
    for s in range(n_spheres):
        d = np.stack([rx, ry, np.ones(n_in)], 1)
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        b = dn @ centres[s]
        disc = b * b - (centres[s] @ centres[s] - radii[s] ** 2)
        t = b - np.sqrt(np.maximum(disc, 0.0))
        zs = t * dn[:, 2]
        hit = (disc > 0) & (zs > 0.3) & (zs < depth)
        depth = np.where(hit, zs, depth)
        p = dn[hit] * t[hit, None]
        normal[hit] = p - centres[s]
        obj[hit] = 2 + s
    # Jitter along the ray so that surfaces have some thickness, as trained ones do.
    depth = depth * (1.0 + rng.normal(0.0, 0.004, n_in))
    view = np.stack([rx * depth, ry * depth, depth], 1)
    # Outside: half behind the camera, half beside the frustum.
    behind = n_out // 2
    side = n_out - behind
    vb = np.stack(
        [rng.uniform(-3, 3, behind), rng.uniform(-3, 3, behind), rng.uniform(-4, 0.19, behind)], 1
    )
    sgn = rng.choice([-1.0, 1.0], side)
    zs = rng.uniform(1.0, 9.0, side)
    vs = np.stack(
        [
            sgn * zs * rng.uniform(1.6, 3.0, side) * w / (2 * fx),
            rng.uniform(-1, 1, side) * zs * 0.5,
            zs,
        ],
        1,
    )
    view = np.concatenate([view, vb, vs])
    normal = np.concatenate([normal, rng.normal(size=(n_out, 3))])
    obj = np.concatenate([obj, np.full(n_out, 2 + n_spheres, np.int32)])
    # World placement.
    means = view @ camera.rotation.T + camera.position
    normal_w = normal @ camera.rotation.T
    quats = _quat_from_normal(normal_w, rng)
    zpos = np.maximum(np.abs(view[:, 2]), 0.5)
    sig = sigma_px * np.exp(rng.normal(0.0, 0.5, len(view)))  # pixels
    long_axes = (sig * zpos / fx)[:, None] * np.exp(rng.normal(0.0, 0.25, (len(view), 2)))
    flat = long_axes[:, :1] * rng.uniform(0.02, 0.2, (len(view), 1))
    scales = np.concatenate([long_axes, flat], 1)
    opac = np.where(
        rng.random(len(view)) < 0.6,
        rng.beta(5.0, 1.0, len(view)),
        rng.uniform(0.01, 0.5, len(view)),
    )
    k = (sh_degree + 1) ** 2
    sh = np.zeros((len(view), k, 3))
    palette = rng.uniform(-1.2, 1.2, (2 + n_spheres + 1, 3))
    sh[:, 0] = palette[obj] + rng.normal(0.0, 0.25, (len(view), 3))
    if k > 1:
        sh[:, 1:] = rng.normal(0.0, 0.08, (len(view), k - 1, 3))
    perm = rng.permutation(len(view))  # trained PLYs are in no particular order
    return Gaussians(
        means[perm], quats[perm], scales[perm], opac[perm].clip(0, 1), sh[perm], obj[perm]
    )


def edge_case_scene(n: int, camera: Camera, *, seed: int = 0, sh_degree: int = 3) -> Gaussians:
    """``n`` random Gaussians that exercise every branch of the rasterizer, for tests:
    behind the camera and inside the 0.2 near band, straddling the image border and beyond
    it, nearly degenerate (a scale ~0, or all three), long and thin at any angle, tiny and
    huge on screen, opacities near 1 (alpha clamp, early stop) and below 1/255."""
    rng = np.random.default_rng(seed)
    w, h, fx, fy = camera.width, camera.height, camera.fx, camera.fy
    z = rng.uniform(0.5, 6.0, n)
    # Screen positions over 1.4x the view so that the border and beyond are well covered.
    u = rng.uniform(-0.2 * w, 1.2 * w, n)
    v = rng.uniform(-0.2 * h, 1.2 * h, n)
    kind = rng.integers(0, 10, n)
    z = np.where(kind == 0, rng.uniform(-2.0, 0.2, n), z)  # behind / in the near band
    z = np.where(kind == 1, rng.uniform(0.19, 0.3, n), z)  # just around the 0.2 plane
    view = np.stack([(u - w / 2) / fx * np.abs(z), (v - h / 2) / fy * np.abs(z), z], 1)
    base = np.exp(rng.uniform(np.log(0.3), np.log(25.0), n)) * np.abs(z) / fx  # 0.3-25 px
    scales = base[:, None] * np.exp(rng.normal(0.0, 0.4, (n, 3)))
    scales[kind == 2, 0] = 1e-9  # one scale ~0
    scales[kind == 3] = 0.0  # all degenerate: only the 0.3 blur is left
    thin = kind == 4
    scales[thin] = np.stack([base[thin] * 12.0, base[thin] * 0.02, base[thin] * 0.02], 1)
    quats = normalize_quats(rng.normal(size=(n, 4)))
    opac = rng.uniform(0.0, 1.0, n)
    opac[kind == 5] = rng.uniform(0.995, 1.0, (kind == 5).sum())
    opac[kind == 6] = rng.uniform(0.0, 1.0 / 255.0, (kind == 6).sum())
    k = (sh_degree + 1) ** 2
    sh = rng.normal(0.0, 0.6, (n, k, 3))
    if k > 1:
        sh[:, 1:] *= 0.4
    means = view @ camera.rotation.T + camera.position
    obj = rng.integers(0, 5, n).astype(np.int32)
    return Gaussians(means, quats, scales, opac, sh, obj)
