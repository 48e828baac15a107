"""Policies: one contract test and one determinism test for every registered policy, the
scheduler's invariants as hypothesis properties, the registry's errors."""

from __future__ import annotations

from types import MappingProxyType

import pytest
from hypothesis import given, settings, strategies as st

from vegasim.errors import UserError
from vegasim.policies import REUSE, Decision, ObjectView, PolicyError, View, get_policy, list_policies, validate_decision
from vegasim.policies.base import fresh_first, greedy_assign, spent_ms


def make_view(objs, budgets, procs=("cpu", "gpu"), npu=True, frame=5, ratios=None):
    return View(frame, frame, tuple(objs), MappingProxyType(dict(budgets)), tuple(procs), npu, 0.05,
                33.3, 5.0, 0.1, MappingProxyType(ratios or {p: None for p in (*procs, "npu")}))


def obj(i, prio, est, fresh=False, mlp=0.5, dyn=0.5, prox=0.5, age=1, n=1000):
    return ObjectView(i, dyn, prox, 0 if fresh else age, fresh, n, 2.0, prio, MappingProxyType(dict(est)),
                      mlp, None)


@st.composite
def views(draw, max_objects=25):
    two = draw(st.booleans())
    procs = ("cpu", "gpu") if two else ("cpu",)
    n = draw(st.integers(0, max_objects))
    objs = []
    for i in range(n):
        dyn, prox, age = draw(st.floats(0, 1)), draw(st.floats(0, 1)), draw(st.integers(0, 40))
        est = {p: draw(st.floats(0.05, 12.0)) for p in procs}
        objs.append(obj(i * 3 + 1, dyn + prox + 0.05 * age, est, fresh=draw(st.booleans()) and draw(st.booleans()),
                        mlp=draw(st.floats(0, 2)), dyn=dyn, prox=prox, age=age))
    budgets = {p: draw(st.floats(0.0, 40.0)) for p in procs}
    return make_view(objs, budgets, procs, npu=draw(st.booleans()))


POLICIES = list_policies()
BUDGETED = ["vega", "random", "optimal", "dyn-only", "prox-only"]


@pytest.mark.parametrize("name", POLICIES)
def test_contract(name):
    """Decisions only for visible objects, allowed processors only, every visible object
    decided, fresh objects first (with room for all of them, every fresh one is computed)."""
    pol = get_policy(name)
    state = pol.initialize_state(7)
    fresh = [obj(i, 0.1, {"cpu": 2.0, "gpu": 1.0}, fresh=True, mlp=0.5) for i in (10, 11, 12)]
    old = [obj(i, 2.5 - 0.1 * i, {"cpu": 3.0, "gpu": 2.0}, mlp=0.5) for i in range(8)]
    # Room for the fresh objects (with their MLP tail) on either processor, and little more.
    room = sum(o.est_ms["cpu"] + o.est_mlp_npu_ms for o in fresh)
    for procs in (("cpu",), ("cpu", "gpu")):
        view = make_view(fresh + old, {p: room for p in procs}, procs)
        d = validate_decision(pol.decide(view, state), view, name)
        assert set(d) == {o.id for o in view.objects}
        assert all(v in (*procs, REUSE) for v in d.values())
        assert all(d[o.id] != REUSE for o in fresh), d
    empty = make_view([], {"cpu": 10.0, "gpu": 10.0})
    assert dict(pol.decide(empty, state)) == {}


@pytest.mark.parametrize("name", POLICIES)
def test_determinism(name):
    """Same seed, same views: the same decisions, frame after frame."""
    seq = [make_view([obj(i, (i * 7 + f) % 5 * 0.3, {"cpu": 1.0 + i % 3, "gpu": 0.5 + i % 2}) for i in range(12)],
                     {"cpu": 6.0, "gpu": 4.0}, frame=f,
                     ratios={"cpu": 1.0 + 0.01 * f, "gpu": 0.98, "npu": 1.0}) for f in range(12)]

    def play():
        pol = get_policy(name)
        st_ = pol.initialize_state(123)
        return [dict(pol.decide(v, st_)) for v in seq]

    assert play() == play()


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
    for name in POLICIES:
        pol = get_policy(name)
        d = validate_decision(pol.decide(view, pol.initialize_state(2)), view, name)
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
    assert set(get_policy("all").decide(make_view(objs, {"cpu": 1, "gpu": 1}), {}).values()) == {"gpu"}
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
        view = make_view(objs, {"cpu": 25.0, "gpu": 25.0}, frame=f, ratios={"cpu": 2.0, "gpu": 2.0, "npu": 2.0})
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
        return ObjectView(i, 0.5, 0.5, 1, False, 1000, 2.0, prio, MappingProxyType({"cpu": 4.0}), None, err)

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
