"""vegasim compare on the command line: bad names and missing files are one line, exit 2;
the grid is passed through (the runs themselves are faked here; test_report_e2e runs them)."""

from __future__ import annotations

import pytest


def test_unknown_policy_is_one_line(cli, tmp_path):
    code, out, err = cli("compare", "quickstart", "--policies", "vega,bogus", "--out", tmp_path)
    assert code == 2 and "unknown policy 'bogus'" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_reference_not_in_the_grid_is_one_line(cli, tmp_path):
    code, _, err = cli(
        "compare",
        "quickstart",
        "--policies",
        "vega,random",
        "--reference",
        "all",
        "--out",
        tmp_path,
    )
    assert code == 2 and "policy 'all' is not in the grid (policies: vega, random)" in err
    assert len(err.strip().splitlines()) == 1


def test_bad_show_frames_and_frames(cli, tmp_path):
    code, _, err = cli(
        "compare", "quickstart", "--policies", "vega", "--show-frames", "a,b", "--out", tmp_path
    )
    assert code == 2 and "--show-frames" in err
    code, _, err = cli(
        "compare", "quickstart", "--policies", "vega", "--frames", "0", "--out", tmp_path
    )
    assert code == 2 and "--frames" in err


def test_arguments_reach_compare(cli, tmp_path, monkeypatch):
    seen = {}

    def fake(scenario, out, **kw):
        from vegasim.report.compare import ReportResult

        seen.update(kw, scenario=scenario, out=out)
        return ReportResult(tmp_path / "report.html", tmp_path / "report.md", (), (), 2, 4, 1.0)

    import vegasim.sweep.compare

    monkeypatch.setattr(vegasim.sweep.compare, "compare", fake)
    code, out, err = cli(
        "compare",
        "quickstart",
        "--policies",
        "vega,random",
        "--devices",
        "galaxy-s24,galaxy-s25",
        "--seeds",
        "3",
        "--traces",
        "orbit,walk",
        "--frames",
        "30",
        "--set",
        "scene.scale=0.5",
        "--show-frames",
        "5,20",
        "--out",
        tmp_path,
        "--no-progress",
    )
    assert code == 0, err
    assert seen["policies"] == ["vega,random"] and seen["devices"] == ["galaxy-s24,galaxy-s25"]
    assert (
        seen["seeds"] == 3 and seen["traces"] == ["orbit,walk"] and seen["show_frames"] == [5, 20]
    )
    assert seen["overrides"] == {"scene.scale": 0.5, "scene.frames": 30}
    assert "report.html" in out and "2 run(s) simulated, 4 reused" in out


@pytest.mark.slow
def test_compare_end_to_end(cli, tmp_path):
    """Real runs (encode, decode, rasterize) of a tiny quickstart; a second call reuses them."""
    args = (
        "compare",
        "quickstart",
        "--policies",
        "vega,random",
        "--frames",
        "8",
        "--set",
        "scene.scale=0.05",
        "--set",
        "render.width=96",
        "--set",
        "render.height=54",
        "--out",
        tmp_path,
        "--no-progress",
    )
    code, out, err = cli(*args)
    assert code == 0, err
    assert "2 run(s) simulated, 0 reused" in out
    assert (tmp_path / "report.html").is_file() and list(
        (tmp_path / "runs").glob("*/frames/*-render.png")
    )
    code, out, err = cli(*args)
    assert code == 0 and "0 run(s) simulated, 2 reused" in out
