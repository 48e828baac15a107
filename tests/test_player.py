"""The DES player on hand-built layouts and a jitter-free profile: a frame's task schedule by
hand (queues, priorities, hash -> MLP, raster last), the frame clock (skipped video frames when
slow, stalls pause media time, start-up), bounded dead links, vsync, corrupt chunks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vegasim.camera import Camera
from vegasim.core import Environment
from vegasim.errors import UserError
from vegasim.network import NS, BandwidthTrace
from vegasim.playback.engine import Engine
from vegasim.playback.layout import synthetic_layout
from vegasim.playback.settings import PlayerSettings
from vegasim.policies import get_policy
from vegasim.soc import build_device, get_config
from vegasim.soc.profile import parse_profile

MS = 1_000_000


def flat_profile(raster_ms=3.0, hash_gpu_ms=2.0):
    """Constant task times (no per-Gaussian terms, no jitter): schedules are computable by hand."""
    procs = {
        n: {"kind": n, "lanes": 1, "idle_w": 0.1, "active_w": 1.0, "jitter_sigma": 0.0}
        for n in ("cpu", "gpu", "npu")
    }
    t = lambda a: {"a_ms": a}  # noqa: E731
    tasks = {
        "reconstruct": {"cpu": t(0.1)},
        "gov_switch": {"cpu": t(1.0)},
        "cull": {"cpu": t(0.5)},
        "hash": {"cpu": t(4.0), "gpu": t(hash_gpu_ms)},
        "sort": {"cpu": t(2.0), "gpu": t(1.0)},
        "mlp": {"cpu": t(2.0), "gpu": t(1.5), "npu": t(1.0)},
        "raster": {"gpu": t(raster_ms)},
    }
    return parse_profile({"name": "flat", "processors": procs, "tasks": tasks}, "flat")


class FixedCams:
    def __init__(self, eye=(0, 0, 0), target=(0, 0, 4)):
        self.cam = Camera.look_at(eye, target, width=64, height=36, fov_x_deg=90)

    def camera_at(self, t):
        return self.cam


class Rec:
    """A trace and a sink that keep everything."""

    def __init__(self):
        self.slices, self.frames, self.objs = [], [], []

    def track(self, name):
        return 0

    def slice(self, track, name, start, end, args=None, cat="task"):
        self.slices.append((track, name, start, end, dict(args or {})))

    def counter(self, *a, **k):
        pass

    def flow(self, *a, **k):
        pass

    def frame(self, r):
        self.frames.append(r)

    def objects(self, rs):
        self.objs.extend(rs)


def run(
    layout,
    *,
    policy="all",
    profile=None,
    config="cpu+gpu+npu",
    bw=None,
    settings=None,
    seed=0,
    cams=None,
    corrupt=None,
    on_corrupt="stop",
):
    env = Environment()
    dev = build_device(env, profile or flat_profile(), get_config(config), seed=seed, jitter=True)
    rec = Rec()
    eng = Engine(
        env,
        dev,
        layout,
        get_policy(policy),
        cams or FixedCams(),
        settings or PlayerSettings(rtt_ms=0.0),
        bw or BandwidthTrace.constant(1e5),
        seed=seed,
        sink=rec,
        trace=rec,
        corrupt=corrupt,
        on_corrupt=on_corrupt,
    )
    return eng.run(), rec


def small(**kw):
    kw.setdefault("n_objects", 2)
    kw.setdefault("n_frames", 60)
    kw.setdefault("dyn", [0.0, 0.0])
    kw.setdefault("spacing", 0.8)
    kw.setdefault("chunk_bytes", 1000)
    return synthetic_layout(**kw)


def test_one_frame_schedule_by_hand():
    st, rec = run(small())
    f = rec.frames[1]
    # A frame in the same GOV with no dynamic object: only the cull (0.5 ms) on the CPU. Then
    # the GPU runs hash0, sort0, hash1, sort1 in rank order (2, 1, 2, 1 ms); each MLP (1 ms)
    # on the NPU right after its hash; the raster (3 ms) after the last task.
    s = f.start_ns
    mine = [
        (tr, n, a - s, b - s, args["object"])
        for tr, n, a, b, args in rec.slices
        if args.get("frame") == 1
    ]
    assert mine == [
        ("cpu", "cull", 0, 0.5 * MS, -1),
        ("gpu", "hash", 0.5 * MS, 2.5 * MS, 0),
        ("gpu", "sort", 2.5 * MS, 3.5 * MS, 0),
        ("npu", "mlp", 2.5 * MS, 3.5 * MS, 0),
        ("gpu", "hash", 3.5 * MS, 5.5 * MS, 1),
        ("gpu", "sort", 5.5 * MS, 6.5 * MS, 1),
        ("npu", "mlp", 5.5 * MS, 6.5 * MS, 1),
        ("gpu", "raster", 6.5 * MS, 9.5 * MS, -1),
    ]
    assert f.latency_ms == 9.5 and f.deadline_met and f.objects_computed == 2
    assert f.decide_ns - s == 0.5 * MS
    # The pre-roll (frame -1) computed both objects of video frame 0 and entered GOV 0.
    pre = [n for tr, n, a, b, args in rec.slices if args.get("frame") == -1]
    assert pre.count("reconstruct") == 2 and pre.count("gov_switch") == 1 and "raster" not in pre


def test_key_frame_reconstructs_everything_and_switches():
    st, rec = run(small(gov_length=30))
    f30 = next(f for f in rec.frames if f.video_frame >= 30)
    names = [n for tr, n, a, b, args in rec.slices if args.get("frame") == f30.frame]
    assert f30.gov_switch and names.count("gov_switch") == 1 and names.count("reconstruct") == 2
    later = rec.frames[f30.frame + 1]
    assert not later.gov_switch


def test_dynamic_objects_reconstruct_every_frame():
    st, rec = run(small(dyn=[0.9, 0.1]))
    k = next(
        f.frame
        for f in rec.frames[1:]
        if f.video_frame != rec.frames[f.frame - 1].video_frame and f.video_frame % 30
    )
    names = [(n, args["object"]) for tr, n, a, b, args in rec.slices if args.get("frame") == k]
    assert ("reconstruct", 0) in names and ("reconstruct", 1) not in names


def test_slow_frames_skip_video_frames():
    st, rec = run(small(), profile=flat_profile(raster_ms=60.0))  # ~66.5 ms per frame
    t0 = st.t0_ns
    vs = [f.video_frame for f in rec.frames]
    assert vs == [int((f.start_ns - t0) * 30 // NS) for f in rec.frames]
    assert all(b - a == 2 for a, b in zip(vs[1:-1], vs[2:-1]))  # every other video frame is skipped
    assert not any(f.deadline_met for f in rec.frames)
    assert st.frames_shown < 32


def test_fast_frames_repeat_the_video_frame_with_new_views():
    st, rec = run(small())  # 9.5 ms frames: about 3.5 frames per video frame
    vs = [f.video_frame for f in rec.frames]
    assert vs[0] == 0 and vs == sorted(vs) and len(vs) > 3 * 60
    # 9.5 ms, and 10.7 ms where a new GOV starts (its switch, 1 ms, and two reconstructs).
    assert {f.latency_ms for f in rec.frames} == {9.5, 10.7}
    assert {f.latency_ms for f in rec.frames if f.gov_switch} == {10.7}


def test_frame_limiter_caps_the_rate():
    st, rec = run(small(), settings=PlayerSettings(rtt_ms=0.0, max_fps=30.0))
    starts = [f.start_ns for f in rec.frames]
    assert all(b - a >= NS // 30 for a, b in zip(starts, starts[1:]))
    assert [f.video_frame for f in rec.frames][:5] == [0, 1, 2, 3, 4]


def test_vsync_shows_frames_at_refreshes():
    st, rec = run(small(), settings=PlayerSettings(rtt_ms=0.0, vsync_hz=60.0))
    p = NS / 60
    for f in rec.frames[:20]:
        k = f.display_ns / p
        assert abs(k - round(k)) < 1e-6 and f.display_ns >= f.end_ns
        assert f.motion_to_photon_ms >= f.latency_ms


def test_startup_waits_for_the_startup_buffer():
    # Chunks of 3.75 MB at 300 Mbps: 0.1 s each, GOVs of 10 frames (1/3 s); 0.5 s of start-up
    # buffer needs GOV 1 (media to 0.667 s): t0 = 0.2 s (the pre-roll took 9.5 ms at 0.1 s).
    lay = small(gov_length=10, chunk_bytes=3_750_000)
    st, rec = run(lay, bw=BandwidthTrace.constant(300))
    assert st.t0_ns == 2 * NS // 10
    assert rec.frames[0].start_ns == st.t0_ns and rec.frames[0].video_frame == 0


def test_a_stall_pauses_media_time():
    # 2.5 MB chunks take 0.1 s at 200 Mbps: GOV 0 arrives at 0.1 s; the link is dead from
    # 0.1 s to 3 s, so GOV 1 (frames 30..59) arrives at 3.1 s, and playback, at frame 30
    # since about 1.1 s, waits for it.
    lay = small(chunk_bytes=[2_500_000, 2_500_000])
    bw = BandwidthTrace(np.array([0.0, 0.1, 3.0]), np.array([200.0, 0.0, 200.0]), 100.0)
    st, rec = run(lay, bw=bw, settings=PlayerSettings(rtt_ms=0.0, startup_s=0.1))
    assert st.stalls == 1
    after = next(f for f in rec.frames if f.stall_before_ms > 0)
    assert after.video_frame == 30  # media time paused at the GOV boundary
    assert after.start_ns == 3_100_000_000
    stall_ms = after.stall_before_ms
    assert st.stall_ns / 1e6 == stall_ms and 1900 < stall_ms < 2100
    # After the stall, media time runs from where it stopped.
    nxt = rec.frames[after.frame + 5]
    media = nxt.start_ns - st.t0_ns - st.stall_ns
    assert nxt.video_frame == int(media * 30 // NS)


def test_dead_link_gives_up_within_its_bound():
    lay = small()
    st, rec = run(
        lay,
        bw=BandwidthTrace.from_rows([(0, 0)]),
        settings=PlayerSettings(rtt_ms=0.0, stall_allowance_s=5.0),
    )
    assert st.gave_up and st.t0_ns is None and rec.frames == []
    assert st.end_ns == 7 * NS  # 2 s of video + 5 s allowance


def test_zero_bandwidth_midway_ends_with_stalls():
    lay = small(chunk_bytes=[2_500_000, 2_500_000])
    bw = BandwidthTrace(np.array([0.0, 0.1]), np.array([200.0, 0.0]), 1000.0)
    st, rec = run(
        lay, bw=bw, settings=PlayerSettings(rtt_ms=0.0, startup_s=0.1, stall_allowance_s=3.0)
    )
    assert st.gave_up and st.stalls == 1 and st.end_ns == 5 * NS
    assert max(f.video_frame for f in rec.frames) == 29


def test_vega_plans_within_budget_and_meets_deadlines_without_jitter():
    lay = synthetic_layout(n_objects=12, n_frames=60, gaussians=30000, spacing=0.6)
    from vegasim.soc import load_profile

    prof = load_profile("galaxy-s24")
    st, rec = run(lay, policy="vega", profile=prof)
    for f in rec.frames:
        for p in ("cpu", "gpu"):
            assert f.planned_ms[p] <= f.budget_ms[p] + 1e-9
    assert st.deadlines_met / st.frames_shown > 0.9
    assert 0 < np.mean([f.objects_computed for f in rec.frames]) < 12


def test_objects_entering_view_are_fresh_and_go_first():
    class Turning:
        def camera_at(self, t):  # looks at object 0, then turns towards the others
            x = min(t, 1.5) * 3
            return Camera.look_at((x, 0, 0), (x, 0, 4), width=64, height=36, fov_x_deg=40)

    lay = synthetic_layout(n_objects=6, n_frames=60, gaussians=2000, spacing=1.5)
    st, rec = run(lay, policy="vega", cams=Turning(), profile=flat_profile())
    states = {}
    for r in rec.objs:
        states.setdefault(r.object, []).append(r.state)
    # Every object that became visible was computed the first frame it was visible (the
    # budget has room), never drawn stale before that.
    for o, seq in states.items():
        seen = [s for s in seq if s != "culled"]
        if seen:
            assert seen[0] in ("cpu", "gpu"), (o, seq[:10])


def test_runs_are_deterministic():
    lay = synthetic_layout(n_objects=8, n_frames=60, gaussians=5000)
    from vegasim.soc import load_profile

    a = run(lay, policy="random", profile=load_profile("galaxy-s25"), seed=3)[1]
    b = run(lay, policy="random", profile=load_profile("galaxy-s25"), seed=3)[1]
    c = run(lay, policy="random", profile=load_profile("galaxy-s25"), seed=4)[1]
    assert a.frames == b.frames and a.slices == b.slices and a.objs == b.objs
    assert a.frames != c.frames


def test_corrupt_chunk_stops_or_is_concealed():
    lay = small(chunk_bytes=1000)
    msg = "gov_0001.safetensors: checksum mismatch"
    with pytest.raises(UserError, match="gov_0001.safetensors: checksum mismatch"):
        run(lay, corrupt={1: msg})
    st, rec = run(lay, corrupt={1: msg}, on_corrupt="conceal")
    assert st.concealed_govs == {1} and st.frames_concealed > 0
    assert max(f.video_frame for f in rec.frames) == 29  # frozen on GOV 0's last frame
    with pytest.raises(UserError, match="no earlier good GOV"):
        run(lay, corrupt={0: "gov_0000: bad"}, on_corrupt="conceal")


def test_loops_replay_the_stream():
    lay = small(n_frames=30)
    st, rec = run(lay, settings=PlayerSettings(rtt_ms=0.0, loops=3, max_fps=30.0))
    assert st.video_frames == 90 and rec.frames[-1].video_frame == 29
    assert sum(1 for f in rec.frames if f.gov_switch) == 2  # re-entering GOV 0 twice


def test_without_early_culling_every_object_is_offered():
    class Away:
        def camera_at(self, t):  # looking away from every object
            return Camera.look_at((0, 0, 0), (0, 0, -4), width=64, height=36, fov_x_deg=60)

    lay = small()
    st, rec = run(lay, cams=Away())
    assert all(f.objects_visible == 0 for f in rec.frames)
    st, rec = run(lay, cams=Away(), settings=PlayerSettings(rtt_ms=0.0, early_cull=False))
    assert all(f.objects_visible == 2 and f.objects_computed == 2 for f in rec.frames)
    assert not any(n == "cull" for _, n, *_ in rec.slices)
    assert rec.frames[1].latency_ms == 9.0  # the 9.5 ms schedule less the 0.5 ms cull


def test_distance_is_the_mean_over_an_objects_gaussians_and_follows_its_box():
    lay = synthetic_layout(n_objects=2, n_frames=30, dyn=[1.0, 0.0], motion=0.5)
    # Without samples: the box's corners and centre. Object 1 sits at x = 0.75, z = 4.
    c1 = lay.boxes[0, 1].mean(axis=0)
    corners = c1 + np.array(
        [[x, y, z] for x in (-0.25, 0.25) for y in (-0.25, 0.25) for z in (-0.25, 0.25)]
        + [[0, 0, 0]]
    )
    assert lay.distance(0, np.zeros(3))[1] == pytest.approx(np.linalg.norm(corners, axis=1).mean())
    # A "room": samples on a sphere of radius 3 around the box centre. From its centre the
    # room is 3 away on average, though inside its box; the object moves, the samples with it.
    rng = np.random.default_rng(0)
    u = rng.normal(size=(64, 3))
    ring = 3.0 * u / np.linalg.norm(u, axis=1, keepdims=True)
    small = np.zeros((64, 3))
    room = synthetic_layout(n_objects=2, n_frames=30, dyn=[1.0, 0.0], motion=0.5)
    room = dataclasses.replace(room, samples=np.stack([ring, small]))
    for v in (0, 7):
        centre = room.boxes[v, 0].mean(axis=0)
        assert room.distance(v, centre)[0] == pytest.approx(3.0)
    assert not np.allclose(room.boxes[0, 0], room.boxes[7, 0])  # it did move
    # Far objects rank below near ones through prox, an enclosing room included.
    d = room.distance(0, room.boxes[0, 1].mean(axis=0))
    assert d[1] == pytest.approx(0.0) and d[0] > 1.0


def test_proximity_setting_picks_the_distance_prox_comes_from():
    lay = small(n_objects=3, n_frames=5, dyn=[0.0, 0.0, 0.0])
    # Object 0 a "room" around the camera at the origin: its box holds the camera, its
    # Gaussians lie 10 m away. By box it is nearest (prox 1); by its Gaussians, farthest.
    u = np.random.default_rng(1).normal(size=(64, 3))
    far = 10.0 * u / np.linalg.norm(u, axis=1, keepdims=True)
    boxes = np.array(lay.boxes)
    boxes[:, 0] = [[-10, -10, -10], [10, 10, 10]]
    samples = np.zeros((3, 64, 3))  # objects 1 and 2: their box centres
    samples[0] = far
    lay = dataclasses.replace(lay, boxes=boxes, samples=samples)
    for how, room_prox in (("box", 1.0), ("gaussians", 0.0)):
        _, rec = run(lay, settings=PlayerSettings(rtt_ms=0.0, proximity=how))
        room = [o for o in rec.objs if o.object == 0 and o.visible]
        assert room and all(o.prox == pytest.approx(room_prox) for o in room), how
        if how == "gaussians":
            assert all(o.distance == pytest.approx(10.0) for o in room)
