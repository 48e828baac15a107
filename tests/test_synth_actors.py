"""Actors: forward kinematics, humanoid proportions, rolling without slipping, the flame."""

import math

import numpy as np
import pytest

from vegasim.scene.synth import actors as A
from vegasim.scene.synth.objects import ObjectSpec, build_object
from vegasim.scene.synth.shading import C0, Lighting


def _posed(parts, motion, t, n=6000):
    c = build_object(
        ObjectSpec("a", "dynamic", tuple(parts), n, motion), n, np.random.default_rng(0), Lighting()
    )
    rots, trans = motion.bones(t)
    out = np.empty_like(c.means)
    for b, (a, z) in enumerate(c.bone_slices):
        out[a:z] = c.means[a:z] @ rots[b].T + trans[b]
    return c, out


def test_forward_kinematics_chains_offsets():
    m = A.humanoid("walk", A.standing((0, 0, 0), 0))
    rots, trans = m.bones(0.37)
    for b in range(1, m.n_bones):
        p = m.parents[b]
        np.testing.assert_allclose(trans[b], trans[p] + rots[p] @ m.offsets[b], atol=1e-12)
        np.testing.assert_allclose(rots[b].T @ rots[b], np.eye(3), atol=1e-12)


@pytest.mark.parametrize("style", ["walk", "run", "wave", "cook", "dribble"])
def test_humanoid_stands_on_the_floor_at_human_height(style):
    m = A.humanoid(style, A.standing((1.0, 0.0, -2.0), 30.0))
    c, pts = _posed(A.humanoid_parts(A.Outfit()), m, 0.0)
    assert pts[:, 1].min() == pytest.approx(0.0, abs=0.08)
    assert pts[:, 1].max() == pytest.approx(1.75, abs=0.15) or style == "wave"
    np.testing.assert_allclose(np.median(pts[:, [0, 2]], axis=0), [1.0, -2.0], atol=0.25)


def test_seated_humanoid_sits_on_the_seat():
    m = A.humanoid("seated_wave", A.standing((0, 0, 0), 0), seat_height=0.47)
    rots, trans = m.bones(0.0)
    assert trans[0, 1] == pytest.approx(0.55)
    # Thighs point forward (+z), shins down: knees at seat height, feet near the floor.
    knee, ankle = trans[10], trans[11]
    assert knee[2] > 0.35 and knee[1] == pytest.approx(trans[9, 1], abs=0.03)
    assert ankle[1] < 0.15


def test_walker_faces_where_it_goes():
    path = A.ellipse_path((0, 0), 2.0, 1.0, 10.0)
    for t in (0.0, 2.5, 7.0):
        (p0, yaw), (p1, _) = path(t), path(t + 1e-4)
        v = (p1 - p0) / np.linalg.norm(p1 - p0)
        np.testing.assert_allclose(v[[0, 2]], [math.sin(yaw), math.cos(yaw)], atol=1e-3)


def test_rolling_ball_does_not_slip():
    r = 0.1
    m = A.bouncing((-1, 0), (1, 0), r, 0.0, 1.0, 4.0)
    contact_local = lambda t: m.bones(t)[0][0].T @ (np.array([0.0, -r, 0.0]))  # noqa: E731
    t, dt = 0.3, 1e-5
    # The material point at the contact at time t stays put to first order.
    q = contact_local(t)
    (r0,), (t0,) = m.bones(t)
    (r1,), (t1,) = m.bones(t + dt)
    v = ((r1 @ q + t1) - (r0 @ q + t0)) / dt
    speed = np.linalg.norm((t1 - t0) / dt)
    assert speed > 0.5 and np.linalg.norm(v) < 1e-3 * speed


def test_bounce_heights():
    m = A.bouncing((0, 0), (0, 1), 0.05, 0.4, 0.8, 5.0, base_y=0.75)
    ys = [m.bones(t)[1][0, 1] for t in np.linspace(0, 0.8, 81)]
    assert min(ys) == pytest.approx(0.80) and max(ys) == pytest.approx(1.20)


def test_flame_flickers_and_sways_deterministically():
    f = A.Flame((0, 1, 0), 0.2, seed=3)
    c = build_object(
        ObjectSpec("f", "dynamic", tuple(A.flame_parts(0.2, 0.05)), 800, f),
        800,
        np.random.default_rng(0),
        Lighting(),
    )
    m0, s0 = f.deform(0.0, c.means, c.scales)
    m1, s1 = f.deform(0.4, c.means, c.scales)
    assert m0.shape == c.means.shape and not np.allclose(m0, m1)
    np.testing.assert_array_equal(
        m1, A.Flame((0, 1, 0), 0.2, seed=3).deform(0.4, c.means, c.scales)[0]
    )
    d0, d1 = f.recolour(0.0, c.sh[:, 0], c.means), f.recolour(0.3, c.sh[:, 0], c.means)
    assert np.abs(d1 - d0).max() > 0.05  # emitted colour changes: residual colour
    rgb = d1 * C0 + 0.5
    assert rgb.min() > 0  # still a glow, never black


def test_browning_goes_from_raw_to_cooked():
    f = A.browning(0.5)
    dc = np.full((4, 3), ((np.array([0.75, 0.30, 0.28]) - 0.5) / C0))
    np.testing.assert_allclose(f(0.0, dc, None) * C0 + 0.5, [[0.75, 0.30, 0.28]] * 4, atol=1e-6)
    np.testing.assert_allclose(f(100.0, dc, None) * C0 + 0.5, [[0.35, 0.20, 0.12]] * 4, atol=1e-4)


def test_dog_walks_on_four_legs():
    m = A.dog("walk", A.ellipse_path((0, 0), 1, 1, 8))
    c, pts = _posed(A.dog_parts(), m, 0.1, 3000)
    assert pts[:, 1].min() == pytest.approx(0.0, abs=0.06)
    assert 0.5 < pts[:, 1].max() < 0.75
