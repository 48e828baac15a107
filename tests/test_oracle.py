"""``oracle``, the instrument: its measurements, its budgets, its timeline, its headroom share.

The probe's answer for an object must be the MSE difference of the two images the player
would show (everything reused, and that object computed), measured here through the quality
hooks themselves; the oracle keeps the budgets and the contract of every policy; its
measurements leave the simulated timeline (and the images) as a policy making the same
choices would have them; a timeline-only run with it is one clear error; the report's
headroom share is the paired ratio of means computed by hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest
from test_run import TINY, _sets, tiny_stream  # noqa: F401 (the module's stream fixture)

from vegasim.policies import (
    REUSE,
    Decision,
    PolicyBase,
    PolicyError,
    TableProbe,
    build_view,
    check_policy,
    describe_policy,
    get_policy,
    list_policies,
    object_view,
)
from vegasim.policies.base import spent_ms
from vegasim.policies.oracle import OraclePolicy
from vegasim.run import run_scenario
from vegasim.scenario import load_scenario

# Budgets that bind on the tiny stream: one CPU, a 240 FPS target.
BUSY = {**TINY, "device.config": "cpu", "player.target_fps": 240.0}


# -- the measurement ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def player_quality(tiny_stream):  # noqa: F811 (the fixture imported above)
    """The player's quality hooks on the tiny stream, with every object computed at frame 0."""
    from vegasim.playback.content import layout_from_reader
    from vegasim.playback.groundtruth import GroundTruth
    from vegasim.playback.quality import FrameQuality
    from vegasim.player import Cameras, viewpoint_of
    from vegasim.scene import build_scene

    sc = load_scenario("quickstart", TINY)
    scene = build_scene(sc)
    layout = layout_from_reader(tiny_stream)
    cams = Cameras(viewpoint_of(sc, scene), sc.render.width, sc.render.height, sc.render.fov_deg)

    def fresh() -> FrameQuality:
        fq = FrameQuality(
            tiny_stream,
            layout,
            GroundTruth(scene, sc.render.background, use_cache=False),
            mlp="int8",
            reuse=sc.player.reuse,
            order=sc.player.order,
            background=sc.render.background,
            fresh_every=0,
            threads=1,
        )
        fq.compute(0, 0, cams.camera_at(0.0), [int(i) for i in layout.object_ids])
        return fq

    return fresh, cams, [int(i) for i in layout.object_ids]


def _mse_of(q) -> float:
    return 10.0 ** (-q.psnr_db / 10.0)


def test_error_removed_is_the_mse_difference_of_the_two_shown_images(player_quality):
    make, cams, ids = player_quality
    fq = make()
    cam = cams.camera_at(1 / 30)  # frame 1: the viewer has moved, objects have moved
    probe = fq.probe(1, 1, cam, ids, 1)
    got = probe.error_removed(ids)
    n = probe.renders
    assert 1 < n <= 1 + len(ids)  # the all-reused image once, then one per changed object
    assert probe.error_removed(ids) == got and probe.renders == n  # kept: nothing rendered

    # By hand, through the hooks the player shows frames with: all reused, then each computed.
    held = dict(fq.results)
    fq.prepared.clear()  # decode afresh: nothing taken from the probe
    base = _mse_of(fq.show(1, 1, cam, ids, ids, [], 1))
    for o in ids:
        fq.results = dict(held)
        fq.compute(1, 1, cam, [o])
        one = _mse_of(fq.show(1, 1, cam, ids, ids, [o], 1))
        assert got[o] == pytest.approx(base - one, rel=1e-6, abs=1e-10), o
    assert any(v > 0 for v in got.values()) and len(set(got.values())) > 1


def test_tile_masked_answers_are_the_whole_images_mse_difference(player_quality):
    """The probe blends only the tiles an object reaches; its answers are the MSE difference
    of the two whole images to float64 rounding."""
    from vegasim.render.metrics import mse

    make, cams, ids = player_quality
    fq = make()
    cam = cams.camera_at(2 / 30)
    probe = fq.probe(2, 2, cam, ids, 2)
    got = probe.error_removed(ids)
    gt = probe._gt()
    exact = fq.order == "exact"

    def whole(override):
        parts = [probe._part(o, override.get(o, fq.results.get(o))) for o in ids]
        return mse(fq._raster(parts, cam, exact=exact)[0], gt)

    base = whole({})
    for o in ids:
        want = base - whole({o: fq.prepared[2][o]})
        assert got[o] == pytest.approx(want, rel=1e-9, abs=1e-15), o
    assert any(v != 0 for v in got.values())


def test_tile_squared_errors_are_the_whole_images_per_tile():
    """The probe's numba pass over some tiles against numpy over the whole image (clip, square,
    sum per 16x16 block): equal to 1e-12 in the tiles asked for, 0 elsewhere; on a size that
    is not a multiple of 16, with values outside [0, 1] in both images."""
    from vegasim.playback.probe import _tile_sse

    rng = np.random.default_rng(3)
    h, w = 37, 50
    image = rng.uniform(-0.2, 1.2, (h, w, 3)).astype(np.float32)
    truth = rng.uniform(-0.1, 1.1, (h, w, 3)).astype(np.float32)
    d = np.clip(image, 0, 1).astype(np.float64) - np.clip(truth, 0, 1)
    pad = np.zeros((48, 64))
    pad[:h, :w] = (d * d).sum(axis=2)
    want = pad.reshape(3, 16, 4, 16).sum(axis=(1, 3))
    np.testing.assert_allclose(_tile_sse(image, truth, None), want, rtol=1e-12, atol=0)
    tiles = rng.random((3, 4)) < 0.5
    got = _tile_sse(image, truth, tiles)
    np.testing.assert_allclose(got[tiles], want[tiles], rtol=1e-12, atol=0)
    assert (got[~tiles] == 0).all()


def test_an_unchanged_object_removes_nothing_and_costs_no_render(player_quality, tiny_stream):  # noqa: F811
    """From the same viewpoint, an object whose fresh results are its held ones (any object
    at the same video frame; a static one later in its GOV) removes exactly 0, unrendered."""
    from vegasim.playback.content import layout_from_reader

    make, cams, ids = player_quality
    fq = make()
    cam = cams.camera_at(0.0)
    probe = fq.probe(1, 0, cam, ids, 0)  # video frame 0 again
    assert probe.error_removed(ids) == {o: 0.0 for o in ids} and probe.renders == 0
    stored = layout_from_reader(tiny_stream).stored[1]  # what frame 1 stores: the movers
    static = [o for o, s in zip(ids, stored, strict=True) if not s]
    moving = [o for o in ids if o not in static]
    assert static and moving
    probe = fq.probe(2, 1, cam, ids, 1)
    got = probe.error_removed(ids)
    assert all(got[o] == 0.0 for o in static)
    assert probe.renders <= 1 + len(moving)


def test_the_probe_decodes_once_for_compute(player_quality):
    make, cams, ids = player_quality
    fq = make()
    cam = cams.camera_at(1 / 30)
    fq.probe(1, 1, cam, ids, 1).error_removed(ids[:2])
    n = fq.decoded_objects
    fq.compute(1, 1, cam, ids[:2])
    assert fq.decoded_objects == n and fq.prepared == {}  # taken, not decoded again
    fq.compute(2, 1, cam, ids[2:3])
    assert fq.decoded_objects == n + 1


# -- the policy -----------------------------------------------------------------------------
def test_registered_and_named_for_what_it_is():
    assert "oracle" in list_policies()
    note = describe_policy("oracle")
    assert "instrument" in note and "not a proven optimum" in note
    check_policy(get_policy("oracle"), budgeted=True)


def test_fresh_first_then_error_removed_per_ms_into_the_budgets():
    objs = [
        object_view(0, est_ms={"cpu": 2.0, "gpu": 1.0}, fresh=True, prio=0.1),
        object_view(1, est_ms={"cpu": 4.0, "gpu": 2.0}),
        object_view(2, est_ms={"cpu": 1.0, "gpu": 1.0}),
        object_view(3, est_ms={"cpu": 1.0, "gpu": 0.5}),
        object_view(4, est_ms={"cpu": 50.0, "gpu": 50.0}),
    ]
    probe = TableProbe({1: 4e-4, 2: 1e-4, 3: -1e-4, 4: 1.0})
    view = build_view(objs, {"cpu": 3.0, "gpu": 2.5}, probe=probe)
    d = OraclePolicy().decide(view, {})
    # 0 (fresh) takes the CPU (tighter fit); then 1 (2e-4 per ms) the GPU, 2 (1e-4 per ms) the
    # CPU's last ms; 3 would make the image worse; 4 fits nowhere, so it was not measured.
    assert dict(d) == {0: "cpu", 1: "gpu", 2: "cpu", 3: REUSE, 4: REUSE}
    assert d.order == (0, 1, 2)
    assert probe.asked == [1, 2, 3]


def test_keeps_every_budget_and_needs_its_measurements():
    rng = np.random.default_rng(3)
    for f in range(40):
        n = int(rng.integers(0, 12))
        objs = [
            object_view(
                i,
                est_ms={"cpu": float(rng.uniform(0.1, 6)), "gpu": float(rng.uniform(0.1, 4))},
                fresh=bool(rng.random() < 0.2),
            )
            for i in range(n)
        ]
        budgets = {"cpu": float(rng.uniform(0, 10)), "gpu": float(rng.uniform(0, 8))}
        probe = TableProbe({o.id: float(rng.normal(1e-4, 1e-4)) for o in objs})
        view = build_view(objs, budgets, frame=f, probe=probe)
        d = OraclePolicy().decide(view, {})
        spent = spent_ms(d, view)
        assert all(spent[p] <= budgets[p] + 1e-9 for p in budgets)
        assert all(probe.removed[o.id] > 0 for o in objs if d[o.id] != REUSE and not o.fresh)
    with pytest.raises(PolicyError, match="policy 'oracle', frame 5.*rendering run"):
        OraclePolicy().decide(build_view(objs, budgets), {})


# -- on the timeline ------------------------------------------------------------------------
@dataclass(frozen=True)
class Recorder(OraclePolicy):
    """The oracle, writing down what it decided."""

    log: list = field(default_factory=list, compare=False)

    def decide(self, view, state):
        d = super().decide(view, state)
        self.log.append((view.frame, dict(d), d.order))
        return d


@dataclass(frozen=True)
class Replay(PolicyBase):
    """Makes the decisions it is given, frame by frame, measuring nothing."""

    name: ClassVar[str] = "replay"
    decisions: dict = field(default_factory=dict, compare=False)

    def decide(self, view, state):
        assign, order = self.decisions[view.frame]
        return Decision(assign, order=order)


@pytest.fixture(scope="module")
def oracle_run(tiny_stream, tmp_path_factory):  # noqa: F811
    rec = Recorder()
    out = tmp_path_factory.mktemp("oracle") / "o"
    r = run_scenario("quickstart", overrides=BUSY, out=out, policy=rec)
    return r, rec.log


def test_measurements_leave_the_timeline_and_the_images_unchanged(oracle_run, tmp_path):
    r, log = oracle_run
    assert r.summary["policy"] == "oracle" and r.summary["wall"]["wall_quality_probe_renders"] > 0
    decisions = {k: (a, o) for k, a, o in log}
    reused = [a for a, _ in decisions.values() if REUSE in a.values()]
    assert reused, "the budgets should bind: some object reused"
    rep = run_scenario("quickstart", overrides=BUSY, out=tmp_path / "rep", policy=Replay(decisions))
    # The same choices without measuring: every frame time, and every image, the same.
    cols = [c for c in r.frames.columns]
    assert r.frames[cols].equals(rep.frames[cols])
    for key in ("fps", "psnr_mean", "prio_sum_mean", "objects_computed_mean"):
        assert r.summary[key] == rep.summary[key], key
    timeline = run_scenario(
        "quickstart", overrides=BUSY, out=tmp_path / "t", policy=Replay(decisions), render=False
    )
    times = ["start_ns", "decide_ns", "end_ns", "display_ns", "objects_computed"]
    assert r.frames[times].equals(timeline.frames[times])
    # and the budgets held on every frame
    for p in ("cpu",):
        assert (r.frames[f"planned_{p}_ms"] <= r.frames[f"budget_{p}_ms"] + 1e-9).all()


def test_deterministic(oracle_run, tmp_path):
    r, _ = oracle_run
    again = run_scenario("quickstart", overrides={**BUSY, "player.policy": "oracle"}, out=tmp_path)
    for f in ("frames.csv", "objects.csv", "trace.json"):
        assert (r.run_dir / f).read_bytes() == (again.run_dir / f).read_bytes(), f
    strip = lambda s: {k: v for k, v in s.items() if k != "wall"}  # noqa: E731
    assert strip(r.summary) == strip(again.summary)


def test_timeline_only_is_one_clear_error(tiny_stream, cli, tmp_path):  # noqa: F811
    with pytest.raises(PolicyError, match="'oracle' measures the rendered images"):
        run_scenario(
            "quickstart",
            overrides={**TINY, "player.policy": "oracle"},
            out=tmp_path / "a",
            render=False,
        )
    out = tmp_path / "b"
    code, _, err = cli(
        "run", "quickstart", "--policy", "oracle", "--no-render", "--out", out, *_sets(TINY)
    )
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert "needs a rendering run" in err and "player.policy" in err
    assert not out.exists()


# -- the report -----------------------------------------------------------------------------
def _group(policy: str, psnr_by_seed: dict[int, float], prio: float = 3.0):
    from vegasim.report.runs import Group

    runs = [
        SimpleNamespace(summary={"seed": s, "psnr_mean": v, "prio_sum_mean": prio})
        for s, v in psnr_by_seed.items()
    ]
    return Group(policy, "galaxy-s24", "cpu", runs)  # type: ignore[arg-type]


def test_headroom_share_by_hand():
    from vegasim.report.tables import headroom_share, objective

    rnd = _group("random", {0: 30.0, 1: 31.0, 2: 29.5})
    ora = _group("oracle", {2: 31.0, 0: 32.0, 1: 33.5})  # another order: paired by seed
    veg = _group("vega", {1: 31.5, 0: 31.0, 2: 30.5}, prio=4.25)
    a = np.array([1.0, 0.5, 1.0])  # vega − random, seeds 0, 1, 2
    b = np.array([2.0, 2.5, 1.5])  # oracle − random
    q = a.mean() / b.mean()
    d = a - q * b
    half = 4.302652729911275 * d.std(ddof=1) / math.sqrt(3) / b.mean()  # t(0.975, 2)
    e = headroom_share(veg, rnd, ora)
    assert e.n == 3 and e.mean == pytest.approx(q) and e.half == pytest.approx(half)
    assert headroom_share(rnd, rnd, ora).mean == 0.0
    assert headroom_share(ora, rnd, ora).mean == pytest.approx(1.0)
    assert headroom_share(veg, rnd, rnd).mean is None  # no headroom at all

    t = objective([rnd, ora, veg])
    assert t.header[-1] == "share of headroom"
    row = {r[0]: r for r in t.rows}
    assert row["vega"][3] == "4.25 ± 0.00" and row["vega"][4] == f"{q:.2f} ± {half:.2f}"
    assert row["random"][4].startswith("0 ") and row["oracle"][4].startswith("1 ")
    # Without an oracle (or without random) there is no share to show.
    assert "share of headroom" not in objective([rnd, veg]).header
    assert "share of headroom" not in objective([ora, veg]).header
