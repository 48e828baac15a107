"""Every report figure with 2 and with 8 policies (the built-ins and the oracle): it draws, its
title and legend fit inside the figure, its intervals stay inside the metric's range, and
the 8 policies get colours told apart; the per-object figure and its table
(vegasim.report.objects) against numbers computed by hand from objects.csv."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
from _report_runs import EIGHT_POLICIES, make_policies

from vegasim.report import objects as O
from vegasim.report import plots
from vegasim.report.images import fig_image_grid
from vegasim.report.runs import cells_of, group_runs, load_run
from vegasim.report.stats import SSIM, band, band_in
from vegasim.report.style import policy_colour
from vegasim.report.timeline import fig_gantt


@pytest.fixture(scope="module")
def eight(tmp_path_factory):
    """8 policies × 2 seeds on the S24, SSIM near 0.99 (where a plain interval of 2 replicates,
    t = 12.7, runs above 1)."""
    dirs = make_policies(tmp_path_factory.mktemp("eight"), EIGHT_POLICIES, seeds=(0, 1), ssim=0.99)
    return [load_run(d) for d in dirs]


def _groups(runs, n):
    return group_runs([r for r in runs if r.policy in EIGHT_POLICIES[:n]])


def _figures(groups, stacked: bool = True):
    """Every figure of the report: the summary and per-frame ones, the per-object figure of the
    first and the last policy (the others differ only in data) and, with ``stacked``, the
    lanes and the images (one row of panels per policy, so more policies make a taller figure
    of the same rows)."""
    cells = cells_of(groups)
    out = {name: fn(groups) for name, (_, fn) in plots.FIGURES.items()}
    if stacked:
        out["timeline"] = fig_gantt([g.runs[0] for g in groups], 4)
        out["images"] = fig_image_grid(groups, cells[0], 12, cells)
    table = O.object_choices(groups)
    pols = [g.policy for g in groups]
    for pol in (pols[0], pols[-1]):
        out[f"object_choices {pol}"] = O.fig_object_choices(groups, pol, table)
    return out


def _inside(fig, artist) -> bool:
    """Whether ``artist`` is drawn wholly inside the figure (not cut at an edge)."""
    bb = artist.get_window_extent(fig.canvas.get_renderer())
    w, h = fig.canvas.get_width_height()
    return bb.x0 >= -1 and bb.y0 >= -1 and bb.x1 <= w + 1 and bb.y1 <= h + 1


@pytest.mark.parametrize(
    "n,stacked",
    [(2, True), (8, False), pytest.param(8, True, marks=pytest.mark.slow, id="8-stacked")],
)
def test_every_figure_draws_with_titles_and_legends_inside(eight, n, stacked):
    import matplotlib.pyplot as plt

    groups = _groups(eight, n)
    figs = _figures(groups, stacked)
    for name, fig in figs.items():
        assert fig is not None, name
        fig.set_dpi(40)  # layout is in inches: a coarse raster tells the same overlaps, faster
        fig.canvas.draw()
        texts = [t for t in [fig._suptitle, *fig.legends] if t is not None]
        texts += [ax.title for ax in fig.axes if ax.get_title()]
        for t in texts:
            assert _inside(fig, t), f"{name}: {t} is cut at the figure's edge"
        for ax in fig.axes:  # x tick labels of one axis never run into each other
            boxes = [
                lab.get_window_extent()
                for lab in ax.get_xticklabels()
                if lab.get_text() and lab.get_visible()
            ]
            for a, b in zip(boxes, boxes[1:]):
                assert not a.overlaps(b), f"{name}: tick labels overlap"
        plt.close(fig)


def test_quality_bands_stay_inside_the_metric_range(eight):
    groups = _groups(eight, 8)
    # The data are such that a plain Student-t band would leave SSIM's range...
    ssim = [plots._series(r, "ssim", 24) for r in groups[0].runs]
    mean, half = band(ssim)
    assert np.nanmax(mean + half) > 1.0
    # ...and the band the figure draws, computed in log(1 − SSIM), does not.
    centre, lo, hi = band_in(ssim, SSIM)
    assert np.nanmax(hi) <= 1.0 and np.nanmin(lo) >= -1.0
    assert np.all((lo <= centre + 1e-12) & (centre <= hi + 1e-12))
    fig = plots.fig_quality_over_time(groups)
    ssim_ax = fig.axes[1]
    tops = [p.get_paths()[0].vertices[:, 1].max() for p in ssim_ax.collections]
    assert len(tops) == 8 and max(tops) <= 1.0
    assert ssim_ax.get_ylim()[1] <= 1.0 + 1e-3  # the axis does not show SSIMs above 1 either


def test_share_error_bars_stay_within_0_and_100(eight):
    groups = _groups(eight, 8)
    fig = plots.fig_fps_deadlines(groups)
    deadlines = fig.axes[1]
    ys = np.concatenate(
        [
            np.concatenate([s[:, 1] for s in c.get_segments()])
            for c in deadlines.collections
            if hasattr(c, "get_segments") and c.get_segments()
        ]
    )
    assert ys.size and ys.min() >= 0.0 and ys.max() <= 100.0 + 1e-9
    fig = plots.fig_utilisation(groups)
    ys = np.concatenate(
        [
            np.concatenate([s[:, 1] for s in c.get_segments()])
            for c in fig.axes[0].collections
            if hasattr(c, "get_segments") and c.get_segments()
        ]
    )
    assert ys.min() >= 0.0 and ys.max() <= 100.0 + 1e-9


def test_eight_policies_get_colours_told_apart():
    rgb = {
        p: np.array([int(policy_colour(p)[i : i + 2], 16) for i in (1, 3, 5)], float)
        for p in EIGHT_POLICIES
    }
    closest = min(
        np.linalg.norm(rgb[a] - rgb[b]) for a, b in itertools.combinations(EIGHT_POLICIES, 2)
    )
    assert closest > 60  # vermillion and orange, the closest pair, are 67 apart
    assert len(plots.LINESTYLES) >= 8  # and no two of them share a line style


def test_object_choices_match_objects_csv(eight):
    groups = _groups(eight, 2)
    table = O.object_choices(groups)
    assert list(table.columns) == list(O.COLUMNS)
    assert len(table) == 2 * 6 and set(table["name"]) == {
        "room",
        "table",
        "plant",
        "person",
        "ball",
        "flame",
    }
    g = groups[0]
    per = []
    for r in g.runs:  # by hand, from each replicate's objects.csv
        o = r.objects
        rows = o[o["object"] == 4]
        vis = rows[rows["visible"]]
        per.append(
            (
                rows["state"].isin(["cpu", "gpu"]).mean(),
                (rows["state"] == "culled").mean(),
                vis["dyn"].mean(),
                vis["prox"].mean(),
                vis["age"].mean(),
                rows["visible"].mean(),
            )
        )
    want = np.mean(per, axis=0)
    row = table[(table["policy"] == g.policy) & (table["object"] == 4)].iloc[0]
    got = [
        row[c]
        for c in (
            "computed_share",
            "culled_share",
            "dyn_mean",
            "prox_mean",
            "age_mean",
            "visible_share",
        )
    ]
    assert got == pytest.approx(list(want))
    assert row["cpu_share"] + row["gpu_share"] == pytest.approx(row["computed_share"])
    shares = ["cpu_share", "gpu_share", "reuse_share", "undrawn_share", "culled_share"]
    assert table[shares].sum(axis=1).to_numpy() == pytest.approx(
        1.0
    )  # every shown frame has one state
    # The computed share's interval over the 2 replicates lies in [0, 1] and holds the mean.
    assert ((table["computed_share_lo"] >= 0) & (table["computed_share_hi"] <= 1)).all()
    assert (
        (table["computed_share_lo"] <= table["computed_share"] + 1e-12)
        & (table["computed_share"] <= table["computed_share_hi"] + 1e-12)
    ).all()
    never = table[
        table["visible_share"] == 0
    ]  # the plant is culled throughout: no terms to average
    assert len(never) and never[["dyn_mean", "prox_mean", "age_mean"]].isna().all().all()


def test_object_choices_csv_round_trips(eight, tmp_path):
    table = O.object_choices(_groups(eight, 2))
    back = pd.read_csv(O.write_csv(table, tmp_path / O.CSV_NAME))
    assert list(back.columns) == list(O.COLUMNS)
    assert back["computed_share"].to_numpy() == pytest.approx(
        table["computed_share"].to_numpy(), rel=1e-5
    )
