"""vegasim demo: a contended case (quickstart on the S24's CPU at 40 FPS), vega, random, all and
oracle over three seeds."""

from __future__ import annotations

import pytest


def test_demo_runs_the_quickstart_grid(cli, tmp_path, monkeypatch):
    seen = {}

    def fake(scenario, out, **kw):
        from vegasim.report.compare import ReportResult

        seen.update(kw, scenario=scenario, out=out)
        return ReportResult(tmp_path / "report.html", tmp_path / "report.md", (), (), 3, 0, 1.0)

    import vegasim.sweep.compare

    monkeypatch.setattr(vegasim.sweep.compare, "compare", fake)
    code, out, err = cli("demo", "--out", tmp_path, "--no-progress")
    assert code == 0, err
    assert seen["scenario"] == "quickstart"
    assert seen["policies"] == ["vega", "random", "all", "oracle"]
    assert seen["devices"] == ["galaxy-s24"] and seen["configs"] == ["cpu"] and seen["seeds"] == 3
    # The case's settings, and a user's --set on top of them.
    assert seen["overrides"]["player.target_fps"] == 40.0
    assert seen["overrides"]["scene.frames"] == 60

    code, _, err = cli("demo", "--out", tmp_path, "--no-progress", "--set", "player.target_fps=45")
    assert code == 0, err
    assert seen["overrides"]["player.target_fps"] == 45
    assert f"open the report: {tmp_path / 'report.html'}" in out


def test_demo_bad_frames(cli, tmp_path):
    code, _, err = cli("demo", "--frames", "-1", "--out", tmp_path)
    assert code == 2 and "--frames" in err


@pytest.mark.slow
def test_demo_tiny_for_real(cli, tmp_path):
    code, out, err = cli(
        "demo",
        "--out",
        tmp_path,
        "--frames",
        "6",
        "--set",
        "scene.scale=0.05",
        "--set",
        "render.width=96",
        "--set",
        "render.height=54",
        "--no-progress",
    )
    assert code == 0, err
    html = (tmp_path / "report.html").read_text()
    assert "vega" in html and "random" in html and "data:image/png;base64," in html
