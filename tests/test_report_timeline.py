"""Lane charts and the words on why a frame missed (vegasim.report.timeline)."""

from __future__ import annotations

import pytest
from _report_runs import make_run, non_blank

from vegasim.report.runs import load_run
from vegasim.report.timeline import fig_frame_timeline, fig_gantt, miss_explanation, pick_window


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return load_run(make_run(tmp_path_factory.mktemp("tl") / "vega", images=False))


def test_window_centres_on_the_first_miss(run):
    f = run.frames
    missed = f[~f.deadline_met.astype(bool) & (f.frame > 1)]
    assert len(missed)  # the fixture is heavy enough to miss
    first, last = pick_window(run, 4)
    assert last - first == 3 and first <= int(missed.frame.iloc[0]) <= last
    assert pick_window(run, 3, around=0) == (0, 2)


def test_miss_explanation_names_the_cause(run):
    f = run.frames
    k = int(f.loc[~f.deadline_met.astype(bool), "frame"].iloc[0])
    lines = miss_explanation(run, k)
    assert "missed by" in lines[0] and "GPU: planned" in "\n".join(lines)
    assert any(line.startswith("last task before the raster") for line in lines)
    assert miss_explanation(run, 10_000) == ["frame 10000 was not shown"]


def test_figures_draw(run, tmp_path):
    fig, k = fig_frame_timeline(run)
    assert not bool(run.frames.set_index("frame").loc[k, "deadline_met"])  # the worst missed frame
    fig.savefig(tmp_path / "t.png")
    fig_gantt([run, run], 3).savefig(tmp_path / "g.png")
    assert non_blank(tmp_path / "t.png") and non_blank(tmp_path / "g.png")
