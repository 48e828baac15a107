"""The comparison grid (vegasim.report.grid): names checked first, cells, run keys (reuse:
test_sweep.py, which runs the grid)."""

from __future__ import annotations

import pytest

from vegasim.errors import UserError
from vegasim.report import grid as G

SMALL = {"scene.scale": 0.05, "scene.frames": 12}


def test_bad_names_fail_before_anything_runs():
    with pytest.raises(UserError, match="unknown policy 'nope'"):
        G.plan_grid("quickstart", policies=["vega,nope"], overrides=SMALL)
    with pytest.raises(UserError):
        G.plan_grid("quickstart", policies=["vega"], devices=["no-such-phone"], overrides=SMALL)
    with pytest.raises(UserError):
        G.plan_grid("quickstart", policies=["vega"], configs=["cpu+tpu"], overrides=SMALL)
    with pytest.raises(UserError, match="--traces"):
        G.plan_grid("quickstart", policies=["vega"], traces=["missing.csv"], overrides=SMALL)
    with pytest.raises(UserError, match="--show-frames"):
        G.plan_grid("quickstart", policies=["vega"], show_frames=[99], overrides=SMALL)


def test_grid_cells_and_scenarios():
    p = G.plan_grid(
        "quickstart",
        policies=["vega,random", "all"],
        devices=["galaxy-s24,galaxy-s25"],
        seeds=2,
        traces=["orbit"],
        overrides=SMALL,
    )
    assert len(p.cells) == 3 * 2 * 2
    assert len({c.name for c in p.cells}) == len(p.cells)
    c, sc = p.cells[-1], p.scenarios[-1]
    assert (sc.player.policy, sc.device.name, sc.seed, sc.viewpoint.generator) == (
        c.policy,
        c.device,
        c.seed,
        "orbit",
    )
    assert p.cells[0].seed == 0 and p.cells[-1].seed == 1  # replicates outermost
    assert p.save_at == (4, 9)  # 40% and 80% of frames 0..11
    assert p.first_replicate(p.cells[0]) and not p.first_replicate(p.cells[-1])


def test_run_key_follows_inputs():
    p = G.plan_grid("quickstart", policies=["vega", "random"], seeds=2, overrides=SMALL)
    keys = {G.run_key(sc, p.save_at) for sc in p.scenarios}
    assert len(keys) == 4
    sc = p.scenarios[0]
    assert G.run_key(sc, p.save_at) == G.run_key(sc, p.save_at)
    assert G.run_key(sc, (1,)) != G.run_key(sc, p.save_at)
