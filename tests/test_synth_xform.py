"""Batched rotation helpers of the synthetic generator against camera.py's scalar ones."""

import math

import numpy as np

from vegasim.camera import quat_to_rotmat, rotmat_to_quat
from vegasim.scene.synth.xform import (
    axis_angle,
    frame_from_normal,
    quat_mul,
    quat_mul_left,
    rot_x,
    rot_y,
    rot_z,
    rotmats_to_quats,
)


def _random_quats(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_rotmats_to_quats_matches_scalar_and_round_trips():
    q = _random_quats(200)
    r = np.stack([quat_to_rotmat(x) for x in q])
    got = rotmats_to_quats(r)
    want = np.stack([rotmat_to_quat(m) for m in r])
    np.testing.assert_allclose(got, want, atol=1e-9)
    # q and -q are one rotation: compare up to sign.
    np.testing.assert_allclose(np.abs((got * q).sum(1)), 1.0, atol=1e-9)
    # Every Shepperd branch is hit by rotations by pi about each axis.
    for m in (rot_x(math.pi), rot_y(math.pi), rot_z(math.pi), np.eye(3)):
        np.testing.assert_allclose(quat_to_rotmat(rotmats_to_quats(m[None])[0]), m, atol=1e-9)


def test_quat_mul_composes_rotations():
    a, b = _random_quats(50, 1), _random_quats(50, 2)
    ab = quat_mul(a, b)
    for i in range(50):
        np.testing.assert_allclose(
            quat_to_rotmat(ab[i]), quat_to_rotmat(a[i]) @ quat_to_rotmat(b[i]), atol=1e-9
        )
    np.testing.assert_allclose(quat_mul_left(a[0], b), quat_mul(a[0][None], b), atol=1e-12)


def test_axis_angle_and_elementary_rotations():
    np.testing.assert_allclose(axis_angle([1, 0, 0], 0.7), rot_x(0.7), atol=1e-12)
    np.testing.assert_allclose(axis_angle([0, 1, 0], 0.7), rot_y(0.7), atol=1e-12)
    np.testing.assert_allclose(axis_angle([0, 0, 2], 0.7), rot_z(0.7), atol=1e-12)
    np.testing.assert_allclose(rot_y(math.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    n = np.array([0.3, -0.5, 0.8])
    f = frame_from_normal(n)
    np.testing.assert_allclose(f[:, 2], n / np.linalg.norm(n), atol=1e-12)
    np.testing.assert_allclose(f.T @ f, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(f) - 1) < 1e-12
