"""Viewpoint traces: CSV I/O and errors, interpolation, and the motion generators."""

import math

import numpy as np
import pytest

from vegasim.camera import quat_to_rotmat, rotmat_to_quat
from vegasim.errors import UserError
from vegasim.scene.synth import build_preset
from vegasim.scene.synth.xform import rot_y
from vegasim.viewpoint import (
    ViewpointTrace,
    default_viewpoint,
    look_rotation,
    orbit,
    seated,
    slerp,
    viewpoint_for,
    walk,
)


def _trace(fov=False):
    q0 = rotmat_to_quat(np.eye(3))
    q1 = rotmat_to_quat(rot_y(math.pi / 2))
    return ViewpointTrace(
        np.array([0.0, 1.0]),
        np.array([[0.0, 1.0, 0.0], [2.0, 1.0, -4.0]]),
        np.stack([q0, q1]),
        np.array([50.0, 70.0]) if fov else None,
    )


def test_csv_round_trip(tmp_path):
    for fov in (False, True):
        tr = orbit((0, 1, 0), 2.0, 0.5, 4.0, 1.0, fov_deg=65.0 if fov else None)
        p = tmp_path / f"t{fov}.csv"
        tr.to_csv(p)
        back = ViewpointTrace.from_csv(p)
        assert p.read_text().splitlines()[0] == (
            "time_s,px,py,pz,qw,qx,qy,qz" + (",fov_deg" if fov else "")
        )
        np.testing.assert_allclose(back.times, tr.times, atol=1e-9)
        np.testing.assert_allclose(back.positions, tr.positions, atol=1e-8)
        np.testing.assert_allclose(back.quats, tr.quats, atol=1e-8)
        assert (back.fovs is None) == (not fov)
        assert back.source == str(p)


def test_slerp_midpoint_is_the_half_rotation():
    tr = _trace()
    pos, q, fov = tr.pose_at(0.5)
    np.testing.assert_allclose(quat_to_rotmat(q), rot_y(math.pi / 4), atol=1e-12)
    np.testing.assert_allclose(pos, [1.0, 1.0, -2.0])
    assert fov is None
    # A quarter of the way: a quarter of the angle (slerp is uniform in angle, lerp is not).
    np.testing.assert_allclose(quat_to_rotmat(tr.pose_at(0.25)[1]), rot_y(math.pi / 8), atol=1e-12)
    # The short way round, whatever the sign of the stored quaternion.
    q1 = rotmat_to_quat(rot_y(math.pi / 2))
    np.testing.assert_allclose(
        quat_to_rotmat(slerp(np.array([1.0, 0, 0, 0]), -q1, 0.5)), rot_y(math.pi / 4), atol=1e-12
    )


def test_clamped_at_the_ends_and_fov_interpolated():
    tr = _trace(fov=True)
    for t, i in ((-5.0, 0), (0.0, 0), (1.0, 1), (9.0, 1)):
        pos, q, fov = tr.pose_at(t)
        np.testing.assert_allclose(pos, tr.positions[i])
        np.testing.assert_allclose(q, tr.quats[i])
        assert fov == tr.fovs[i]
    assert tr.pose_at(0.5)[2] == pytest.approx(60.0)
    assert tr.duration_s == 1.0
    cam = tr.camera_at(0.5, 400, 300, fov_deg=30.0)
    assert cam.fov_x == pytest.approx(math.radians(60.0))  # the trace's FOV wins
    assert _trace().camera_at(0.5, 400, 300, 30.0).fov_x == pytest.approx(math.radians(30.0))
    np.testing.assert_allclose(cam.position, [1.0, 1.0, -2.0])


@pytest.mark.parametrize(
    "text,needle",
    [
        ("", "empty"),
        ("time,px,py,pz,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n", "line 1: header"),
        ("time_s,px,py,pz,qw,qx,qy,qz\n", "no samples"),
        ("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,0,abc,0,1,0,0,0\n", "line 3, column py"),
        (
            "time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0,0,0,0,1,0,0,0\n",
            "line 3, column time_s",
        ),
        ("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,0,0,0,0,0\n", "line 2, columns qw..qz"),
        ("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,0,1,0,0\n", "line 2: expected 8 columns"),
        ("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,nan,1,0,0,0\n", "line 2, column pz: not finite"),
        ("time_s,px,py,pz,qw,qx,qy,qz,fov_deg\n0,0,0,0,1,0,0,0,400\n", "line 2, column fov_deg"),
        # The quaternion: its norm underflows to 0 and the trace raised ValueError.
        (
            "time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,3,1e-300,0,0,0\n",
            "line 2, columns qw..qz: quaternion length 1e-300",
        ),
        ("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,3,1e300,0,0,0\n", "quaternion length 1e+300"),
        (
            "time_s,px,py,pz,qw,qx,qy,qz\n0,1e9,0,0,1,0,0,0\n",
            "line 2, columns px..pz: a position beyond",
        ),
        (
            "time_s,px,py,pz,qw,qx,qy,qz\n1e9,0,0,0,1,0,0,0\n",
            "line 2, column time_s: 1e+09 is beyond",
        ),
    ],
)
def test_bad_csvs_name_file_line_and_column(tmp_path, text, needle):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(UserError) as e:
        ViewpointTrace.from_csv(p)
    msg = str(e.value)
    assert str(p) in msg and needle in msg and "\n" not in msg


def test_missing_file(tmp_path):
    with pytest.raises(UserError, match="not found"):
        ViewpointTrace.from_csv(tmp_path / "nope.csv")
    with pytest.raises(UserError, match="is a folder, expected a viewpoint trace CSV"):
        ViewpointTrace.from_csv(tmp_path)


def test_unnormalised_quaternions_in_range_are_normalised(tmp_path):
    p = tmp_path / "q.csv"
    p.write_text("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,3,1e-5,0,0,0\n1,0,0,3,0,0,2e5,0\n")
    tr = ViewpointTrace.from_csv(p)
    np.testing.assert_allclose(tr.quats, [[1, 0, 0, 0], [0, 0, 1, 0]])


def test_orbit_looks_at_the_centre():
    tr = orbit((1.0, 0.5, -1.0), 2.0, 0.7, 8.0, 4.0, rate_hz=30)
    assert len(tr) == 121 and tr.times[1] == pytest.approx(1 / 30)
    rel = tr.positions - [1.0, 0.5, -1.0]
    np.testing.assert_allclose(np.hypot(rel[:, 0], rel[:, 2]), 2.0)
    np.testing.assert_allclose(rel[:, 1], 0.7)
    for t in (0.0, 1.3, 3.9):
        u, v, z = tr.camera_at(t, 200, 100).project(np.array([[1.0, 0.5, -1.0]]))[0]
        assert z > 0 and u == pytest.approx(100, abs=0.3) and v == pytest.approx(50, abs=0.3)
    az = np.unwrap(np.arctan2(rel[:, 0], rel[:, 2]))
    assert az[-1] - az[0] == pytest.approx(math.pi, rel=1e-6)  # half a period in 4 s
    sweep = orbit((0, 0, 0), 1.0, 0.0, 4.0, 4.0, sweep_deg=60.0)
    az = np.degrees(np.arctan2(sweep.positions[:, 0], sweep.positions[:, 2]))
    assert az.max() == pytest.approx(30, abs=0.1) and az.min() == pytest.approx(-30, abs=0.1)


def test_walk_keeps_its_speed_and_looks_ahead():
    wp = [(0.0, 1.6, 0.0), (2.0, 1.6, 0.0), (2.0, 1.6, 2.0)]
    tr = walk(wp, 0.8, bob_m=0.0, rate_hz=50)
    np.testing.assert_allclose(tr.positions[0], wp[0], atol=1e-9)
    np.testing.assert_allclose(tr.positions[-1], wp[-1], atol=0.02)
    step = np.linalg.norm(np.diff(tr.positions, axis=0), axis=1) * 50
    np.testing.assert_allclose(step[:-1], 0.8, rtol=0.02)
    fwd = np.stack([quat_to_rotmat(q)[:, 2] for q in tr.quats])
    vel = np.diff(tr.positions, axis=0)
    vel /= np.linalg.norm(vel, axis=1, keepdims=True)
    assert np.median((fwd[:-1] * vel).sum(1)) > 0.95  # facing where it goes
    at = walk(wp, 0.8, look_at=(1.0, 1.0, 1.0), look_weight=1.0)
    for i in (0, len(at) // 2):
        d = np.array([1.0, 1.0, 1.0]) - at.positions[i]
        assert quat_to_rotmat(at.quats[i])[:, 2] @ d / np.linalg.norm(d) > 0.99


def test_seated_sways_and_turns_quickly_and_back():
    eye, target = np.array([0.0, 1.2, 2.0]), np.array([0.0, 1.0, -1.0])
    tr = seated(eye, target, 30.0, seed=4, turns_per_min=6, turn_speed_dps=300)
    assert np.linalg.norm(tr.positions - eye, axis=1).max() < 0.06
    fwd = np.stack([quat_to_rotmat(q)[:, 2] for q in tr.quats])
    base = (target - eye) / np.linalg.norm(target - eye)
    off = np.degrees(np.arccos(np.clip(fwd @ base, -1, 1)))
    assert off.max() > 55  # at least one big turn ...
    assert np.median(off) < 8  # ... but mostly watching the scene
    rate = np.degrees(np.arccos(np.clip((fwd[1:] * fwd[:-1]).sum(1), -1, 1))) * 90
    assert rate.max() == pytest.approx(300, rel=0.15)  # a few hundred degrees per second
    again = seated(eye, target, 30.0, seed=4, turns_per_min=6, turn_speed_dps=300)
    np.testing.assert_array_equal(again.quats, tr.quats)
    assert not np.allclose(seated(eye, target, 30.0, seed=5).quats, tr.quats)
    # Upright: no roll, the camera's x axis stays horizontal.
    right = np.stack([quat_to_rotmat(q)[:, 0] for q in tr.quats])
    assert np.abs(right[:, 1]).max() < 1e-9


def test_look_rotation_matches_look_at():
    from vegasim.camera import Camera

    c = Camera.look_at((1, 2, 3), (0, 1, -1), width=10, height=10)
    np.testing.assert_allclose(
        look_rotation(np.array([0, 1, -1]) - [1, 2, 3]), c.rotation, atol=1e-12
    )


def test_default_viewpoint_stays_inside_the_kitchen_and_circles_the_court():
    kitchen = build_preset("kitchen", scale=0.02)
    tr = default_viewpoint(kitchen, 6.0, seed=0)
    lo, hi = kitchen.bounds()
    assert (tr.positions > lo + 0.3).all() and (tr.positions < hi - 0.3).all()
    # It looks where the rig looks (the island), never at the back of the room.
    cams = kitchen.rig(64, 48)
    centre = np.mean([c.position + 3.0 * c.forward for c in cams], axis=0)
    for t in (0.0, 2.0, 4.0):
        u, v, z = tr.camera_at(t, 64, 48).project(centre[None])[0]
        assert z > 0 and 0 < u < 64 and 0 < v < 48
    court = build_preset("court", scale=0.02)
    tr = default_viewpoint(court, 12.0)
    az = np.unwrap(np.arctan2(tr.positions[:, 0], tr.positions[:, 2]))
    assert abs(az[-1] - az[0]) == pytest.approx(2 * math.pi, rel=0.01)  # a full orbit


def test_viewpoint_for_a_scenario(tmp_path):
    from vegasim.scenario import load_scenario

    sc = load_scenario("quickstart")
    scene = build_preset("quickstart", scale=0.02)
    shipped = viewpoint_for(sc, scene, 3.0)
    assert shipped.source.endswith("quickstart-orbit.csv")
    centre = np.array([0.0, 1.0, -0.8])  # where the quickstart rig looks
    for gen in ("orbit", "seated", "walk"):
        tr = viewpoint_for(
            sc.with_overrides({"viewpoint.trace": "", "viewpoint.generator": gen}), scene, 3.0
        )
        assert tr.source == gen
        assert tr.duration_s == pytest.approx(3.0, abs=0.05)
        lo, hi = scene.bounds()
        assert (tr.positions > lo).all() and (tr.positions < hi).all()  # inside the room
        u, v, z = tr.camera_at(0.0, 64, 48).project(centre[None])[0]
        assert z > 0 and 0 <= u <= 64 and 0 <= v <= 48, gen
    default = viewpoint_for(sc.with_overrides({"viewpoint.trace": ""}), scene, 3.0)
    np.testing.assert_array_equal(default.positions, default_viewpoint(scene, 3.0, 0).positions)


# -- the paper's protocol: a fixed, held-out test camera per preset ----------------------------
TESTCAM_PRESETS = ("court", "kitchen", "quickstart")


@pytest.mark.parametrize("preset", TESTCAM_PRESETS)
def test_test_camera_is_fixed_held_out_and_sees_the_moving_objects(preset):
    """traces/<preset>-testcam.csv: one pose held for the whole run, on none of the training rig's
    cameras, whose view keeps most of the preset's moving objects through the player's own cull
    test (boxes against the frustum), frame after frame."""
    from vegasim.scenario import load_scenario
    from vegasim.tasks.cull import visible_boxes

    sc = load_scenario(f"{preset}-testcam")
    tr = viewpoint_for(sc, build_preset(preset, scale=0.02, frames=1), 10.0)
    assert tr.source.endswith(f"traces/{preset}-testcam.csv") and len(tr) == 1
    r = sc.render
    first = tr.camera_at(0.0, r.width, r.height, r.fov_deg)
    for t in (0.0, 1.7, 1e4):  # fixed: the same camera at any time
        c = tr.camera_at(t, r.width, r.height, r.fov_deg)
        np.testing.assert_array_equal(c.position, first.position)
        np.testing.assert_array_equal(c.rotation, first.rotation)
    scene = build_preset(preset, scale=0.05)
    rig = scene.rig(r.width, r.height)
    gaps = [np.linalg.norm(c.position - first.position) for c in rig]
    assert min(gaps) > 0.1  # held out: at least 10 cm from every camera the encoder trained with
    dyn = [o.id for o in scene.objects if o.role == "dynamic"]
    frames = range(0, scene.n_frames, 5)
    seen = np.zeros((len(frames), len(dyn)), bool)
    planes = first.frustum_planes()
    for f, v in enumerate(frames):
        g = scene.frame(v)
        ix = g.object_index
        boxes = np.array([[g.means[ix[k]].min(0), g.means[ix[k]].max(0)] for k in dyn], np.float64)
        seen[f] = visible_boxes(boxes, planes)
    share = seen.mean(axis=0)  # per moving object, the share of frames it is in view
    assert (share >= 0.9).mean() >= 0.8, dict(
        zip((scene.objects[k].name for k in dyn), share.round(2))
    )
    assert share.min() >= 0.5


@pytest.mark.parametrize("preset", TESTCAM_PRESETS)
def test_test_camera_scenario_checks_and_plays_the_preset_stream(cli, preset):
    """scenarios/<preset>-testcam.toml passes `vegasim scenario check` and is <preset>.toml with
    the test camera for viewer: the same scene, encoder, display and network (one stream for
    both), the S24 at 30 FPS."""
    from vegasim.scenario import load_scenario

    code, out, err = cli("scenario", "check", f"{preset}-testcam")
    assert code == 0 and f"{preset}-testcam: ok" in out, err
    base, cam = load_scenario(preset).to_dict(), load_scenario(f"{preset}-testcam").to_dict()
    assert cam["viewpoint"] == {**base["viewpoint"], "trace": f"traces/{preset}-testcam.csv"}
    assert (cam["device"]["name"], cam["device"]["config"], cam["player"]["target_fps"]) == (
        "galaxy-s24",
        "cpu+gpu+npu",
        30.0,
    )
    for d in (base, cam):
        for k in ("name", "description", "viewpoint", "source_file"):
            d.pop(k, None)
    assert cam == base


@pytest.mark.slow
def test_make_traces_gives_the_shipped_test_cameras(tmp_path):
    """traces/make_traces.py chooses the same test cameras again, byte for byte."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("make_traces", root / "traces" / "make_traces.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for preset in mod.TEST_CAMERA_PRESETS:
        tr, why = mod.test_camera(preset)
        tr.to_csv(tmp_path / "t.csv")
        assert (tmp_path / "t.csv").read_bytes() == (
            root / "traces" / f"{preset}-testcam.csv"
        ).read_bytes(), why
