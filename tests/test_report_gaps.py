"""The report headline's sentences: vega − others per frame and displayed, paired by seed, and
vega's share of the headroom, against hand-computed intervals."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

T2 = 4.302652729911275  # t(0.975, 2): three replicates


def _group(policy: str, frame: dict[int, float], shown: dict[int, float] | None = None):
    from vegasim.report.runs import Group

    runs = [
        SimpleNamespace(
            summary={
                "seed": s,
                "psnr_mean": v,
                "psnr_display_mean": None if shown is None else shown[s],
            }
        )
        for s, v in frame.items()
    ]
    return Group(policy, "galaxy-s24", "cpu", runs)  # type: ignore[arg-type]


def _ci(d: np.ndarray) -> tuple[float, float]:
    return float(d.mean()), T2 * float(d.std(ddof=1)) / math.sqrt(d.size)


def test_gaps_pair_by_seed_per_frame_and_displayed():
    from vegasim.report.tables import policy_gaps

    vega = _group("vega", {0: 31.0, 1: 31.5, 2: 30.5}, {0: 25.0, 1: 25.4, 2: 24.9})
    # Another order: the sentences must pair seed with seed, not position with position.
    rnd = _group("random", {2: 29.5, 0: 30.0, 1: 31.0}, {2: 25.3, 0: 25.2, 1: 25.9})
    (line,) = policy_gaps([vega, rnd])
    m, h = _ci(np.array([1.0, 0.5, 1.0]))
    md, hd = _ci(np.array([-0.2, -0.5, -0.4]))
    assert line == (
        f"vega − random on galaxy-s24: +{m:.2f} ± {h:.2f} dB PSNR per frame (significant), "
        f"−{abs(md):.2f} ± {hd:.2f} dB displayed "
        f"({'significant' if abs(md) > hd else 'within noise'})"
    )


def test_identical_policies_are_not_called_significant():
    from vegasim.report.tables import policy_gaps

    a = _group("vega", {0: 30.0, 1: 31.0, 2: 32.0})
    b = _group("optimal", {0: 30.0, 1: 31.0, 2: 32.0})
    (line,) = policy_gaps([a, b])
    assert line.endswith("+0.00 ± 0.00 dB PSNR per frame (identical in every replicate)")
    assert "displayed" not in line  # no display scores (a timeline-only or older run)


def test_headline_gives_vegas_share_of_the_headroom():
    from vegasim.report.tables import headroom_share, policy_gaps

    vega = _group("vega", {0: 31.0, 1: 31.5, 2: 30.5}, {0: 25.0, 1: 25.4, 2: 24.9})
    rnd = _group("random", {0: 30.0, 1: 31.0, 2: 29.5}, {0: 25.2, 1: 25.9, 2: 25.3})
    ora = _group("oracle", {0: 32.0, 1: 33.5, 2: 31.0}, {0: 26.0, 1: 26.4, 2: 26.1})
    lines = policy_gaps([vega, rnd, ora])
    share = [t for t in lines if "share of the headroom" in t]
    assert len(share) == 1 and len(lines) == 3
    e = headroom_share(vega, rnd, ora)
    ed = headroom_share(vega, rnd, ora, "psnr_display_mean")
    assert e.mean == pytest.approx(2.5 / 6.0) and ed.mean == pytest.approx(-1.1 / 2.1)
    assert share[0].endswith(f"{e.fmt(2)} per frame, {ed.fmt(2)} displayed")
    # random and oracle themselves get no share sentence of their own.
    assert not policy_gaps([rnd, ora], reference="random")[1:]
