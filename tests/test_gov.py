"""GOV planning on synthetic cost sequences with known key positions."""

from __future__ import annotations

import pytest

from vegasim.codec.gov import FrameCost, govs_from_keys, plan_fixed, plan_rd


class LinearDrift:
    """C_key = 100; a residual at distance d from its key costs 10 + 10·d (λ = 1), plus an
    optional spike at some frames. Records the calls it gets."""

    def __init__(self, spikes: dict[int, float] | None = None) -> None:
        self.calls: list[tuple[str, int]] = []
        self.spikes = spikes or {}

    def key(self, frame: int) -> FrameCost:
        self.calls.append(("key", frame))
        return FrameCost(90.0, 10.0)

    def residual(self, frame: int, key_frame: int) -> FrameCost:
        self.calls.append(("res", frame))
        return FrameCost(10.0, 10.0 * (frame - key_frame) + self.spikes.get(frame, 0.0))


def test_window_one_known_keys():
    # est(d) = C(d-1) = 10 + 10(d-1) > 100  <=>  d >= 11: keys every 11 frames.
    o = LinearDrift()
    p = plan_rd(40, o, lam=1.0, window=1, max_len=1000)
    assert p.key_frames == (0, 11, 22, 33)
    assert p.lengths == (11, 11, 11, 7)
    assert o.calls == [("key" if f in (0, 11, 22, 33) else "res", f) for f in range(40)]
    d = {x.frame: x for x in p.decisions}
    assert d[0].reason == "first" and d[1].reason == "after-key" and d[12].reason == "after-key"
    assert d[11].reason == "rd" and d[11].estimate == pytest.approx(110.0) and d[11].c_key == 100
    assert d[10].kind == "residual" and d[10].estimate == pytest.approx(100.0)  # not > C_key


def test_window_three_known_keys():
    # est(d) = mean of C(d-1..d-3) = 10 + 10(d-2) > 100  <=>  d >= 12.
    p = plan_rd(30, LinearDrift(), lam=1.0, window=3, max_len=1000)
    assert p.key_frames == (0, 12, 24)


def test_lambda_scales_distortion():
    p = plan_rd(45, LinearDrift(), lam=0.5, window=1, max_len=1000)
    # C_key = 90 + 0.5·10 = 95; est = 10 + 5(d-1) > 95  <=>  d - 1 > 17  <=>  d >= 19
    assert p.key_frames == (0, 19, 38)


def test_window_absorbs_a_spike():
    spikes = {3: 200.0}  # one bad residual frame at distance 3
    assert plan_rd(10, LinearDrift(spikes), lam=1.0, window=1, max_len=1000).key_frames == (0, 4)
    # Window 5: est at frame 4 = mean(20, 30, 240) = 96.7 < 100, so no key frame there.
    assert plan_rd(10, LinearDrift(spikes), lam=1.0, window=5, max_len=1000).key_frames == (0,)


def test_cheap_residuals_never_key_and_max_len():
    class Flat:
        def key(self, f):
            return FrameCost(1e6, 0.0)

        def residual(self, f, k):
            return FrameCost(1.0, 1.0)

    assert plan_rd(50, Flat(), lam=1.0, window=5, max_len=1000).key_frames == (0,)
    p = plan_rd(50, Flat(), lam=1.0, window=5, max_len=20)
    assert p.key_frames == (0, 20, 40) and p.lengths == (20, 20, 10)
    assert [x.reason for x in p.decisions if x.kind == "key"] == ["first", "max-len", "max-len"]


def test_frame_one_is_residual_even_when_costly():
    class Costly:
        def key(self, f):
            return FrameCost(1.0, 0.0)

        def residual(self, f, k):
            return FrameCost(1e9, 0.0)

    p = plan_rd(5, Costly(), lam=1.0, window=2, max_len=100)
    # every GOV keeps one residual frame: keys at 0, 2, 4
    assert p.key_frames == (0, 2, 4) and p.lengths == (2, 2, 1)


def test_single_frame_and_errors():
    assert plan_rd(1, LinearDrift(), lam=1.0, window=1, max_len=5).lengths == (1,)
    with pytest.raises(ValueError):
        plan_rd(0, LinearDrift(), lam=1.0, window=1, max_len=5)


def test_fixed():
    o = LinearDrift()
    p = plan_fixed(25, o, length=10, lam=1.0)
    assert p.key_frames == (0, 10, 20) and p.lengths == (10, 10, 5)
    assert [c[1] for c in o.calls] == list(range(25))
    assert govs_from_keys(25, [0, 10, 20]) == p.govs
    with pytest.raises(ValueError):
        govs_from_keys(25, [1, 10])
