"""Output folders (vegasim.outdir): only empty folders or vegasim's own output of the same
kind are ever replaced, --force included; interrupted writers' leftovers are cleaned; a full
or read-only disk, or a path under a file, is one line (exit 2) with nothing damaged.

Disk faults are simulated where root cannot be refused one: ENOTDIR (a path under a file) is
real, ENOSPC and EROFS are raised by monkeypatched writers (the same OSError the kernel
gives), and a real EPERM comes from /sys where it is not writable. A SIGKILL is real (a child
process killed mid-write); the CLI runs in-process, timelines on a synthetic layout.
"""

from __future__ import annotations

import errno
import functools
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from vegasim import outdir
from vegasim.camera import Camera
from vegasim.errors import UserError
from vegasim.playback.layout import synthetic_layout

# -- helpers --------------------------------------------------------------------------------
QS = [
    "--set",
    "scene.frames=10",
    "--set",
    "scene.scale=0.1",
    "--set",
    "render.width=160",
    "--set",
    "render.height=90",
]


class Walk:
    def camera_at(self, t):
        return Camera.look_at((0.4 * t - 1, 0.1, 0), (0, 0, 4), width=96, height=54, fov_x_deg=70)


@pytest.fixture
def fast_play(monkeypatch):
    """``vegasim run`` plays a 10-frame synthetic layout (no stream to encode): the real
    player and run directory, in a fraction of a second."""
    from vegasim import player

    real = player.play
    monkeypatch.setattr(
        player,
        "play",
        functools.partial(
            real, layout=synthetic_layout(n_objects=4, n_frames=10, gaussians=5000), cameras=Walk()
        ),
    )


def dead_pid() -> int:
    """The id of a process that has exited (and been reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def one_line(err: str) -> bool:
    return err.count("\n") == 1 and "Traceback" not in err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def make_run(folder: Path, marker: bool = True) -> Path:
    folder.mkdir(parents=True)
    for name in ("summary.json", "frames.csv", "objects.csv", "trace.json", "scenario.json"):
        (folder / name).write_text("{}\n")
    if marker:
        outdir.write_marker(folder, outdir.RUN)
    return folder


# -- check: what may be replaced ----------------------------------------------------------
def test_check_states_and_refusals(tmp_path):
    assert outdir.check(tmp_path / "new", outdir.RUN) == "absent"
    (tmp_path / "empty").mkdir()
    assert outdir.check(tmp_path / "empty", outdir.RUN) == "empty"
    assert outdir.check(make_run(tmp_path / "r"), outdir.RUN) == "ours"
    # A run from a vegasim before markers: exactly run files, summary/frames/objects included.
    old = make_run(tmp_path / "old", marker=False)
    (old / "run-key.txt").write_text("k\n")
    (old / "frames").mkdir()
    (old / "frames" / "00003-render.png").write_bytes(b"png")
    assert outdir.check(old, outdir.RUN) == "ours"

    def refused(path, kind, message):
        with pytest.raises(UserError, match=message) as e:
            outdir.check(path, kind)
        assert str(e.value).startswith(f"{path}: ") and "\n" not in str(e.value)

    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "thesis.txt").write_text("thesis")
    refused(
        tmp_path / "keep",
        outdir.RUN,
        "holds thesis.txt, which is not part of a vegasim run directory",
    )
    (tmp_path / "f.txt").write_text("mine")
    refused(tmp_path / "f.txt", outdir.RUN, "exists and is a file, not a folder")
    # Our marker does not make a user's file ours: a note dropped into a run folder stays.
    (tmp_path / "r" / "notes.md").write_text("x")
    refused(tmp_path / "r", outdir.RUN, "holds notes.md")
    refused(tmp_path / "r" / "frames.csv", outdir.RUN, "is a file")
    # Another kind's output is not replaced by this kind.
    refused(
        make_run(tmp_path / "r2"), outdir.SCENE, "holds a vegasim run directory, not a scene export"
    )
    # Unmarked and incomplete: not recognisably a run.
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "summary.json").write_text("{}")
    refused(tmp_path / "half", outdir.RUN, "is not a vegasim run directory")
    # A user's report.html alone is not an old comparison (every comparison has runs/).
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "report.html").write_text("<p>mine</p>")
    refused(tmp_path / "rep", outdir.REPORT, "is not a vegasim comparison report")
    # A marker vegasim could not have written.
    (tmp_path / "odd").mkdir()
    (tmp_path / "odd" / outdir.MARKER).write_text("hello")
    refused(tmp_path / "odd", outdir.RUN, "did not write")
    os.symlink(tmp_path / "r2", tmp_path / "link")
    refused(tmp_path / "link", outdir.RUN, "symbolic link")
    # A user's files in a figures/ or runs/ folder of a comparison are foreign too.
    rep = tmp_path / "cmp"
    (rep / "runs" / "a").mkdir(parents=True)
    (rep / "figures").mkdir()
    (rep / "figures" / "latency.png").write_bytes(b"png")
    assert outdir.check(rep, outdir.REPORT) == "ours"
    (rep / "figures" / "draft.docx").write_text("x")
    refused(rep, outdir.REPORT, "holds figures/draft.docx")


def test_staged_dir_swaps_only_when_complete(tmp_path):
    final = make_run(tmp_path / "run")
    before = snapshot(final)
    s = outdir.StagedDir(final, outdir.RUN)
    (s.path("summary.json")).write_text('{"new": 1}')
    assert snapshot(final) == before  # nothing changes before commit
    s.abort()
    assert snapshot(final) == before and sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    s = outdir.StagedDir(final, outdir.RUN)
    (s.path("summary.json")).write_text('{"new": 1}')
    s.commit()
    assert (final / "summary.json").read_text() == '{"new": 1}' and (
        final / outdir.MARKER
    ).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary or old folder left
    # Something foreign appearing while a run worked: refused at commit, the folder kept.
    s = outdir.StagedDir(final, outdir.RUN)
    (final / "thesis.txt").write_text("written meanwhile")
    with pytest.raises(UserError, match="holds thesis.txt"):
        s.commit()
    s.abort()
    assert (final / "thesis.txt").read_text() == "written meanwhile"


# -- leftovers of killed writers ------------------------------------------------------------
def test_clean_stale_removes_only_dead_pids_of_our_pattern(tmp_path):
    dead, alive = dead_pid(), os.getppid()
    final = tmp_path / "keep"
    stale = [f".keep.tmp-{dead}-0123abcd", f".keep.partial-{dead}", f".keep.old-{dead}-89abcdef"]
    kept = [
        f".keep.tmp-{alive}-0123abcd",
        f".other.tmp-{dead}",
        ".keep.backup",
        f"keep.tmp-{dead}",
        f".keep.tmp-{dead}-notes",
    ]
    final.mkdir()
    for name in stale + kept:
        (tmp_path / name).mkdir()
        (tmp_path / name / "x").write_text("x")
    removed = outdir.clean_stale(final)
    assert sorted(p.name for p in removed) == sorted(stale)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(kept + ["keep"])


def test_a_previous_output_caught_mid_swap_is_put_back(tmp_path):
    """Killed between its two renames, a writer leaves the old output as .NAME.old-PID and no
    NAME: the next writer restores it instead of deleting it."""
    dead = dead_pid()
    old = make_run(tmp_path / f".run.old-{dead}-0123abcd")
    before = snapshot(old)
    assert outdir.clean_stale(tmp_path / "run") == []
    assert snapshot(tmp_path / "run") == before


def test_sigkilled_writer_leaves_a_temp_the_next_run_cleans(tmp_path):
    code = (
        "import os, signal, sys; from vegasim import outdir; "
        "s = outdir.StagedDir(sys.argv[1], outdir.RUN); s.path('frames.csv').write_text('half'); "
        "os.kill(os.getpid(), signal.SIGKILL)"
    )
    p = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path / "run")], cwd=Path(__file__).parent.parent
    )
    assert p.wait(timeout=60) == -signal.SIGKILL
    left = [q.name for q in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(f".run.tmp-{p.pid}-")  # the interrupted write
    s = outdir.StagedDir(tmp_path / "run", outdir.RUN)
    assert sorted(q.name for q in tmp_path.iterdir()) == [s.tmp.name]
    s.abort()


def test_cli_run_cleans_stale_temps_and_scene_partials(cli, fast_play, tmp_path):
    dead = dead_pid()
    for name in (f".r.tmp-{dead}", f".r.partial-{dead}", f".r.tmp-{os.getppid()}"):
        (tmp_path / name).mkdir()
    code, _, err = cli(
        "run", "quickstart", "--no-render", "--no-progress", "--out", tmp_path / "r", *QS
    )
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [f".r.tmp-{os.getppid()}", "r"]


# -- the CLI: reproductions of issue 11 -----------------------------------------------------
def test_run_never_replaces_user_files(cli, fast_play, tmp_path):
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "thesis.txt").write_text("thesis")
    code, out, err = cli("run", "quickstart", "--no-render", "--no-progress", "--out", keep, *QS)
    assert code == 2 and one_line(err), err
    assert f"{keep}: holds thesis.txt, which is not part of a vegasim run directory" in err
    assert [p.name for p in keep.iterdir()] == ["thesis.txt"] and (
        keep / "thesis.txt"
    ).read_text() == "thesis"
    f = tmp_path / "f.txt"
    f.write_text("mine")
    code, _, err = cli("run", "quickstart", "--no-render", "--no-progress", "--out", f, *QS)
    assert code == 2 and one_line(err) and "exists and is a file" in err and f.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt", "keep"]  # no temporaries


def test_run_replaces_its_own_and_older_runs(cli, fast_play, tmp_path):
    r = tmp_path / "r"
    args = ("run", "quickstart", "--no-render", "--no-progress", *QS, "--out", r)
    assert cli(*args)[0] == 0
    assert json.loads((r / outdir.MARKER).read_text()) == {"vegasim_output": "run"}
    first = snapshot(r)
    code, _, err = cli(*args, "--seed", "3")
    assert code == 0, err
    assert snapshot(r) != first and json.loads((r / "summary.json").read_text())["seed"] == 3
    # A run directory from a vegasim before markers is replaced too.
    (r / outdir.MARKER).unlink()
    code, _, err = cli(*args)
    assert code == 0, err
    assert (r / outdir.MARKER).is_file()
    (tmp_path / "empty").mkdir()
    assert (
        cli("run", "quickstart", "--no-render", "--no-progress", *QS, "--out", tmp_path / "empty")[
            0
        ]
        == 0
    )


def test_run_on_a_full_disk_is_one_line_and_keeps_the_previous_run(
    cli, fast_play, tmp_path, monkeypatch
):
    from vegasim import player

    r = tmp_path / "r"
    args = ("run", "quickstart", "--no-render", "--no-progress", *QS, "--out", r)
    assert cli(*args)[0] == 0
    before = snapshot(r)
    real = player.write_json

    def full(path, data):
        if path.name == "summary.json":
            raise OSError(
                errno.ENOSPC, os.strerror(errno.ENOSPC)
            )  # as a write() raises it: no file name
        return real(path, data)

    monkeypatch.setattr(player, "write_json", full)
    code, _, err = cli(*args, "--seed", "4")
    assert code == 2 and one_line(err), err
    assert (
        err
        == f"vegasim run: error: {r}: cannot write the run directory (No space left on device)\n"
    )
    assert snapshot(r) == before and sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_run_on_a_read_only_disk_and_under_a_file(cli, fast_play, tmp_path, monkeypatch):
    (tmp_path / "f.txt").write_text("mine")
    code, _, err = cli(
        "run", "quickstart", "--no-render", "--no-progress", *QS, "--out", tmp_path / "f.txt" / "r"
    )
    assert code == 2 and one_line(err), err
    assert (
        f"{tmp_path / 'f.txt' / 'r'}: cannot write the run directory (a file is in the way of a folder: "
        in err
    )
    real_mkdir = Path.mkdir

    def ro(self, *a, **kw):
        if self.name.startswith(".r.tmp-"):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return real_mkdir(self, *a, **kw)

    monkeypatch.setattr(Path, "mkdir", ro)
    code, _, err = cli(
        "run", "quickstart", "--no-render", "--no-progress", *QS, "--out", tmp_path / "r"
    )
    assert code == 2 and one_line(err), err
    assert f"{tmp_path / 'r'}: cannot write the run directory (Read-only file system)" in err


def test_run_into_an_unwritable_system_folder(cli, fast_play):
    """/sys refuses new folders even to root (EPERM or EACCES): a real refusal, not a mock."""
    if not Path("/sys").is_dir():
        pytest.skip("no /sys here")
    try:
        os.mkdir("/sys/vegasim-probe")
    except OSError:
        pass
    else:
        os.rmdir("/sys/vegasim-probe")
        pytest.skip("/sys is writable here")
    code, _, err = cli(
        "run", "quickstart", "--no-render", "--no-progress", *QS, "--out", "/sys/vegasim-run"
    )
    assert (
        code == 2 and one_line(err) and "/sys/vegasim-run: cannot write the run directory" in err
    ), err


def test_folder_or_binary_where_a_file_belongs(cli, tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    code, _, err = cli("run", d)
    assert code == 2 and one_line(err) and f"{d}: is a folder, not a scenario file" in err, err
    code, _, err = cli("render", tmp_path / "x.ply", "--cameras", d, "--out", tmp_path / "v")
    assert code == 2 and one_line(err) and f"{d}: is a folder, not a cameras.json file" in err, err
    binary = tmp_path / "m.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    for csv in (d, binary):
        code, _, err = cli("calibrate", csv, "--device", "x", "--out", tmp_path / "p.toml")
        assert code == 2 and one_line(err) and f"{csv}: " in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "m.csv"]


def _measurements(tmp_path: Path) -> Path:
    p = tmp_path / "meas.csv"
    p.write_text(
        "task,processor,gaussians,latency_ms\n"
        + "".join(f"hash,cpu,{i * 1000},{i}\n" for i in range(1, 7))
    )
    return p


def test_calibrate_out_is_never_a_folder_or_a_foreign_file(cli, tmp_path):
    m = _measurements(tmp_path)
    d = tmp_path / "d"
    d.mkdir()
    code, _, err = cli("calibrate", m, "--device", "x", "--out", d)
    assert code == 2 and one_line(err) and f"{d}: is a folder" in err, err
    assert list(d.iterdir()) == [] and not (tmp_path / "d.tmp").exists()  # the leftover
    mine = tmp_path / "mine.toml"
    mine.write_text('name = "hand-written"\n')
    code, _, err = cli("calibrate", m, "--device", "x", "--out", mine)
    assert (
        code == 2 and one_line(err) and "not a device profile written by vegasim calibrate" in err
    )
    assert mine.read_text() == 'name = "hand-written"\n'
    out = tmp_path / "p.toml"
    assert cli("calibrate", m, "--device", "x", "--out", out)[0] == 0
    assert cli("calibrate", m, "--device", "y", "--out", out)[0] == 0  # its own output: replaced
    assert 'name = "y"' in out.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "meas.csv", "mine.toml", "p.toml"]


def test_write_file_failure_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "report.html"
    p.write_text("old")
    real = os.replace

    def full(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(src))

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(
        UserError, match=r"report\.html: cannot write the report \(No space left on device\)"
    ):
        outdir.write_file(p, "new", what="report")
    monkeypatch.setattr(os, "replace", real)
    assert p.read_text() == "old" and [q.name for q in tmp_path.iterdir()] == ["report.html"]


def test_render_output_errors_are_one_line(cli, tmp_path, monkeypatch):
    from vegasim.camera import write_cameras_json

    _toy_scene(tmp_path)
    write_cameras_json(
        tmp_path / "c.json", [Camera.look_at((0, 0, -4), (0, 0, 0), width=32, height=24)]
    )
    (tmp_path / "v.png").write_bytes(b"earlier image")
    (tmp_path / "f.txt").write_text("x")
    args = (
        "render",
        tmp_path / "toy.ply",
        "--cameras",
        tmp_path / "c.json",
        "--backend",
        "oracle",
        "--out",
    )
    code, _, err = cli(*args, tmp_path / "f.txt" / "v")
    assert (
        code == 2
        and one_line(err)
        and "f.txt: cannot write the output folder (a file is in the way" in err
    ), err
    real = os.replace

    def full(src, dst):
        if str(dst).endswith(".png"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(src))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", full)
    code, _, err = cli(*args, tmp_path / "v")
    assert code == 2 and one_line(err), err
    assert f"{tmp_path / 'v.png'}: cannot write the image (No space left on device)" in err
    assert (tmp_path / "v.png").read_bytes() == b"earlier image"
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]


def test_scene_export_on_a_full_disk_keeps_the_previous_export(cli, tmp_path, monkeypatch):
    from vegasim.scene import ply

    scen = _toy_scene(tmp_path)
    out = tmp_path / "exp"
    assert cli("scene", scen, "--out", out, "--frames", "0:2")[0] == 0
    before = snapshot(out)
    real = ply.write_ply
    calls = {"n": 0}

    def full(path, g, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, g, **kw)

    monkeypatch.setattr(ply, "write_ply", full)
    code, _, err = cli("scene", scen, "--out", out, "--frames", "0:3", "--force")
    assert code == 2 and "Traceback" not in err, err  # (after the progress bar)
    assert (
        err.splitlines()[-1]
        == f"vegasim scene: error: {out}: cannot write the scene export (No space left on device: frame_00001.ply)"
    )
    assert snapshot(out) == before and sorted(p.name for p in tmp_path.iterdir()) == [
        "exp",
        "toy.ply",
        "toy.toml",
    ]


def _toy_scene(folder: Path) -> Path:
    import numpy as np

    from vegasim.gaussians import Gaussians
    from vegasim.scene.ply import write_ply

    rng = np.random.default_rng(0)
    n = 12
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ids = np.repeat([0, 1], 6).astype(np.int32)
    write_ply(
        folder / "toy.ply",
        Gaussians(
            rng.normal(size=(n, 3)),
            q,
            np.full((n, 3), 0.05),
            rng.uniform(0.2, 0.9, n),
            rng.normal(size=(n, 16, 3)) * 0.1,
            ids,
        ),
    )
    toml = folder / "toy.toml"
    toml.write_text(
        '[scene]\nsource = "ply-motion"\npath = "toy.ply"\nfps = 10\nduration_s = 0.3\n'
        "[render]\nwidth = 32\nheight = 24\n"
    )
    return toml


def test_scene_export_refuses_other_kinds_even_with_force(cli, tmp_path):
    scen = _toy_scene(tmp_path)
    run = make_run(tmp_path / "run")
    code, _, err = cli("scene", scen, "--out", run, "--force")
    assert (
        code == 2 and one_line(err) and "holds a vegasim run directory, not a scene export" in err
    )
    assert (run / "summary.json").is_file()


def test_compare_and_demo_refuse_a_folder_that_is_not_a_report(cli, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.html").write_text("<p>my own report</p>")
    for args in (["compare", "quickstart", "--policies", "vega", "--no-render"], ["demo"]):
        code, _, err = cli(*args, "--out", mine, "--no-progress")
        assert code == 2 and one_line(err), err
        assert "is not a vegasim comparison report" in err
    assert [p.name for p in mine.iterdir()] == ["report.html"]
    assert (mine / "report.html").read_text() == "<p>my own report</p>"


def test_report_is_written_into_a_marked_folder_atomically(tmp_path, monkeypatch):
    """Where the report's files go and what a failure leaves; the figures themselves are
    stand-ins here (tests/test_report.py checks the real ones)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vegasim.report import images, plots, timeline
    from vegasim.report.compare import build_report

    def tiny_figure(*a, **kw):
        return plt.figure(figsize=(1, 1), dpi=20)

    for mod, names in (
        (
            plots,
            (
                "fig_fps_deadlines",
                "fig_latency",
                "fig_object_states",
                "fig_quality_over_time",
                "fig_utilisation",
            ),
        ),
        (timeline, ("fig_gantt",)),
        (images, ("fig_image_grid",)),
    ):
        for name in names:
            monkeypatch.setattr(mod, name, tiny_figure)
    runs = [make_report_run(tmp_path / "runs" / "vega", "vega")]
    out = tmp_path / "rep"
    res = build_report(runs, out)
    assert (
        (out / outdir.MARKER).is_file() and res.html == out / "report.html" and res.html.is_file()
    )
    assert res.figures and all(f.parent == out / "figures" and f.is_file() for f in res.figures)
    assert sorted(p.name for p in out.iterdir()) == [
        outdir.MARKER,
        "figures",
        "object_choices.csv",
        "report.html",
        "report.md",
    ]
    before = snapshot(out)
    from vegasim.report import write

    def full(fig, path):  # the first figure hits a full disk
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(write, "save_figure", full)
    with pytest.raises(
        UserError,
        match=r"rep: cannot write the comparison report \(No space left on device: "
        r"figures/\w+\.png\)",
    ):
        build_report(runs, out)
    assert snapshot(out) == before and sorted(p.name for p in out.iterdir()) == sorted(
        [outdir.MARKER, "figures", "object_choices.csv", "report.html", "report.md"]
    )


def make_report_run(folder: Path, policy: str) -> Path:
    from _report_runs import make_run as report_run

    return report_run(folder, policy=policy, frames=8, images=False)


# -- encode --out ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from test_encoder import write_tiny_scenario

    return write_tiny_scenario(tmp_path_factory.mktemp("tiny"))


FAST = ["--no-progress", "--set", "encoder.dynamicity=displacement"]


def test_encode_out_refuses_a_folder_that_is_not_a_stream(cli, tiny, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.txt").write_text("thesis")
    for extra in ([], ["--force"]):
        code, _, err = cli("encode", tiny, "--out", mine, *FAST, *extra)
        assert code == 2 and one_line(err), err
        assert "holds thesis.txt, which is not part of a vegasim stream" in err
    assert [p.name for p in mine.iterdir()] == ["thesis.txt"]
    (tmp_path / "f.txt").write_text("x")
    code, _, err = cli("encode", tiny, "--out", tmp_path / "f.txt", *FAST, "--force")
    assert code == 2 and "exists and is a file" in err and (tmp_path / "f.txt").read_text() == "x"


@pytest.mark.slow
def test_encode_out_replaces_streams_only(cli, tiny, tmp_path):
    """Encodes the tiny scene twice (a few seconds each)."""
    s = tmp_path / "s"
    s.mkdir()  # an empty folder is fine
    code, _, err = cli("encode", tiny, "--out", s, *FAST)
    assert code == 0, err
    assert json.loads((s / outdir.MARKER).read_text()) == {"vegasim_output": "stream"}
    assert cli("stream", "verify", s)[0] == 0
    code, _, err = cli("encode", tiny, "--out", s, *FAST, "--set", "encoder.key_iters=3")
    assert code == 2 and "holds a different stream (use --force" in err
    (s / outdir.MARKER).unlink()  # a stream from before markers is still a stream
    code, _, err = cli("encode", tiny, "--out", s, *FAST, "--set", "encoder.key_iters=3", "--force")
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]
