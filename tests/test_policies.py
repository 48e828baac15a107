"""Policies: the shipped contract checks (check_policy) on every registered policy, the
scheduler's invariants as hypothesis properties, the registry (names, classes, instances) and
its errors, the greedy's keys, and a policy's own lane order honoured by the engine."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim.errors import UserError
from vegasim.policies import (
    REUSE,
    Decision,
    ObjectView,
    PolicyBase,
    PolicyError,
    View,
    build_view,
    check_policy,
    get_policy,
    list_policies,
    object_view,
    validate_decision,
)
from vegasim.policies.base import fresh_first, greedy_assign, spent_ms


def make_view(objs, budgets, procs=("cpu", "gpu"), npu=True, frame=5, ratios=None):
    return View(
        frame,
        frame,
        tuple(objs),
        MappingProxyType(dict(budgets)),
        tuple(procs),
        npu,
        0.05,
        33.3,
        5.0,
        0.1,
        MappingProxyType(ratios or {p: None for p in (*procs, "npu")}),
    )


def test_build_view_is_what_the_tests_build():
    objs = [obj(1, 1.2, {"cpu": 2.0, "gpu": 1.0})]
    assert build_view(objs, {"cpu": 9.0, "gpu": 8.0}, period_ms=33.3) == make_view(
        objs, {"cpu": 9.0, "gpu": 8.0}
    )
    o = object_view(3, est_ms={"cpu": 1.0}, dyn=0.2, prox=0.7, age=4)
    assert o.prio == pytest.approx(0.2 + 0.7 + 0.05 * 4) and not o.fresh
    assert object_view(3, est_ms={"cpu": 1.0}, fresh=True).age == 0


def obj(i, prio, est, fresh=False, mlp=0.5, dyn=0.5, prox=0.5, age=1, n=1000):
    return ObjectView(
        i,
        dyn,
        prox,
        0 if fresh else age,
        fresh,
        n,
        2.0,
        prio,
        MappingProxyType(dict(est)),
        mlp,
        None,
    )


@st.composite
def views(draw, max_objects=25):
    two = draw(st.booleans())
    procs = ("cpu", "gpu") if two else ("cpu",)
    n = draw(st.integers(0, max_objects))
    objs = []
    for i in range(n):
        dyn, prox, age = draw(st.floats(0, 1)), draw(st.floats(0, 1)), draw(st.integers(0, 40))
        est = {p: draw(st.floats(0.05, 12.0)) for p in procs}
        objs.append(
            obj(
                i * 3 + 1,
                dyn + prox + 0.05 * age,
                est,
                fresh=draw(st.booleans()) and draw(st.booleans()),
                mlp=draw(st.floats(0, 2)),
                dyn=dyn,
                prox=prox,
                age=age,
            )
        )
    budgets = {p: draw(st.floats(0.0, 40.0)) for p in procs}
    return make_view(objs, budgets, procs, npu=draw(st.booleans()))


POLICIES = list_policies()
BUDGETED = ["vega", "random", "optimal", "dyn-only", "prox-only"]


@pytest.mark.parametrize("name", POLICIES)
def test_contract(name):
    """The shipped checks: every visible object decided with allowed processors, fresh objects
    first, empty views, same seed same decisions, budgets kept where promised."""
    check_policy(get_policy(name), budgeted=name in BUDGETED)


def test_check_policy_catches_each_broken_rule():
    @dataclass(frozen=True)
    class Forgetful(PolicyBase):  # decides only the first object
        name: ClassVar[str] = "forgetful"

        def decide(self, view, state):
            return Decision({o.id: "cpu" for o in view.objects[:1]})

    @dataclass(frozen=True)
    class Greedy(PolicyBase):  # computes everything, whatever the budget
        name: ClassVar[str] = "greedy-all"

        def decide(self, view, state):
            return Decision({o.id: view.processors[0] for o in view.objects})

    @dataclass(frozen=True)
    class Stale(PolicyBase):  # never computes a fresh object
        name: ClassVar[str] = "stale"

        def decide(self, view, state):
            return Decision({o.id: REUSE for o in view.objects})

    class Unseeded(PolicyBase):  # random without the run's seed
        name: ClassVar[str] = "unseeded"

        def decide(self, view, state):
            import random

            return Decision(
                {
                    o.id: random.choice([REUSE, "cpu"]) if not o.fresh else "cpu"
                    for o in view.objects
                }
            )

    with pytest.raises(PolicyError, match="policy 'forgetful'.*no decision"):
        check_policy(Forgetful())
    with pytest.raises(PolicyError, match="over its .* budget"):
        check_policy(Greedy(), budgeted=True)
    check_policy(Greedy())  # a policy that sets no budget promise passes without it
    with pytest.raises(PolicyError, match="reused a fresh object"):
        check_policy(Stale())
    with pytest.raises(PolicyError, match="decided differently"):
        check_policy(Unseeded())


@settings(max_examples=200, deadline=None)
@given(views(), st.sampled_from(BUDGETED))
def test_never_over_budget(view, name):
    pol = get_policy(name)
    d = pol.decide(view, pol.initialize_state(1))
    spent = spent_ms(d, view)
    for p in view.processors:
        assert spent[p] <= view.budgets_ms[p] + 1e-9


@settings(max_examples=200, deadline=None)
@given(views())
def test_every_visible_object_is_computed_or_reused(view):
    import dataclasses

    from vegasim.policies import TableProbe, needs_probe

    for name in POLICIES:
        pol = get_policy(name)
        v = view  # an instrument measures the images: a table stands in for them here
        if needs_probe(pol):
            v = dataclasses.replace(view, probe=TableProbe({o.id: o.prio for o in view.objects}))
        d = validate_decision(pol.decide(v, pol.initialize_state(2)), v, name)
        assert sorted(d) == sorted(o.id for o in view.objects)


@settings(max_examples=200, deadline=None)
@given(views())
def test_vega_keeps_priority_order(view):
    """An object is reused only if, when its turn came in priority order (fresh first), it
    fitted on no processor's remaining budget."""
    d = get_policy("vega").decide(view, {})
    remaining = dict(view.budgets_ms)
    for o in fresh_first(view.objects, key=lambda o: o.prio):
        p = d[o.id]
        if p == REUSE:
            assert all(o.est_ms[q] > remaining[q] for q in view.processors)
        else:
            assert o.est_ms[p] <= remaining[p]
            remaining[p] -= o.est_ms[p]


def _score(d, view, lexicographic):
    m = 1.0 + sum(o.prio for o in view.objects) if lexicographic else 0.0
    return sum(o.prio + (m if o.fresh else 0.0) for o in view.objects if d[o.id] != REUSE)


@settings(max_examples=150, deadline=None)
@given(views(max_objects=14))
def test_optimal_is_at_least_vega(view):
    opt = get_policy("optimal").decide(view, {})
    veg = get_policy("vega").decide(view, {})
    assert _score(opt, view, True) >= _score(veg, view, True) - 1e-9
    if not any(o.fresh for o in view.objects):
        assert _score(opt, view, False) >= _score(veg, view, False) - 1e-9


def test_optimal_beats_greedy_where_greedy_is_myopic():
    # One processor, budget 10: the greedy takes the top object (prio 3, 9 ms) and has no
    # room left; the optimum takes the two others (prio 2 + 2, 5 ms each).
    objs = [obj(1, 3.0, {"cpu": 9.0}), obj(2, 2.0, {"cpu": 5.0}), obj(3, 2.0, {"cpu": 5.0})]
    view = make_view(objs, {"cpu": 10.0}, ("cpu",))
    assert get_policy("vega").decide(view, {}).computed() == {1: "cpu"}
    assert get_policy("optimal").decide(view, {}).computed() == {2: "cpu", 3: "cpu"}


def test_greedy_ratio_rule_picks_the_tighter_fit():
    # Both fit: cpu ratio 10/4 = 2.5, gpu ratio 10/2 = 5: the cpu (smaller ratio) is chosen.
    o = obj(1, 1.0, {"cpu": 4.0, "gpu": 2.0})
    assert greedy_assign([o], {"cpu": 10.0, "gpu": 10.0}, ("cpu", "gpu")) == {1: "cpu"}
    assert greedy_assign([o], {"cpu": 3.0, "gpu": 10.0}, ("cpu", "gpu")) == {1: "gpu"}
    assert greedy_assign([o], {"cpu": 3.0, "gpu": 1.0}, ("cpu", "gpu")) == {1: REUSE}


def test_all_uses_the_base_placement_where_allowed():
    objs = [obj(i, 1.0, {"cpu": 50.0, "gpu": 50.0}) for i in range(3)]
    assert set(get_policy("all").decide(make_view(objs, {"cpu": 1, "gpu": 1}), {}).values()) == {
        "gpu"
    }
    one = make_view([obj(i, 1.0, {"cpu": 50.0}) for i in range(3)], {"cpu": 1}, ("cpu",))
    assert set(get_policy("all").decide(one, {}).values()) == {"cpu"}


def test_random_differs_from_vega_but_is_seeded():
    objs = [obj(i, 10 - i, {"cpu": 1.0, "gpu": 1.0}) for i in range(10)]
    view = make_view(objs, {"cpu": 2.0, "gpu": 2.0})
    pol = get_policy("random")
    picks = {tuple(sorted(pol.decide(view, pol.initialize_state(s)).computed())) for s in range(6)}
    assert len(picks) > 1
    assert get_policy("vega").decide(view, {}).computed().keys() == {0, 1, 2, 3}


def test_critical_uses_observed_ratios_and_the_npu_tail():
    pol = get_policy("critical", {"warmup": 2, "quantile": 1.0, "floor_margin": 0.0})
    st_ = pol.initialize_state(0)
    objs = [obj(i, 30 - i, {"cpu": 2.0, "gpu": 2.0}, mlp=1.0) for i in range(20)]
    # Observed ratio 2 everywhere: the fixed 5 ms (cull, raster) costs 10 ms, leaving 23.3 ms;
    # an object costs 4 ms and its MLP 2 ms, which may be the frame's tail: used + 4 + 2 <= 23.3
    # admits 5 objects per processor; 10 MLPs (20 ms) fit the NPU. vega, blind to both,
    # computes all 20 on its 25 ms budgets.
    for f in range(3):
        view = make_view(
            objs, {"cpu": 25.0, "gpu": 25.0}, frame=f, ratios={"cpu": 2.0, "gpu": 2.0, "npu": 2.0}
        )
        d = pol.decide(view, st_)
    computed = d.computed()
    assert sorted(computed) == list(range(10))  # the 10 highest priorities
    assert sorted(computed.values()).count("cpu") == 5
    assert len(get_policy("vega").decide(view, {}).computed()) == 20
    # Before enough history it is vega with the scenario's margin.
    fresh_state = pol.initialize_state(0)
    assert dict(pol.decide(view, fresh_state)) == dict(get_policy("vega").decide(view, {}))


def test_validate_decision_names_the_policy():
    view = make_view([obj(1, 1.0, {"cpu": 1.0})], {"cpu": 5.0}, ("cpu",))
    with pytest.raises(PolicyError, match="policy 'x'.*not visible"):
        validate_decision(Decision({1: "cpu", 9: "cpu"}), view, "x")
    with pytest.raises(PolicyError, match="no decision"):
        validate_decision(Decision({}), view, "x")
    with pytest.raises(PolicyError, match="'gpu' is not allowed"):
        validate_decision(Decision({1: "gpu"}), view, "x")
    with pytest.raises(PolicyError, match="not a Decision"):
        validate_decision(None, view, "x")


def test_registry_errors_list_valid_names():
    with pytest.raises(UserError, match="unknown policy 'nope'; valid names: vega, random, all"):
        get_policy("nope")
    with pytest.raises(UserError, match="no knob.*resolution"):
        get_policy("optimal", {"resolutoin": 10})
    with pytest.raises(UserError, match="quantile"):
        get_policy("critical", {"quantile": 3.0})


def test_decision_is_frozen():
    d = Decision({1: "cpu"})
    with pytest.raises(AttributeError):
        d.x = 1
    with pytest.raises(TypeError):
        d[1] = "gpu"  # type: ignore[index]


def test_critical_error_weight_ranks_by_measured_reuse_error():
    # Two objects, room for one: Eq. 8 prefers 1 (prio 2 vs 1.5); its measured reuse error is
    # tiny (a static background), object 2's is large: with error_weight the order flips.
    def o(i, prio, err):
        return ObjectView(
            i, 0.5, 0.5, 1, False, 1000, 2.0, prio, MappingProxyType({"cpu": 4.0}), None, err
        )

    view = make_view([o(1, 2.0, 1e-5), o(2, 1.5, 4e-3)], {"cpu": 5.0}, ("cpu",), npu=False)
    plain = get_policy("critical")
    assert plain.decide(view, plain.initialize_state(0)).computed() == {1: "cpu"}
    err = get_policy("critical", {"error_weight": 2.0})
    assert err.decide(view, err.initialize_state(0)).computed() == {2: "cpu"}
    # Never measured counts as the worst known error.
    view2 = make_view([o(1, 2.0, None), o(2, 1.5, 4e-3)], {"cpu": 5.0}, ("cpu",), npu=False)
    assert err.decide(view2, err.initialize_state(0)).computed() == {1: "cpu"}


def test_describe_policy_is_the_class_docstrings_first_line():
    from vegasim.policies import describe_policy

    assert describe_policy("random").startswith("The paper's baseline")
    assert all(describe_policy(n) for n in list_policies())
    with pytest.raises(UserError, match="unknown policy 'nope'"):
        describe_policy("nope")


def test_the_greedy_keys_are_vega_and_its_ablations():
    from vegasim.policies.greedy import GreedyPolicy

    # dyn, prox, age chosen so that each key ranks a different object first; room for one.
    objs = [
        object_view(1, est_ms={"cpu": 4.0}, dyn=0.9, prox=0.0, age=1),
        object_view(2, est_ms={"cpu": 4.0}, dyn=0.0, prox=0.95, age=1),
        object_view(3, est_ms={"cpu": 4.0}, dyn=0.6, prox=0.6, age=1),
    ]
    view = build_view(objs, {"cpu": 5.0})
    picks = {
        n: set(get_policy(n).decide(view, {}).computed()) for n in ("vega", "dyn-only", "prox-only")
    }
    assert picks == {"vega": {3}, "dyn-only": {1}, "prox-only": {2}}
    assert set(GreedyPolicy(key="dyn").decide(view, {}).computed()) == {1}
    assert get_policy("vega", {"key": "prox"}).decide(view, {}).computed() == {2: "cpu"}
    with pytest.raises(UserError, match="key must be one of prio, dyn, prox"):
        get_policy("vega", {"key": "size"})


def test_the_registry_takes_classes_and_instances():
    from vegasim.policies.greedy import GreedyPolicy

    assert get_policy(GreedyPolicy, {"key": "dyn"}) == GreedyPolicy(key="dyn")
    inst = GreedyPolicy(key="prox")
    assert get_policy(inst) is inst
    with pytest.raises(UserError, match="is an instance: set its knobs when you build it"):
        get_policy(inst, {"key": "dyn"})
    with pytest.raises(UserError, match="has no knob"):
        get_policy(GreedyPolicy, {"wieght": 1})
    with pytest.raises(UserError, match="has no decide"):
        get_policy(object())


def test_decision_order_must_list_the_computed_objects():
    view = build_view([object_view(i, est_ms={"cpu": 1.0}) for i in (1, 2, 3)], {"cpu": 10.0})
    ok = Decision({1: "cpu", 2: REUSE, 3: "cpu"}, order=[3, 1])
    assert validate_decision(ok, view, "x").order == (3, 1)
    for bad in ([3], [3, 1, 2], [1, 1, 3]):
        with pytest.raises(
            PolicyError, match="Decision.order must list every computed object once"
        ):
            validate_decision(Decision({1: "cpu", 2: REUSE, 3: "cpu"}, order=bad), view, "x")


def test_the_engine_queues_by_the_decisions_order(tmp_path):
    """A policy that orders the lanes smallest-first sees its order in the trace: on one CPU
    lane the tasks of the objects start in the policy's order, not Eq. 8's."""
    from vegasim.camera import Camera
    from vegasim.playback.layout import synthetic_layout
    from vegasim.playback.outputs import RunDir
    from vegasim.player import play
    from vegasim.scenario import load_scenario

    @dataclass(frozen=True)
    class Reverse(PolicyBase):
        name: ClassVar[str] = "reverse"

        def decide(self, view, state):
            ids = sorted(o.id for o in view.objects)
            return Decision({i: "cpu" for i in ids}, order=ids[::-1])

    class Still:
        def camera_at(self, t):
            return Camera.look_at((0, 0, 0), (0, 0, 4), width=64, height=36, fov_x_deg=90)

    sc = load_scenario("quickstart", {"device.config": "cpu", "player.target_fps": 5})
    layout = synthetic_layout(n_objects=4, n_frames=6, gaussians=2000)
    rd = RunDir(tmp_path / "r")
    s = play(sc, rd, render=False, layout=layout, cameras=Still(), policy=Reverse())
    assert s["policy"] == "reverse"
    import json

    events = json.loads(rd.path("trace.json").read_text())
    events = events["traceEvents"] if isinstance(events, dict) else events
    hashes = [e for e in events if e.get("ph") == "X" and e.get("name") == "hash"]
    for frame in (0, 1, 2):  # the pre-roll (frame -1) places objects its own way
        objs = [
            e["args"]["object"]
            for e in sorted(hashes, key=lambda e: e["ts"])
            if e["args"]["frame"] == frame
        ]
        assert objs == [3, 2, 1, 0], (frame, objs)


def test_run_help_lists_the_registry_entry_points_included(monkeypatch, capsys):
    import vegasim.policies as pols
    from vegasim.cli.main import main

    monkeypatch.setattr(pols, "_entry_points", lambda: {"third-party": "somewhere:Policy"})
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert "third-party" in out and "critical" in out


@pytest.mark.parametrize(
    "name, knobs, message",
    [
        ("optimal", {"resolution": 10**12}, "resolution must be an integer from 10 to 2000"),
        ("optimal", {"resolution": 3}, "resolution must be an integer from 10 to 2000"),
        ("critical", {"window": 10**12}, "warmup <= window <= 10000"),
        ("critical", {"warmup": 40, "window": 30}, "warmup <= window"),
    ],
)
def test_knobs_out_of_range_are_one_line_errors(name, knobs, message, cli, tmp_path):
    with pytest.raises(UserError, match=message):
        get_policy(name, knobs)
    sets = [a for k, v in knobs.items() for a in ("--set", f"player.policy_params.{k}={v}")]
    code, _, err = cli("scenario", "check", "quickstart", "--set", f"player.policy={name}", *sets)
    assert code == 2 and message.split(" must")[0] in err and "Traceback" not in err
