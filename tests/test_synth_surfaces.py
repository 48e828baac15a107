"""Surface samplers: counts, areas, normals, and a surface closed without holes."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from vegasim.camera import quat_to_rotmat
from vegasim.scene.synth.surfaces import (
    _BOX_FACES,
    FLAT_RATIO,
    INPLANE_FRACTION,
    Blob,
    Box,
    Rect,
    capsule,
    cone,
    cylinder,
    disk,
    sphere,
    surfel_geometry,
    torus,
)
from vegasim.scene.synth.xform import rotmats_to_quats


def rng(seed=0):
    return np.random.default_rng(seed)


@pytest.mark.parametrize(
    "shape,area",
    [
        (sphere(0.5), 4 * math.pi * 0.25),
        (capsule(0.1, 0.4), 4 * math.pi * 0.01 + 2 * math.pi * 0.1 * 0.4),
        (cylinder(0.2, 0.5), 2 * math.pi * 0.2 * 0.5 + 2 * math.pi * 0.04),
        (torus(0.3, 0.05), 4 * math.pi**2 * 0.3 * 0.05),
        (disk(0.3), math.pi * 0.09),
        (cone(0.2, 0.1, 0.3, bottom=False), math.pi * 0.3 * math.hypot(0.1, 0.3)),
        (Rect(2.0, 0.5), 1.0),
        (Box((1.0, 2.0, 3.0)), 22.0),
        (Box((1.0, 2.0, 3.0), skip=("-y",)), 19.0),
    ],
)
def test_area_and_count(shape, area):
    assert shape.area == pytest.approx(area, rel=0.01)
    s = shape.sample(2000, rng())
    assert s.n == pytest.approx(2000, rel=0.12)
    # Spacing is sized so the cells tile the surface: sum of cell areas ≈ area.
    assert (s.spacing[:, 0] * s.spacing[:, 1]).sum() == pytest.approx(area, rel=0.15)
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1, atol=1e-9)
    np.testing.assert_allclose((s.normals * s.tangents).sum(1), 0, atol=1e-9)


def test_sphere_points_on_surface_with_radial_normals():
    s = sphere(0.5).sample(3000, rng())
    r = np.linalg.norm(s.points, axis=1)
    np.testing.assert_allclose(r, 0.5, atol=0.002)
    assert ((s.normals * s.points / r[:, None]).sum(1) > 0.995).all()
    inward = sphere(0.5, flip=True).sample(500, rng())
    assert ((inward.normals * inward.points).sum(1) < 0).all()


def test_box_faces_are_proper_rotations_with_outward_normals():
    for name, (rot, _) in _BOX_FACES.items():
        assert abs(np.linalg.det(rot) - 1) < 1e-12
        axis = "xyz".index(name[1])
        want = np.zeros(3)
        want[axis] = 1.0 if name[0] == "+" else -1.0
        np.testing.assert_allclose(rot @ [0, 0, 1], want)
    s = Box((1.0, 0.5, 2.0)).sample(3000, rng())
    assert ((s.points * s.normals).sum(1) > 0).all()  # outward from the centre
    half = np.array([0.5, 0.25, 1.0])
    assert (np.abs(s.points) <= half + 1e-9).all()


def _coverage(points, quats, scales, query, opacity=0.95):
    """1 - prod(1 - alpha) at query points on the surface's plane (2-D Gaussians)."""
    tree = cKDTree(points)
    out = np.empty(len(query))
    for k, q in enumerate(query):
        idx = tree.query_ball_point(q, 4 * scales[:, :2].max())
        trans = 1.0
        for i in idx:
            r = quat_to_rotmat(quats[i])
            d = r.T @ (q - points[i])
            a = opacity * math.exp(-0.5 * ((d[0] / scales[i, 0]) ** 2 + (d[1] / scales[i, 1]) ** 2))
            trans *= 1 - a
        out[k] = 1 - trans
    return out


def test_plane_is_closed_and_flat_along_the_normal():
    s = Rect(1.0, 1.0).sample(900, rng(3))
    quats, scales = surfel_geometry(s, rng(4))
    # The smallest axis is the normal and a few times thinner than the in-plane axes.
    rot = np.stack([quat_to_rotmat(q) for q in quats])
    smallest = rot[np.arange(len(rot)), :, np.argmin(scales, axis=1)]
    assert (np.abs(smallest @ [0, 0, 1]) > 0.999).all()
    ratio = scales[:, :2].min(1) / scales[:, 2]
    assert ratio.min() == pytest.approx(FLAT_RATIO, rel=1e-6)
    assert np.median(scales[:, 0]) == pytest.approx(INPLANE_FRACTION / 30, rel=0.15)
    # No holes: every point of the interior is covered (alpha-composited) to > 0.97.
    g = np.random.default_rng(5).uniform(-0.45, 0.45, (400, 2))
    cov = _coverage(s.points, quats, scales, np.c_[g, np.zeros(len(g))], opacity=0.93)
    assert cov.min() > 0.97


def test_lathe_has_no_holes_between_rings():
    s = sphere(0.3).sample(2500, rng(6))
    d, _ = cKDTree(s.points).query(s.points, k=2)
    spacing = math.sqrt(4 * math.pi * 0.09 / s.n)
    assert d[:, 1].max() < 1.6 * spacing  # no point is far from its nearest neighbour


def test_scaled_transform_keeps_frames_orthonormal():
    s = sphere(1.0).sample(800, rng()).transformed(np.eye(3), np.zeros(3), (0.1, 0.2, 0.05))
    np.testing.assert_allclose(np.linalg.norm(s.normals, axis=1), 1, atol=1e-9)
    np.testing.assert_allclose((s.normals * s.tangents).sum(1), 0, atol=1e-9)
    # An ellipsoid's normal is the gradient of x²/a² + ...: parallel to p / (a, b, c)².
    grad = s.points / np.array([0.1, 0.2, 0.05]) ** 2
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    assert ((grad * s.normals).sum(1) > 0.99).all()


def test_blob_fills_its_teardrop():
    s = Blob(0.05, 0.2).sample(1000, rng())
    assert s.n == 1000
    assert s.points[:, 1].min() >= 0 and s.points[:, 1].max() <= 0.2
    assert np.hypot(s.points[:, 0], s.points[:, 2]).max() <= 0.05 + 1e-4
    q, sc = surfel_geometry(s, rng(), flat_ratio=1.5)
    assert np.allclose(
        np.linalg.norm(rotmats_to_quats(np.stack([quat_to_rotmat(x) for x in q[:5]])), axis=1), 1
    )
    assert (sc[:, 0] > sc[:, 1]).mean() > 0.9  # elongated along y, the flame's axis
