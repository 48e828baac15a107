"""The player's steps one at a time (vegasim.playback.steps, dispatch, pipeline, stats), a
device with a fourth processor and one without an NPU played with no engine change, and golden
digests of small timeline runs that pin every event time (taken before the engine was split
into steps; a change to them is a change of the simulation, not a refactor)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import ClassVar

import numpy as np
import pytest

from vegasim.camera import Camera
from vegasim.core import Environment
from vegasim.errors import UserError
from vegasim.network import BandwidthTrace
from vegasim.playback.dispatch import FrameTasks
from vegasim.playback.engine import Engine
from vegasim.playback.layout import synthetic_layout
from vegasim.playback.outputs import CsvSink
from vegasim.playback.pipeline import (
    VEGA,
    Estimates,
    ObjectTask,
    Pipeline,
    record_processors,
    route,
)
from vegasim.playback.records import FRAME_COLUMNS, FrameColumns
from vegasim.playback.settings import PlayerSettings
from vegasim.playback.stats import ReuseErrors, RunStats
from vegasim.playback.steps import (
    Budget,
    FrameTiming,
    ObjectResults,
    Plan,
    Playhead,
    balanced,
    cull,
    decide,
    frame_budget,
    frame_record,
    make_view,
    object_records,
    rank,
    serial_part,
)
from vegasim.policies import Decision, PolicyBase, View, get_policy
from vegasim.policies.check import build_view, object_view
from vegasim.soc import build_device, get_config, load_profile, processor_config
from vegasim.soc.profile import parse_profile
from vegasim.tasks.priority import DELTA
from vegasim.trace import NullTrace, TraceWriter

RECON = [{"gaussians": 1.0, "objects": 1.0}] * 8


class Walk:
    def camera_at(self, t):
        return Camera.look_at((0.4 * t - 1, 0.1, 0), (0, 0, 4), width=96, height=54, fov_x_deg=70)


def cam(eye=(0, 0, 0), target=(0, 0, 4)):
    return Camera.look_at(eye, target, width=64, height=36, fov_x_deg=90)


# ---------------------------------------------------------------- serial part
def test_serial_part_entering_a_chunk_rebuilds_everything_after_the_switch():
    lay = synthetic_layout(n_objects=3, n_frames=40, gov_length=20, dyn=[0.9, 0.1, 0.0])
    part = serial_part(lay, Playhead(), 0, 0, early_cull=True, reconstruct_features=RECON)
    assert [(t.name, t.obj) for t in part.tasks] == [
        ("gov_switch", -1),
        ("reconstruct", 0),
        ("reconstruct", 1),
        ("reconstruct", 2),
        ("cull", -1),
    ]
    assert part.switch and part.tasks[0].features == {"bytes": 24_400_000.0}
    assert part.playhead == Playhead(0, (0, 0), 0)
    # The next video frame of the same GOV: only the dynamic object (stored), no switch.
    nxt = serial_part(lay, part.playhead, 1, 0, early_cull=True, reconstruct_features=RECON)
    assert [(t.name, t.obj) for t in nxt.tasks] == [
        ("reconstruct", 0),
        ("cull", -1),
    ] and not nxt.switch
    # The same video frame again (a faster frame than the video): only the cull; none without early culling.
    again = serial_part(lay, nxt.playhead, 1, 0, early_cull=True, reconstruct_features=RECON)
    assert [t.name for t in again.tasks] == ["cull"]
    assert (
        serial_part(lay, nxt.playhead, 1, 0, early_cull=False, reconstruct_features=RECON).tasks
        == ()
    )
    # The second loop's chunk of GOV 0 switches again (a new key colour load).
    loop2 = serial_part(
        lay, Playhead(1, (0, 20), 39), 0, 2, early_cull=True, reconstruct_features=RECON
    )
    assert loop2.switch and loop2.playhead.key == (1, 0)


def test_serial_part_follows_the_pipelines_order():
    lay = synthetic_layout(n_objects=2, n_frames=20)
    part = serial_part(
        lay,
        Playhead(),
        0,
        0,
        early_cull=True,
        reconstruct_features=RECON,
        order=("cull", "reconstruct"),
    )
    assert [t.name for t in part.tasks] == ["cull", "reconstruct", "reconstruct"]


# ---------------------------------------------------------------- cull and rank
def test_cull_keeps_what_the_frustum_meets():
    lay = synthetic_layout(n_objects=3, n_frames=5, spacing=3.0)  # objects at x = -3, 0, 3, z = 4
    narrow = Camera.look_at((0, 0, 0), (0, 0, 4), width=64, height=36, fov_x_deg=30)
    assert cull(lay, 0, narrow, early_cull=True).tolist() == [1]
    assert cull(lay, 0, cam(target=(0, 0, -4)), early_cull=True).tolist() == []
    assert cull(lay, 0, cam(target=(0, 0, -4)), early_cull=False).tolist() == [0, 1, 2]


def test_rank_is_eq8_with_ages_from_the_last_computed_frame():
    lay = synthetic_layout(n_objects=3, n_frames=5, spacing=1.0, dyn=[0.9, 0.3, 0.0])
    res = ObjectResults(3)
    res.computed([0], 2)  # object 0 computed in frame 2, the others never
    vis = np.array([0, 1, 2])
    r = rank(
        lay,
        0,
        5,
        vis,
        cam(eye=(-1, 0, 0), target=(-1, 0, 4)),
        proximity_by="box",
        has_result=res.has_result,
        last_k=res.last_k,
    )
    assert r.fresh.tolist() == [False, True, True] and r.age.tolist() == [3, 0, 0]
    assert r.prox[0] == 1.0 and r.prox[2] == 0.0  # the nearest and the farthest box
    np.testing.assert_array_equal(r.prio, r.dyn + r.prox + DELTA * r.age)
    assert (
        r.dyn.tolist() == [0.9, 0.3, 0.0]
        and r.tile_pairs.shape == (3,)
        and (r.tile_pairs > 0).all()
    )
    by_gauss = rank(
        lay,
        0,
        5,
        vis,
        cam(),
        proximity_by="gaussians",
        has_result=res.has_result,
        last_k=res.last_k,
    )
    np.testing.assert_allclose(by_gauss.distance_all, lay.distance(0, np.zeros(3)))


# ---------------------------------------------------------------- budget, view, decision
def test_frame_budget_is_what_the_period_leaves_less_the_margin():
    b = frame_budget(3.0, 5.0, period_ms=1000 / 30, placement=("cpu", "gpu"), safety_margin=0.1)
    assert b.fixed_ms == 8.0 and dict(b.budgets_ms) == {
        "cpu": pytest.approx((1000 / 30 - 8) * 0.9),
        "gpu": pytest.approx((1000 / 30 - 8) * 0.9),
    }
    assert dict(
        frame_budget(30.0, 10.0, period_ms=33.3, placement=("cpu",), safety_margin=0.1).budgets_ms
    ) == {"cpu": 0.0}


def test_make_view_carries_the_terms_estimates_and_learnt_errors():
    lay = synthetic_layout(n_objects=2, n_frames=5, gaussians=[1000, 2000])
    res = ObjectResults(2)
    r = rank(
        lay,
        0,
        0,
        np.array([0, 1]),
        cam(),
        proximity_by="box",
        has_result=res.has_result,
        last_k=res.last_k,
    )
    est = [MappingProxyType({"cpu": 1.0, "gpu": 0.5}), MappingProxyType({"cpu": 2.0, "gpu": 1.0})]
    errors = ReuseErrors(lay.object_ids)
    errors.learn({1: 0.3}, Decision({1: "reuse"}))
    errors.learn({1: 0.1}, Decision({1: "gpu"}))
    view = make_view(
        4,
        0,
        lay,
        r,
        Budget(5.0, MappingProxyType({"cpu": 9.0, "gpu": 9.0})),
        est_ms=est,
        own_ms=[0.25, 0.5],
        reuse_error=errors.error,
        placement=("cpu", "gpu"),
        offload=True,
        period_ms=33.0,
        safety_margin=0.1,
        observed={"cpu": 1.1, "gpu": None, "npu": None},
    )
    a, b = view.objects
    assert (a.id, a.gaussians, a.est_ms["gpu"], a.est_mlp_npu_ms, a.reuse_error) == (
        0,
        1000,
        0.5,
        0.25,
        None,
    )
    assert b.reuse_error == pytest.approx(0.2) and b.fresh and b.age == 0
    assert view.fixed_ms == 5.0 and view.mlp_on_npu and view.observed_ratio["cpu"] == 1.1


def test_decide_orders_fresh_first_then_by_priority_or_as_the_decision_says():
    objs = [
        object_view(1, est_ms={"cpu": 1.0}, prio=0.5),
        object_view(2, est_ms={"cpu": 1.0}, prio=1.5),
        object_view(3, est_ms={"cpu": 1.0}, prio=0.1, fresh=True),
    ]
    view = build_view(objs, {"cpu": 10.0})

    @dataclass(frozen=True)
    class Fixed(PolicyBase):
        name: ClassVar[str] = "fixed"
        order: tuple[int, ...] | None = None

        def decide(self, view, state):
            return Decision({1: "cpu", 2: "cpu", 3: "cpu"}, order=self.order)

    assert [o.id for o in decide(Fixed(), {}, view, name="fixed").computed] == [3, 2, 1]
    assert [o.id for o in decide(Fixed((1, 3, 2)), {}, view, name="fixed").computed] == [1, 3, 2]
    with pytest.raises(UserError, match="policy 'fixed'"):
        decide(Fixed((1, 3)), {}, view, name="fixed")


def test_preroll_balances_the_largest_first():
    objs = [
        object_view(i, est_ms={"cpu": t, "gpu": t})
        for i, t in ((1, 4.0), (2, 3.0), (3, 2.0), (4, 2.0))
    ]
    d = balanced(build_view(objs, {"cpu": 0.0, "gpu": 0.0}))
    assert dict(d) == {1: "cpu", 2: "gpu", 3: "gpu", 4: "cpu"}  # loads 6 and 5


# ---------------------------------------------------------------- draw and records
def _frame_fixture():
    lay = synthetic_layout(n_objects=4, n_frames=5, gaussians=[1000, 2000, 3000, 4000], spacing=1.0)
    res = ObjectResults(4)
    res.computed([2], 0)  # object 2 has results from an earlier frame
    vis = np.array([0, 1, 2])
    r = rank(
        lay, 1, 1, vis, cam(), proximity_by="box", has_result=res.has_result, last_k=res.last_k
    )
    est = [MappingProxyType({"cpu": 1.0 + i, "gpu": 0.5 + i}) for i in range(4)]
    view = make_view(
        1,
        1,
        lay,
        r,
        Budget(4.0, MappingProxyType({"cpu": 20.0, "gpu": 20.0})),
        est_ms=est,
        own_ms=None,
        reuse_error=lambda i: None,
        placement=("cpu", "gpu"),
        offload=False,
        period_ms=33.0,
        safety_margin=0.1,
        observed={},
    )
    plan = Plan.of(Decision({0: "gpu", 1: "reuse", 2: "reuse"}), (view.objects[0],))
    res.computed([0], 1)
    return lay, res, r, view, plan


def test_drawn_is_every_visible_object_with_results():
    lay, res, r, view, plan = _frame_fixture()
    drawn = res.draw(lay, r)
    assert drawn.ids == (0, 2) and drawn.gaussians == 4000
    assert drawn.tile_pairs == pytest.approx(float(r.tile_pairs[[0, 2]].sum()))


def test_frame_and_object_records():
    lay, res, r, view, plan = _frame_fixture()
    drawn = res.draw(lay, r)
    rec = frame_record(
        k=1,
        v=1,
        gov=0,
        timing=FrameTiming(100, 200, 30_000_100, 33_000_000),
        period_ns=33_333_333,
        stall_ms=0.0,
        n_objects=4,
        view=view,
        plan=plan,
        drawn=drawn,
        switch=False,
        busy_ns={"cpu": 500_000, "gpu": 2_000_000},
        placeable=("cpu", "gpu"),
        processors=("cpu", "gpu", "npu"),
        buffer_s=1.5,
        quality=None,
    )
    assert (
        rec.objects_visible,
        rec.objects_computed,
        rec.objects_reused,
        rec.objects_undrawn,
        rec.objects_culled,
    ) == (3, 1, 1, 1, 1)
    assert (
        rec.latency_ms == 30.0
        and rec.deadline_met
        and rec.motion_to_photon_ms == pytest.approx(32.9999)
    )
    assert dict(rec.objects_on) == {"cpu": 0, "gpu": 1} and dict(rec.planned_ms) == {
        "cpu": 0.0,
        "gpu": 0.5,
    }
    assert dict(rec.busy_ms) == {"cpu": 0.5, "gpu": 2.0, "npu": 0.0} and rec.psnr_db is None
    cols = FrameColumns(("cpu", "gpu"), ("cpu", "gpu", "npu"))
    assert cols.names == FRAME_COLUMNS
    assert cols.value(rec, "busy_gpu_ms") == 2.0 and cols.value(rec, "objects_gpu") == 1
    objs = object_records(1, 1, lay, view, plan.decision, drawn, r.distance_all, {})
    assert [o.state for o in objs] == ["gpu", "undrawn", "reuse", "culled"]
    assert (
        objs[0].est_ms == 0.5
        and objs[3].prio is None
        and objs[3].distance == pytest.approx(r.distance_all[3])
    )


def test_run_stats_count_frames_and_keep_frame_level_quality():
    lay, res, r, view, plan = _frame_fixture()
    from vegasim.playback.records import Quality

    rec = frame_record(
        k=1,
        v=1,
        gov=0,
        timing=FrameTiming(0, 1, 40_000_000, 40_000_000),
        period_ns=33_333_333,
        stall_ms=0.0,
        n_objects=4,
        view=view,
        plan=plan,
        drawn=res.draw(lay, r),
        switch=False,
        busy_ns={},
        placeable=("cpu",),
        processors=("cpu",),
        buffer_s=0.0,
        quality=None,
    )
    st = RunStats(policy="p", video_frames=5)
    st.add_frame(rec, Quality(30.0, 0.9, 2.0, 77, {0: 1.0}), 12.3456)
    st.add_frame(rec, None, 99.0)
    assert (st.frames_shown, st.deadlines_met, st.computed_sum, st.latencies_ms) == (
        2,
        0,
        2,
        [40.0, 40.0],
    )
    assert (
        len(st.quality_rows) == 1
        and st.quality_rows[0].object_mse == {}
        and st.tile_pairs_est_sum == 12.3456
    )


def test_reuse_errors_are_reuse_less_fresh_and_never_negative():
    e = ReuseErrors(np.array([3, 7]))
    assert e.error(1) is None
    e.learn({7: 0.4}, Decision({7: "reuse"}))
    assert e.error(1) == 0.4
    e.learn({7: 0.5, 3: 0.1}, Decision({7: "cpu"}))  # 3 was not decided: not learnt
    assert e.error(1) == 0.0 and e.error(0) is None


# ---------------------------------------------------------------- the task graph
def test_routing_of_the_vega_pipeline_under_each_configuration():
    npu = route(VEGA, get_config("cpu+gpu+npu"), hash_colour=True)
    assert [t.name for t in npu.roots] == ["sort", "hash"] and [
        t.name for t in npu.children["hash"]
    ] == ["mlp"]
    assert npu.processor(npu.children["hash"][0], "gpu") == "npu" and npu.offload
    assert (
        npu.serial_on == {"gov_switch": "cpu", "reconstruct": "cpu", "cull": "cpu"}
        and npu.raster_on == "gpu"
    )
    cpu = route(VEGA, get_config("cpu"), hash_colour=True)
    assert cpu.processor(cpu.children["hash"][0], "cpu") == "cpu" and not cpu.offload
    sh = route(VEGA, get_config("cpu+gpu+npu"), hash_colour=False)  # explicit SH: the sort alone
    assert [t.name for t in sh.tasks] == ["sort"] and sh.offload and sh.offloaded() == ()


def test_estimates_sum_the_tasks_on_each_processor():
    prof = load_profile("galaxy-s24")
    dev = build_device(Environment(), prof, get_config("cpu+gpu+npu"), seed=0)
    est = Estimates(dev, route(VEGA, dev.config, True), np.array([10_000, 20_000]))
    m = dev.model
    f = {"gaussians": 20_000.0}
    sort = m("sort", "gpu").predict_ms(**est.features["sort"][1])
    assert est.view_ms[1]["gpu"] == sort + m("hash", "gpu").predict_ms(**f)
    assert est.own_ms is not None and est.own_ms[1] == m("mlp", "npu").predict_ms(**f)
    cpu = Estimates(dev, route(VEGA, get_config("cpu"), True), np.array([10_000]))
    assert cpu.own_ms is None and cpu.view_ms[0]["cpu"] == pytest.approx(
        sum(m(t, "cpu").predict_ms(**cpu.features[t][0]) for t in ("sort", "hash", "mlp"))
    )


def test_a_pipeline_is_checked_when_built():
    with pytest.raises(ValueError, match="after 'hash'"):
        Pipeline(serial=(), objects=(ObjectTask("mlp", slot=0, after="hash"),))
    with pytest.raises(ValueError, match="share a queue slot"):
        Pipeline(serial=(), objects=(ObjectTask("a", slot=0), ObjectTask("b", slot=0)))
    with pytest.raises(ValueError, match=r"serial task\(s\) \['decode'\]"):
        Pipeline(serial=("decode",), objects=())
    with pytest.raises(
        ValueError, match=r"configuration 'cpu' says nothing of task\(s\) \['denoise'\]"
    ):
        route(
            Pipeline(serial=("cull",), objects=(ObjectTask("denoise", slot=0),)),
            get_config("cpu"),
            True,
        )


def test_frame_tasks_start_the_raster_when_the_last_task_ends():
    env = Environment()
    run = FrameTasks(3, 0, env, False, 0)
    fired = []
    run.raster_cb = lambda: fired.append(True)
    run.outstanding = 2
    a, b = (type("T", (), {"obj": 5, "end_ns": e, "start_ns": 0})() for e in (10, 20))
    run.finished(b)
    run.finished(a)
    assert fired == [True] and run.last_end[5] is b  # the later-ending of the object's tasks
    run.act_ns, run.est_ns = {"cpu": 30, "gpu": 5}, {"cpu": 20}
    assert run.observed() == {"cpu": 1.5, "gpu": None}


def test_record_processors_and_their_columns():
    assert record_processors(load_profile("galaxy-s24")) == (("cpu", "gpu"), ("cpu", "gpu", "npu"))
    with pytest.raises(UserError, match="'objects_visible' twice"):
        FrameColumns(("visible",), ("visible",))


# ---------------------------------------------------------------- other devices, no engine edit
def _profile(procs, hash_on, mlp_on):
    spec = {
        n: {"kind": k, "lanes": 1, "idle_w": 0.1, "active_w": 1.0, "jitter_sigma": 0.02}
        for n, k in procs
    }
    per_g = lambda a, b: {"a_ms": a, "gaussians": b}  # noqa: E731
    tasks = {
        "reconstruct": {"cpu": per_g(0.05, 1e-6)},
        "gov_switch": {"cpu": {"a_ms": 0.5}},
        "cull": {"cpu": {"a_ms": 0.1}},
        "raster": {"gpu": per_g(1.0, 2e-5)},
        "hash": {p: per_g(0.1, 1e-4) for p in hash_on},
        "sort": {p: per_g(0.05, 3e-5) for p in hash_on},
        "mlp": {p: per_g(0.1, 5e-5) for p in mlp_on},
    }
    return parse_profile({"name": "test", "processors": spec, "tasks": tasks}, "test")


@dataclass(frozen=True)
class OnDsp(PolicyBase):
    """Every visible object on the DSP."""

    name: ClassVar[str] = "on-dsp"

    def decide(self, view: View, state: dict) -> Decision:
        return Decision({o.id: "dsp" for o in view.objects})


def _play(tmp_path, profile, config, policy, n_frames=20):
    env = Environment()
    dev = build_device(env, profile, config, seed=1)
    sink = CsvSink(
        tmp_path / "frames.csv", tmp_path / "objects.csv", FrameColumns(*record_processors(profile))
    )
    trace = TraceWriter(tmp_path / "trace.json", process_name="t")
    stats = Engine(
        env,
        dev,
        synthetic_layout(n_objects=4, n_frames=n_frames, gaussians=8000),
        policy,
        Walk(),
        PlayerSettings(rtt_ms=0.0),
        BandwidthTrace.constant(1e4),
        seed=1,
        sink=sink,
        trace=trace,
    ).run()
    sink.close()
    trace.close()
    import pandas as pd

    return (
        stats,
        pd.read_csv(tmp_path / "frames.csv"),
        pd.read_csv(tmp_path / "objects.csv"),
        (tmp_path / "trace.json").read_text(),
    )


def test_csv_cells_of_a_row_are_those_of_one_cell_at_a_time():
    """CsvSink's inlined row conversion against the one-cell rule: None and non-finite floats
    empty, floats (numpy's too) rounded to 6 places, everything else as it is."""
    from vegasim.playback.outputs import _cell, _cells

    row = [None, 0.1234567, -2.5, float("nan"), float("inf"), -float("inf"), np.float64(1 / 3)]
    row += [True, False, 0, 7, "gpu", 1e-9, 123456789.123456789, -0.0]
    assert _cells(row) == [_cell(v) for v in row]
    assert _cells(row)[:5] == ["", "0.123457", "-2.5", "", ""]


def test_a_fourth_processor_plays_and_gets_its_columns(tmp_path):
    prof = _profile(
        (("cpu", "cpu"), ("gpu", "gpu"), ("npu", "npu"), ("dsp", "dsp")),
        ("cpu", "gpu", "dsp"),
        ("cpu", "gpu", "npu", "dsp"),
    )
    cfg = processor_config(
        "cpu+gpu+dsp+npu", "hash and sort anywhere, MLP on the NPU", ("cpu", "gpu", "dsp"), ("npu",)
    )
    stats, fr, ob, trace = _play(tmp_path, prof, cfg, OnDsp())
    for c in ("objects_dsp", "budget_dsp_ms", "planned_dsp_ms", "busy_dsp_ms", "busy_npu_ms"):
        assert c in fr.columns, c
    assert stats.frames_shown == len(fr) > 10 and stats.computed_sum > 0
    assert (fr.objects_dsp == fr.objects_computed).all() and (fr.objects_cpu == 0).all()
    computing = fr[fr.objects_computed > 0]
    assert (computing.busy_dsp_ms > 0).all() and (
        computing.busy_npu_ms > 0
    ).all()  # hash+sort there, MLP here
    assert (fr.budget_dsp_ms == fr.budget_cpu_ms).all() and set(ob.state) <= {
        "dsp",
        "reuse",
        "undrawn",
        "culled",
    }
    assert '"name":"dsp"' in trace and '"hash->mlp"' in trace


def test_a_device_without_an_npu_plays_without_its_columns(tmp_path):
    prof = _profile((("cpu", "cpu"), ("gpu", "gpu")), ("cpu", "gpu"), ("cpu", "gpu"))
    stats, fr, ob, _ = _play(tmp_path, prof, get_config("cpu+gpu"), get_policy("vega"))
    assert not any("npu" in c for c in fr.columns) and "busy_gpu_ms" in fr.columns
    assert stats.frames_shown == len(fr) > 10 and (fr.objects_computed > 0).any()
    with pytest.raises(UserError, match="no latency model for task 'mlp' on 'npu'"):
        build_device(Environment(), prof, get_config("cpu+gpu+npu"), seed=0)


# ---------------------------------------------------------------- golden digests
GOLDEN_PROFILE = {
    "name": "golden",
    "processors": {
        n: {"kind": n, "lanes": lanes, "idle_w": 0.2, "active_w": 3.0, "jitter_sigma": s}
        for n, lanes, s in (("cpu", 2, 0.08), ("gpu", 1, 0.05), ("npu", 1, 0.04))
    },
    "tasks": {
        "reconstruct": {"cpu": {"a_ms": 0.02, "gaussians": 2e-6}},
        "gov_switch": {"cpu": {"a_ms": 0.4}},
        "cull": {"cpu": {"a_ms": 0.05, "objects": 0.002}},
        "hash": {
            "cpu": {"a_ms": 0.05, "gaussians": 3e-4},
            "gpu": {"a_ms": 0.1, "gaussians": 1.2e-4},
        },
        "mlp": {
            "cpu": {"a_ms": 0.1, "gaussians": 4e-4},
            "gpu": {"a_ms": 0.1, "gaussians": 1e-4},
            "npu": {"a_ms": 0.15, "gaussians": 5e-5},
        },
        "sort": {
            "cpu": {"a_ms": 0.05, "gaussians_log2": 2e-6},
            "gpu": {"a_ms": 0.05, "gaussians": 4e-5},
        },
        "raster": {"gpu": {"a_ms": 0.8, "gaussians": 1e-5, "tile_pairs": 1e-5, "pixels": 1e-6}},
    },
}
GOLDEN = {  # sha256 prefixes, taken with the engine before it was split into steps
    ("cpu+gpu+npu", "vega", 0.0): {
        "frames.csv": "597f67bba81768d8",
        "objects.csv": "b074d92695b274aa",
        "trace.json": "71ddd08f8e93698d",
    },
    ("cpu", "random", 60.0): {
        "frames.csv": "27bfa3905ea56a2d",
        "objects.csv": "c485063271f299d0",
        "trace.json": "4e85278ce40139f4",
    },
}


@pytest.mark.parametrize("case", list(GOLDEN))
def test_golden_timeline(tmp_path, case):
    config, policy, vsync = case
    env = Environment()
    dev = build_device(
        env, parse_profile(GOLDEN_PROFILE, "golden"), get_config(config), seed=7, jitter=True
    )
    lay = synthetic_layout(
        n_objects=8, n_frames=40, gaussians=[20000 + 2500 * i for i in range(8)], gov_length=20
    )
    sink = CsvSink(tmp_path / "frames.csv", tmp_path / "objects.csv")
    trace = TraceWriter(tmp_path / "trace.json", process_name="golden")
    Engine(
        env,
        dev,
        lay,
        get_policy(policy),
        Walk(),
        PlayerSettings(rtt_ms=5.0, vsync_hz=vsync),
        BandwidthTrace.constant(500.0),
        seed=7,
        sink=sink,
        trace=trace,
    ).run()
    sink.close()
    trace.close()
    got = {
        f: hashlib.sha256((tmp_path / f).read_bytes()).hexdigest()[:16]
        for f in ("frames.csv", "objects.csv", "trace.json")
    }
    assert got == GOLDEN[case]


def test_null_trace_runs_write_the_same_rows(tmp_path):
    """Tracing off (NullTrace) changes no row."""
    rows = []
    for trace in (NullTrace(), TraceWriter(tmp_path / "t.json", process_name="x")):
        env = Environment()
        dev = build_device(
            env, parse_profile(GOLDEN_PROFILE, "golden"), get_config("cpu+gpu+npu"), seed=3
        )
        d = tmp_path / type(trace).__name__
        d.mkdir()
        sink = CsvSink(d / "frames.csv", d / "objects.csv")
        Engine(
            env,
            dev,
            synthetic_layout(n_objects=5, n_frames=20),
            get_policy("vega"),
            Walk(),
            PlayerSettings(),
            BandwidthTrace.constant(500.0),
            seed=3,
            sink=sink,
            trace=trace,
        ).run()
        sink.close()
        trace.close()
        rows.append(((d / "frames.csv").read_bytes(), (d / "objects.csv").read_bytes()))
    assert rows[0] == rows[1]


def test_the_engine_reads_no_processor_name(tmp_path):
    """The engine's modules name no processor: every placement comes from the configuration."""
    import vegasim.playback.engine as engine

    src = Path(engine.__file__).parent
    for mod in ("engine.py", "steps.py", "dispatch.py", "stats.py", "lanes.py"):
        text = (src / mod).read_text()
        for name in ('"cpu"', '"gpu"', '"npu"'):
            assert name not in text, (mod, name)
