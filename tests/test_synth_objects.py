"""Object build: part shares by area, static placement baked in, bones contiguous."""

import numpy as np
import pytest

from vegasim.camera import quat_to_rotmat
from vegasim.scene.synth.actors import Rigid
from vegasim.scene.synth.objects import (
    MIN_PART_GAUSSIANS,
    ObjectSpec,
    Part,
    build_object,
    part_counts,
)
from vegasim.scene.synth.shading import Lighting
from vegasim.scene.synth.surfaces import Rect, sphere
from vegasim.scene.synth.textures import matte
from vegasim.scene.synth.xform import rot_y


def test_part_counts_follow_area_and_floor_at_a_minimum():
    parts = [
        Part(Rect(1, 1), matte((1, 1, 1))),
        Part(Rect(3, 1), matte((1, 1, 1))),
        Part(Rect(0.001, 0.001), matte((1, 1, 1))),
        Part(Rect(1, 1), matte((1, 1, 1)), weight=2.0),
    ]
    c = part_counts(parts, 6000)
    assert c[1] == pytest.approx(3 * c[0], rel=0.01)
    assert c[3] == pytest.approx(2 * c[0], rel=0.01)
    assert c[2] == MIN_PART_GAUSSIANS
    scaled = Part(sphere(1.0), matte((1, 1, 1)), scale=(2.0, 2.0, 2.0))
    assert scaled.area == pytest.approx(4 * sphere(1.0).area)


def test_static_object_is_placed_in_the_world():
    spec = ObjectSpec(
        "floor",
        "static",
        (Part(Rect(1, 1), matte((0.5, 0.5, 0.5))),),
        400,
        pos=(1.0, 2.0, 3.0),
        rot=rot_y(np.pi / 2),
    )
    c = build_object(spec, 400, np.random.default_rng(0), Lighting())
    assert c.bone_slices == ((0, c.n),)
    np.testing.assert_allclose(c.means.mean(0), [1, 2, 3], atol=0.02)
    np.testing.assert_allclose(c.means[:, 0], 1.0, atol=1e-6)  # local +z normal -> world +x
    normal = np.stack([quat_to_rotmat(q)[:, 2] for q in c.quats[:50]])
    np.testing.assert_allclose(np.abs(normal[:, 0]), 1.0, atol=1e-5)
    assert c.sh.shape == (c.n, 16, 3) and c.sh.dtype == np.float32
    assert c.opacities.min() > 0.9 and c.opacities.max() <= 1


def test_bones_are_contiguous_slices_in_bone_order():
    class TwoBones(Rigid):
        n_bones = 2

    m = TwoBones(lambda t: (np.eye(3), np.zeros(3)))
    m.n_bones = 2
    parts = (
        Part(Rect(1, 1), matte((1, 0, 0)), bone=1),
        Part(Rect(1, 1), matte((0, 0, 1)), bone=0),
        Part(Rect(1, 1), matte((0, 1, 0)), bone=1),
    )
    c = build_object(
        ObjectSpec("x", "dynamic", parts, 300, motion=m), 300, np.random.default_rng(0), Lighting()
    )
    (a0, z0), (a1, z1) = c.bone_slices
    assert a0 == 0 and z0 == a1 and z1 == c.n
    dc = c.sh[:, 0]
    assert (dc[a0:z0, 2] > dc[a0:z0, 0]).all()  # bone 0 holds the blue part only
    assert (dc[a1:z1, 2] < dc[a1:z1, 0] + dc[a1:z1, 1]).all()
