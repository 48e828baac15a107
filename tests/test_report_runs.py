"""Reading run directories back (vegasim.report.runs): one-line errors, trace slices, groups."""

from __future__ import annotations

import json

import pytest
from _report_runs import make_run

from vegasim.errors import UserError
from vegasim.report.runs import group_runs, lane_tracks, load_run, load_slices


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("runs") / "vega", images=False)


def test_missing_files_are_named_in_one_line(tmp_path, run_dir):
    d = tmp_path / "broken"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({"policy": "vega"}))
    with pytest.raises(UserError) as e:
        load_run(d)
    msg = str(e.value)
    assert "\n" not in msg and "frames.csv" in msg and "objects.csv" in msg and str(d) in msg
    with pytest.raises(UserError, match="no such run directory"):
        load_run(tmp_path / "nope")


def test_load_run_and_slices(run_dir):
    r = load_run(run_dir)
    assert r.policy == "vega" and r.device == "galaxy-s24" and r.config == "cpu+gpu+npu"
    assert r.scenario["scene"]["preset"] == "quickstart"
    s = load_slices(run_dir / "trace.json")
    lanes = lane_tracks(s)
    assert lanes[0].startswith("cpu") and "gpu" in lanes
    tasks = s[s.track.isin(lanes)]
    assert {"hash", "sort", "raster"} <= set(tasks.name)
    assert (tasks.end_ms >= tasks.start_ms).all()
    # Every shown frame has one raster, on the GPU.
    ras = tasks[tasks.name == "raster"]
    assert set(ras.frame) == set(r.frames.frame) and set(ras.track) == {"gpu"}


def test_group_runs_keeps_grid_order(run_dir):
    a, b = load_run(run_dir, {"seed": 0}), load_run(run_dir, {"policy": "other"})
    gs = group_runs([b, a, a])
    assert [g.policy for g in gs] == ["other", "vega"] and len(gs[1].runs) == 2
    assert gs[1].values("utilisation.gpu")[0] == a.summary["utilisation"]["gpu"]
