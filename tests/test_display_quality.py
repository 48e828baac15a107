"""Quality as displayed (vegasim/playback/display.py): which frame is on the panel at each
refresh, its age, the stride, the scores against each refresh's own truth, the shared
ground-truth cache, determinism and the new keys' one-line errors."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from test_encoder import write_tiny_scenario

from vegasim.playback.display import DisplayClock, media_frame
from vegasim.run import run_scenario

MS = 1_000_000


def _rows(refreshes):
    """(time, media time, video frame, shown frame, age) in ms for hand comparison."""
    return [
        (
            r.time_ns / MS,
            r.media_ns / MS,
            r.video_frame,
            r.shown,
            None if r.age_ns is None else r.age_ns / MS,
        )
        for r in refreshes
    ]


def _hand_timeline(clock: DisplayClock) -> list:
    """A 100 Hz panel (a refresh every 10 ms), 50 fps video (a frame every 20 ms).
    Playback starts at 5 ms; frame 0 starts at 5 and is on screen at 12; frame 1 starts at
    25, on screen at 31; a stall from 40 to 60 ms (media time paused at 35 ms), then frame 2
    starts at 60, on screen at 68; the run ends at 85 in a second stall, from 80 ms."""
    out = clock.frame(0, 5 * MS, 12 * MS, 5 * MS, 0)
    out += clock.frame(1, 25 * MS, 31 * MS, 5 * MS, 0)
    out += clock.frame(2, 60 * MS, 68 * MS, 5 * MS, 20 * MS)
    out += clock.end(85 * MS, 25 * MS)
    return out


def test_refresh_shows_the_last_finished_frame_over_a_hand_timeline():
    got = _rows(_hand_timeline(DisplayClock(100.0, 1, 50.0, 10)))
    assert got == [
        (10.0, 5.0, 0, None, None),  # start-up: nothing on screen yet (the background)
        (20.0, 15.0, 0, 0, 15.0),  # frame 0 (started at 5), held
        (30.0, 25.0, 1, 0, 25.0),  # frame 1's raster has not finished (31 ms): still frame 0
        (40.0, 35.0, 1, 1, 15.0),  # the stall begins: media time stops at 35 ms ...
        (50.0, 35.0, 1, 1, 25.0),  # ... the frozen image ages
        (60.0, 35.0, 1, 1, 35.0),  # frame 2 started at 60 but is not on screen until 68
        (70.0, 45.0, 2, 2, 10.0),
        (80.0, 55.0, 2, 2, 20.0),  # the final stall starts at 80 (nothing paused yet)
    ]


def test_stride_scores_every_kth_refresh_of_a_fixed_grid():
    got = _rows(_hand_timeline(DisplayClock(100.0, 2, 50.0, 10)))
    assert [r[0] for r in got] == [20.0, 40.0, 60.0, 80.0]  # j = 2, 4, 6, 8
    full = {r[0]: r for r in _rows(_hand_timeline(DisplayClock(100.0, 1, 50.0, 10)))}
    assert got == [full[t] for t in (20.0, 40.0, 60.0, 80.0)]  # the same refreshes, sampled
    assert [r[0] for r in _rows(_hand_timeline(DisplayClock(100.0, 4, 50.0, 10)))] == [40.0, 80.0]


def test_refreshes_past_the_video_and_a_run_that_never_started():
    got = _rows(_hand_timeline(DisplayClock(100.0, 1, 50.0, 2)))  # media ends at 40 ms
    assert [r[0] for r in got] == [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert DisplayClock(60.0, 1, 30.0, 10).end(10**9, 0) == []
    with pytest.raises(ValueError):
        DisplayClock(0.0, 1, 30.0, 10)
    with pytest.raises(ValueError):
        DisplayClock(60.0, 0, 30.0, 10)


def test_media_frame_follows_the_engine_rule():
    # Frame v starts at round(v * 1e9 / fps) ns: at 30 fps frame 1 at 33333333 ns.
    assert [media_frame(t, 30.0) for t in (0, 33_333_332, 33_333_333, 66_666_667)] == [0, 0, 1, 2]
    assert media_frame(66_666_666, 30.0) == 1


# -- end-to-end runs on the test encoder's tiny blobs scene ---------------------------------
FAST = {"player.target_fps": 30, "player.max_fps": 30, "output.trace": False}


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def moving(tmp_path_factory) -> Path:
    return write_tiny_scenario(tmp_path_factory.mktemp("display-moving"))


def test_fixed_camera_static_scene_scores_the_shown_frame(tmp_path):
    """Nothing moves and the camera is fixed: every refresh's truth is every frame's truth,
    so a refresh that shows frame k scores exactly frame k's PSNR; before the first frame the
    background is on screen and has no age."""
    sc = write_tiny_scenario(tmp_path / "s")
    text = sc.read_text()
    text = text[: text.index("[[scene.motions]]")] + text[text.index("[render]") :]
    (tmp_path / "s" / "still.csv").write_text(
        "time_s,px,py,pz,qw,qx,qy,qz\n0,0.06,0.09,4.5,0,1,0,0\n10,0.06,0.09,4.5,0,1,0,0\n"
    )
    sc.write_text(text + '\n[viewpoint]\ntrace = "still.csv"\n')
    # A 1 kHz panel refreshes before the first frame's raster ends (about 2 ms here).
    r = run_scenario(str(sc), overrides={**FAST, "player.display_hz": 1000}, out=tmp_path / "r")
    frames = {int(f["frame"]): float(f["psnr_db"]) for f in _csv(r.run_dir / "frames.csv")}
    rows = _csv(r.run_dir / "displays.csv")
    assert len(rows) == r.summary["displays_scored"] > len(frames)
    shown = [x for x in rows if x["shown_frame"]]
    assert rows[0]["shown_frame"] == "" and rows[0]["age_ms"] == ""  # start-up
    # One truth per video frame (the cache's key), each read once and rendered by none: the
    # per-frame truth had put them there.
    w = r.summary["wall"]
    assert w["wall_display_ground_truth_misses"] == 0
    assert w["wall_display_ground_truth_hits"] == len({x["video_frame"] for x in rows})
    assert float(rows[0]["psnr_db"]) < min(frames.values()) - 10  # the background
    assert {int(x["shown_frame"]) for x in shown} <= set(frames) and len(shown) >= len(frames)
    for x in shown:
        assert float(x["psnr_db"]) == frames[int(x["shown_frame"])], x
    ages = [float(x["age_ms"]) for x in shown]
    assert all(a > 0 for a in ages)
    s = r.summary
    assert s["display_age_mean_ms"] == pytest.approx(sum(ages) / len(ages), abs=1e-5)
    assert s["psnr_display_mean"] == pytest.approx(
        sum(float(x["psnr_db"]) for x in rows) / len(rows), abs=1e-5
    )


def test_ground_truth_is_shared_between_policies_and_reruns_are_identical(moving, tmp_path):
    """Two policies with the same start-up and no stall score the same refreshes at the same
    media times: the second renders no display ground truth. The same seed gives the same
    displays.csv byte for byte."""
    a = run_scenario(str(moving), overrides={**FAST, "player.policy": "all"}, out=tmp_path / "a")
    b = run_scenario(str(moving), overrides={**FAST, "player.policy": "random"}, out=tmp_path / "b")
    wa, wb = a.summary["wall"], b.summary["wall"]
    n = a.summary["displays_scored"]
    assert n > 0 and b.summary["displays_scored"] == n
    # The viewer moves: every refresh is a truth of its own, read or rendered once.
    assert wa["wall_display_ground_truth_hits"] + wa["wall_display_ground_truth_misses"] == n
    assert wb["wall_display_ground_truth_misses"] == 0 and wb["wall_display_ground_truth_hits"] == n
    ra, rb = _csv(a.run_dir / "displays.csv"), _csv(b.run_dir / "displays.csv")
    assert [(x["time_ns"], x["media_ns"]) for x in ra] == [
        (x["time_ns"], x["media_ns"]) for x in rb
    ]
    assert len({x["video_frame"] for x in ra}) > 1  # the media moved on between refreshes
    first = (a.run_dir / "displays.csv").read_bytes()
    # Into the same folder: a run directory holding displays.csv is a run, replaced whole.
    again = run_scenario(str(moving), overrides={**FAST, "player.policy": "all"}, out=a.run_dir)
    assert (again.run_dir / "displays.csv").read_bytes() == first
    half = run_scenario(
        str(moving),
        overrides={**FAST, "player.policy": "all", "output.display_stride": 2},
        out=tmp_path / "a3",
    )
    rh = _csv(half.run_dir / "displays.csv")
    assert half.summary["displays_scored"] == len(rh) < n
    assert all(x in ra for x in rh)  # a sample of the same refreshes, the same scores
    _report_shows_both(a, b)


def _report_shows_both(*results) -> None:
    """The report's headline has each run's displayed PSNR beside its per-frame PSNR, and its
    quality-over-time figure a displayed row under each per-frame one."""
    from vegasim.report.plots import fig_quality_over_time
    from vegasim.report.runs import group_runs, load_run
    from vegasim.report.tables import headline

    groups = group_runs([load_run(r.run_dir) for r in results])
    t = headline(groups)
    i, j = t.header.index("PSNR (dB)"), t.header.index("displayed PSNR (dB)")
    assert j == i + 1
    assert [(row[i], row[j]) for row in t.rows] == [
        (f"{r.summary['psnr_mean']:.2f}", f"{r.summary['psnr_display_mean']:.2f}") for r in results
    ]
    fig = fig_quality_over_time(groups)
    axes = [ax for ax in fig.axes if ax.get_ylabel()]
    labels = ["PSNR (dB)", "displayed PSNR (dB)", "SSIM", "displayed SSIM"]
    assert [ax.get_ylabel() for ax in axes] == labels
    assert all(len(ax.get_lines()) == len(results) for ax in axes)
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.mark.parametrize(
    "table, line, expect",
    [
        (
            "player",
            "display_hz = 0",
            "player.display_hz: Input should be greater than or equal to 1",
        ),
        ("player", "display_hz = -60", "player.display_hz: Input should be greater than or equal"),
        ("output", "display_stride = 0", "output.display_stride: Input should be greater than 0"),
        ("output", "display_stride = -2", "output.display_stride: Input should be greater than 0"),
        (
            "output",
            "display_stride = 1.5",
            "output.display_stride: Input should be a valid integer",
        ),
        (
            "output",
            "display_stride = '2'",
            "output.display_stride: Input should be a valid integer",
        ),
    ],
)
def test_bad_display_keys_are_one_line_and_exit_2(tmp_path, cli, table, line, expect):
    p = tmp_path / "bad.toml"
    p.write_text(f"[{table}]\n{line}\n")
    code, _, err = cli("scenario", "check", p)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "bad.toml" in err and expect in err
