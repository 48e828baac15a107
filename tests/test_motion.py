"""Scripted motions: closed-form positions, composition, quaternions, parameter errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vegasim.camera import quat_to_rotmat
from vegasim.errors import UserError
from vegasim.scenario_tables import MotionSpec
from vegasim.scene.motion import (
    PathMotion,
    apply_rigid,
    axis_angle_matrix,
    compose,
    horizontal_axis,
    parse_motion,
    quat_mul,
)

UP = np.array([0.0, 1.0, 0.0])
CENTRE = np.array([0.0, 0.0, 0.0])


def _m(kind: str, obj: int = 1, **params):
    return parse_motion(MotionSpec(object=obj, kind=kind, params=params), 0, up=UP, centre=CENTRE)


def test_quat_mul_matches_matrix_product():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=4), rng.normal(size=4)
    a /= np.linalg.norm(a)
    b /= np.linalg.norm(b)
    np.testing.assert_allclose(
        quat_to_rotmat(quat_mul(a, b)), quat_to_rotmat(a) @ quat_to_rotmat(b), atol=1e-12
    )


def test_axis_angle_quarter_turn():
    np.testing.assert_allclose(
        axis_angle_matrix(UP, math.pi / 2) @ [1, 0, 0], [0, 0, -1], atol=1e-12
    )


def test_path_linear_and_catmull_rom_pass_through_waypoints():
    wp = [[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 2, 3]]
    ts = [0.0, 1.0, 2.0, 4.0]
    lin = _m("path", waypoints=wp, times_s=ts)
    cr = _m("path", waypoints=wp, times_s=ts, interp="catmull-rom")
    for w, t in zip(wp, ts):
        np.testing.assert_allclose(lin.position(t), w, atol=1e-12)
        np.testing.assert_allclose(cr.position(t), w, atol=1e-12)
    np.testing.assert_allclose(lin.position(3.0), [0.5, 2, 1.5])
    # Catmull-Rom on segment 1 at u = 0.5: (-p0 + 9 p1 + 9 p2 - p3) / 16.
    p = np.asarray(wp, float)
    np.testing.assert_allclose(cr.position(1.5), (-p[0] + 9 * p[1] + 9 * p[2] - p[3]) / 16)
    np.testing.assert_allclose(lin.position(-1.0), wp[0])  # holds before the first time
    np.testing.assert_allclose(lin.position(10.0), wp[-1])  # and after the last
    loop = _m("path", waypoints=wp, times_s=ts, loop=True)
    np.testing.assert_allclose(loop.position(5.0), lin.position(1.0))


def test_spin_is_about_the_centroid():
    spin = _m("spin", period_s=4.0)  # axis defaults to up
    c = np.array([2.0, 1.0, 0.0])
    rot, tr = compose([spin], 1.0, c, c)  # a quarter turn
    np.testing.assert_allclose(rot @ c + tr, c, atol=1e-12)  # the centroid stays put
    np.testing.assert_allclose(rot @ (c + [1, 0, 0]) + tr, c + [0, 0, -1], atol=1e-12)


def test_bounce_is_ballistic_along_up():
    b = _m("bounce", height=0.5, period_s=2.0)
    c = np.zeros(3)
    for t, h in [(0.0, 0.0), (0.5, 0.375), (1.0, 0.5), (2.0, 0.0), (3.0, 0.5)]:
        rot, tr = compose([b], t, c, c)
        np.testing.assert_allclose(tr, [0, h, 0], atol=1e-12)
        np.testing.assert_allclose(rot, np.eye(3))


def test_orbit_turns_with_or_without_rotation():
    c = np.array([1.0, 0.0, 0.0])
    o = _m("orbit", period_s=4.0)
    rot, tr = compose([o], 1.0, c, c)  # quarter turn about the origin (the scene centre)
    np.testing.assert_allclose(rot @ c + tr, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(rot, axis_angle_matrix(UP, math.pi / 2), atol=1e-12)
    o2 = _m("orbit", period_s=4.0, turn=False, center=[0, 0, 0])
    rot, tr = compose([o2], 1.0, c, c)
    np.testing.assert_allclose(rot, np.eye(3))
    np.testing.assert_allclose(c + tr, [0, 0, -1], atol=1e-12)


def test_sway_translation_and_rocking_about_the_base():
    s = _m("sway", amplitude=0.2, period_s=4.0)
    c = np.array([0.0, 1.0, 0.0])
    _, tr = compose([s], 1.0, c, c)
    np.testing.assert_allclose(tr, 0.2 * horizontal_axis(UP), atol=1e-12)
    r = _m("sway", amplitude_deg=30, period_s=4.0, axis=[0, 0, 1])
    base = np.array([0.0, 0.0, 0.0])
    rot, tr = compose([r], 1.0, c, base)  # 30 degrees at the peak, about the base
    np.testing.assert_allclose(rot @ base + tr, base, atol=1e-12)
    np.testing.assert_allclose(rot @ c + tr, [-0.5, math.sqrt(3) / 2, 0], atol=1e-12)


def test_composition_spins_about_the_moved_centroid():
    bounce = _m("bounce", height=1.0, period_s=2.0)
    spin = _m("spin", period_s=4.0)
    c = np.array([3.0, 0.0, 0.0])
    rot, tr = compose([bounce, spin], 1.0, c, c)
    np.testing.assert_allclose(rot @ c + tr, c + [0, 1, 0], atol=1e-12)  # spin kept it centred


def test_apply_rigid_moves_means_and_rotations():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    x = rng.normal(size=(5, 3))
    rot = axis_angle_matrix(np.array([0.0, 0.6, 0.8]), 0.7)
    m, q2 = apply_rigid(x, q, rot, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(m, x @ rot.T + [1, 2, 3], atol=1e-6)
    for i in range(5):
        np.testing.assert_allclose(quat_to_rotmat(q2[i]), rot @ quat_to_rotmat(q[i]), atol=1e-6)
    assert q2.dtype == np.float32 and np.allclose(np.linalg.norm(q2, axis=1), 1, atol=1e-6)


@pytest.mark.parametrize(
    "kind,params,match",
    [
        ("spin", {}, r"motions\[3\]\.params\.period_s: required"),
        ("spin", {"period_s": 0}, r"period_s: expected a number > 0"),
        ("spin", {"period_s": True}, r"period_s: expected a finite number"),
        ("spin", {"period_s": 1, "axis": [0, 0, 0]}, r"axis: must not be the zero vector"),
        ("spin", {"period_s": 1, "axis": [1, 0]}, r"axis: expected \[x, y, z\]"),
        ("spin", {"period_s": 1, "speed": 2}, r"params\.speed: unknown key"),
        ("bounce", {"height": -1, "period_s": 1}, r"height: expected a number > 0"),
        ("bounce", {"height": 1, "period_s": 1, "phase": 1.0}, r"phase: expected a number < 1"),
        ("path", {"times_s": [0]}, r"waypoints: required"),
        ("path", {"waypoints": [[0, 0, 0], [1, 0]], "times_s": [0, 1]}, r"waypoints\[1\]"),
        ("path", {"waypoints": [[0, 0, 0], [1, 0, 0]], "times_s": [1, 1]}, r"strictly increasing"),
        (
            "path",
            {"waypoints": [[0, 0, 0]], "times_s": [0], "interp": "cubic"},
            r"interp: expected one of",
        ),
        ("orbit", {"period_s": 1, "turn": "yes"}, r"turn: expected true or false"),
        ("sway", {"period_s": 1}, r"exactly one of amplitude"),
        ("sway", {"period_s": 1, "amplitude": 1, "amplitude_deg": 3}, r"exactly one of amplitude"),
        # Finite but absurd: the frame's means overflowed float32 (ValueError from Gaussians).
        ("bounce", {"height": 1e300, "period_s": 1}, r"height: expected a number within ±1e\+06"),
        (
            "spin",
            {"period_s": 1, "axis": [0, 1e9, 0]},
            r"axis: expected \[x, y, z\] of finite numbers within",
        ),
        ("path", {"waypoints": [[0, 0, 0], [1e7, 0, 0]], "times_s": [0, 1]}, r"waypoints\[1\]"),
        (
            "path",
            {"waypoints": [[0, 0, 0], [1, 0, 0]], "times_s": [0, 1e9]},
            r"times_s: expected finite",
        ),
    ],
)
def test_parameter_errors_name_index_and_key(kind, params, match):
    spec = MotionSpec(object=1, kind=kind, params=params)
    with pytest.raises(UserError, match=match) as e:
        parse_motion(spec, 3, up=UP, centre=CENTRE, where="s.toml")
    assert str(e.value).startswith("s.toml: scene.motions[3]") and "\n" not in str(e.value)


def test_motions_are_pure_functions_of_time():
    p = _m("path", waypoints=[[0, 0, 0], [1, 1, 1]], times_s=[0, 1], interp="catmull-rom")
    assert isinstance(p, PathMotion)
    a = [compose([p, _m("spin", period_s=3)], t, np.ones(3), np.zeros(3)) for t in (0.1, 0.7)]
    b = [compose([p, _m("spin", period_s=3)], t, np.ones(3), np.zeros(3)) for t in (0.1, 0.7)]
    for (r1, t1), (r2, t2) in zip(a, b):
        assert r1.tobytes() == r2.tobytes() and t1.tobytes() == t2.tobytes()
