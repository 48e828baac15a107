"""Procedural noise and albedo factories: deterministic, bounded, patterned where asked."""

import numpy as np
import pytest

from vegasim.scene.synth import textures as T


def pts(n=2000, seed=0, span=2.0):
    return np.random.default_rng(seed).uniform(-span, span, (n, 3))


def test_value_noise_is_deterministic_bounded_and_smooth():
    p = pts()
    a, b = T.value_noise(p, 5.0, 7), T.value_noise(p, 5.0, 7)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, T.value_noise(p, 5.0, 8))  # the seed matters
    assert a.min() >= 0 and a.max() <= 1 and a.std() > 0.1
    # Continuity: a step of 1/100 of a cell changes the value by far less than its range.
    step = T.value_noise(p + 0.0002, 5.0, 7) - a
    assert np.abs(step).max() < 0.02
    # Values at lattice points are the hashes themselves (interpolation is exact there).
    lattice = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    h = T._hash(np.array([0, 5]), np.array([0, 10]), np.array([0, 15]), 7)
    np.testing.assert_allclose(T.value_noise(lattice, 5.0, 7), h)


def test_fbm_in_unit_range():
    f = T.fbm(pts(), 3.0, 1, 5)
    assert f.min() >= 0 and f.max() <= 1


@pytest.mark.parametrize(
    "albedo",
    [
        T.solid((0.5, 0.4, 0.3)),
        T.wood(),
        T.tiles((0.8, 0.8, 0.8), (0.2, 0.2, 0.2)),
        T.fabric((0.3, 0.4, 0.6), (0.8, 0.2, 0.1)),
        T.skin(),
        T.metal(),
        T.foliage(),
        T.stripes((1, 0, 0), (0, 0, 1), 0.1),
        T.gradient((0, 0, 0), (1, 1, 1), -2, 2),
        T.panels((0.7, 0.7, 0.7), (0.3, 0.3, 0.3)),
    ],
)
def test_albedos_are_deterministic_and_in_range(albedo):
    p = pts(500)
    uv = p[:, :2] + 2
    a = albedo(p, uv, 3)
    assert a.shape == (500, 3)
    np.testing.assert_array_equal(a, albedo(p, uv, 3))
    assert np.isfinite(a).all() and a.min() >= -1e-9 and a.max() <= 1.2


def test_checker_and_grout():
    alb = T.tiles(
        (0.9, 0.9, 0.9), (0.1, 0.1, 0.1), grout=(0.5, 0.0, 0.0), size_m=0.5, grout_m=0.02, var=0.0
    )
    uv = np.array([[0.25, 0.25], [0.75, 0.25], [0.5, 0.25], [0.25, 0.5]])
    c = alb(np.zeros((4, 3)), uv, 0)
    assert c[0, 0] == pytest.approx(0.9, rel=0.06) and c[1, 0] == pytest.approx(0.1, rel=0.06)
    np.testing.assert_allclose(c[2:], [[0.5, 0, 0]] * 2)  # on the joints: grout


def test_lines_paint_over_the_base():
    alb = T.lines(
        T.solid((0.2, 0.2, 0.2), 0.0), (1, 1, 1), [(0, 0, 1, 0)], [(0, 0, 0.5)], width_m=0.05
    )
    uv = np.array([[0.5, 0.0], [0.5, 0.3], [0.0, 0.5]])
    c = alb(np.zeros((3, 3)), uv, 0)
    np.testing.assert_allclose(c[0], 1.0)  # on the segment
    np.testing.assert_allclose(c[1], 0.2)  # off every line
    np.testing.assert_allclose(c[2], 1.0)  # on the circle


def test_wood_has_rings():
    alb = T.wood((1, 1, 1), (0, 0, 0), ring_m=0.01, grain_axis=0)
    x = np.zeros((400, 3))
    x[:, 1] = np.linspace(0, 0.2, 400)  # across the grain
    v = alb(x, x[:, :2], 0)[:, 0]
    crossings = np.sum(np.diff(np.sign(v - v.mean())) != 0)
    assert crossings > 10  # many light/dark bands across 20 cm
