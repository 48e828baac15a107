"""vegasim viz: a frame rendered offscreen (pyvista through EGL/Mesa), an animation, the
timeline of a missed frame, and one-line errors for bad run directories and frames."""

from __future__ import annotations

import time

import numpy as np
import pytest
from _report_runs import make_run, non_blank


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("viz") / "vega", images=False)


def test_run_view_rebuilds_the_frame(run_dir):
    from vegasim.viz.runview import RunView

    v = RunView(run_dir)
    st = v.state(3)
    assert (
        st.points.shape[1] == 3
        and st.colours.dtype == np.uint8
        and len(st.points) == len(st.colours)
    )
    assert set(st.boxes) == set(range(6)) and set(st.states) == set(range(6))
    assert len(st.trajectory) == 4
    # The camera is the one the player used: objects it culled are outside its frustum.
    planes = st.camera.frustum_planes()
    for oid, s in st.states.items():
        lo, hi = st.boxes[oid]
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        inside_some = all((corners @ p[:3] + p[3] >= -1e-6).any() for p in planes)
        assert inside_some == (s != "culled"), (oid, s)


def test_frame_renders_offscreen(run_dir, tmp_path):
    from vegasim.viz.scene3d import render_frame

    t = time.perf_counter()
    out = render_frame(run_dir, 5, tmp_path / "f.png", size=(640, 360))
    took = time.perf_counter() - t
    assert non_blank(out)
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (360, 640, 3)
    # Box colours of the states are on the picture (GPU orange or CPU green somewhere).
    orange = (np.abs(img.astype(int) - [0xD9, 0x5F, 0x02]).sum(axis=2) < 60).sum()
    green = (np.abs(img.astype(int) - [0x1B, 0x9E, 0x77]).sum(axis=2) < 60).sum()
    assert orange + green > 50
    assert took < 30  # target is 3 s on an idle machine; CI machines are shared


def test_cli_frame_animation_and_timeline(run_dir, tmp_path, cli):
    code, out, err = cli("viz", run_dir, "--out", tmp_path / "v.png", "--size", "320x180")
    assert code == 0 and non_blank(tmp_path / "v.png"), err
    code, out, err = cli(
        "viz", run_dir, "--animate", tmp_path / "a.gif", "--range", "0:12", "--size", "320x180"
    )
    assert code == 0 and (tmp_path / "a.gif").stat().st_size > 1000, err
    from PIL import Image

    gif = Image.open(tmp_path / "a.gif")
    assert gif.n_frames >= 2  # (the GIF writer merges identical consecutive frames)
    gif.seek(gif.n_frames - 1)
    assert np.asarray(gif.convert("L"), float).std() > 8
    code, out, err = cli("viz", run_dir, "--timeline", "--out", tmp_path / "t.png")
    assert code == 0 and non_blank(tmp_path / "t.png"), err


@pytest.mark.slow
def test_cli_mp4(run_dir, tmp_path, cli):
    code, _, err = cli(
        "viz", run_dir, "--animate", tmp_path / "a.mp4", "--range", "0:3", "--size", "320x180"
    )
    assert code == 0 and (tmp_path / "a.mp4").stat().st_size > 1000, err


def test_bad_input_is_one_line_exit_2(run_dir, tmp_path, cli):
    code, _, err = cli("viz", tmp_path / "nothing-here")
    assert code == 2 and "no such run directory" in err and len(err.strip().splitlines()) == 1
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "summary.json").write_text("{}")
    code, _, err = cli("viz", broken)
    assert code == 2 and "missing frames.csv, objects.csv, scenario.json" in err
    code, _, err = cli("viz", run_dir, "--frame", "100000")
    assert code == 2 and "was not shown" in err and "Traceback" not in err
    code, _, err = cli("viz", run_dir, "--animate", tmp_path / "x.avi")
    assert code == 2 and ".mp4 or .gif" in err


@pytest.mark.parametrize(
    "name, cut", [("frames.csv", 0.5), ("frames.csv", 7), ("frames.csv", 0), ("objects.csv", 0.3)]
)
def test_a_truncated_table_is_one_line_not_a_traceback(run_dir, tmp_path, cli, name, cut):
    """A run cut short (full disk, interrupted copy): viz used to raise KeyError, IndexError,
    ValueError or TypeError depending on where the cut fell."""
    import shutil

    d = tmp_path / "cut"
    shutil.copytree(run_dir, d)
    data = (d / name).read_bytes()
    (d / name).write_bytes(data[: int(len(data) * cut) if isinstance(cut, float) else cut])
    for extra in ([], ["--timeline"]):
        code, out, err = cli("viz", d, "--out", tmp_path / "v.png", "--size", "64x36", *extra)
        assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
        assert str(d / name) in err and ("truncated" in err or "empty" in err), err
