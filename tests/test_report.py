"""The comparison report (vegasim.report.compare.build_report): structure, embedded images,
intervals with replicates, non-blank figures, the time it takes; and compare end to end."""

from __future__ import annotations

import base64
import re
import time

import pytest
from _report_runs import make_grid, non_blank

from vegasim.errors import UserError
from vegasim.report.compare import GROUND_TRUTH_NOTE, build_report


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    root = tmp_path_factory.mktemp("grid")
    return root, make_grid(root / "runs", seeds=(0, 1))


@pytest.fixture(scope="module")
def report(grid):
    root, dirs = grid
    t = time.perf_counter()
    res = build_report(dirs, root / "report", show_frames=[6, 18])
    return res, time.perf_counter() - t


def test_report_files_and_sections(report):
    res, _ = report
    html = res.html.read_text()
    md = res.markdown.read_text()
    for section in (
        "Policies",
        "Headline",
        "Objective and headroom",
        "Frame rate and deadlines",
        "Image quality over time",
        "Frame latency",
        "Processor utilisation",
        "Timeline",
        "Objects × frames",
        "Why each policy chose what it chose",
        "Images",
        "Details",
        "Run directories",
    ):
        assert f"<h2>{section}</h2>" in html and f"## {section}" in md
    assert GROUND_TRUTH_NOTE in html and GROUND_TRUTH_NOTE in md  # the paper-vs-vegasim caveat
    # The headline has Table 1's shape: a row per policy and device, an FPS column per device.
    head = md.split("## Headline")[1].split("##")[0]
    rows = [line for line in head.splitlines() if line.startswith("| ") and "---" not in line]
    assert [r.split("|")[1].strip() for r in rows[1:]] == [
        f"{p} ({d})" for d in ("galaxy-s24", "galaxy-s25") for p in ("vega", "random", "all")
    ]
    assert "PSNR (dB)" in rows[0] and "FPS galaxy-s24" in rows[0] and "FPS galaxy-s25" in rows[0]
    assert rows[1].rstrip(" |").endswith("–")  # an S24 row has no S25 frame rate
    # Σ prio beside PSNR; no headroom share without an oracle in the grid.
    obj = md.split("## Objective and headroom")[1].split("##")[0]
    assert "Σ prio / frame" in obj and "share of headroom" not in obj


def test_html_is_self_contained(report):
    res, _ = report
    html = res.html.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)  # nothing fetched
    imgs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert len(imgs) == len(res.figures) >= 9
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in imgs)


def test_markdown_links_existing_pngs_that_are_not_blank(report):
    res, _ = report
    md = res.markdown.read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) == len(res.figures)
    for link in links:
        p = res.markdown.parent / link
        assert p.is_file() and non_blank(p), link


def test_intervals_with_replicates(report):
    res, _ = report
    md = res.markdown.read_text()
    assert "± " in md.split("## Headline")[1].split("##")[0]
    assert "95% interval (Student t) over 2 replicates" in md
    assert "vega − random on galaxy-s24" in md


def test_bad_run_dir_is_a_user_error(tmp_path, grid):
    _, dirs = grid
    with pytest.raises(UserError, match="missing"):
        build_report([dirs[0], tmp_path], tmp_path / "out")
    with pytest.raises(UserError, match="not in the grid"):
        build_report(dirs[:1], tmp_path / "out", reference="optimal")


def test_per_object_figure_per_policy_and_its_table(report):
    """Why a policy chose what it chose: one figure per policy in report.html and report.md, and
    the same numbers in object_choices.csv beside them (one row per policy, cell and object)."""
    import pandas as pd

    from vegasim.report.objects import COLUMNS, CSV_NAME

    res, _ = report
    html, md = res.html.read_text(), res.markdown.read_text()
    sec = md.split("## Why each policy chose what it chose")[1].split("\n## ")[0]
    for i, pol in enumerate(("vega", "random", "all")):
        assert f'<figure id="object_choices_{i}">' in html
        assert (
            f"figures/object_choices_{i}.png" in sec
            and f"What {pol} computed, object by object" in sec
        )
    assert CSV_NAME in sec
    t = pd.read_csv(res.html.parent / CSV_NAME)
    assert list(t.columns) == list(COLUMNS)
    assert (
        len(t) == 3 * 2 * 6 and (t["replicates"] == 2).all()
    )  # 3 policies × 2 devices × 6 objects
    assert {"person", "ball", "flame"} <= set(t["name"])
