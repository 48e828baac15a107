"""vegasim sweep: grids and bad values, the task graph on Dask (a local cluster, a separately
started scheduler and workers, a worker killed mid-sweep), failed cells as rows, resumption,
and the same table whatever the number of workers."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest
from test_run import TINY  # the tiny quickstart encode: one cached stream per session

from vegasim.errors import UserError
from vegasim.sweep import build_grid, parse_axis, read_grid_file, split_values, sweep
from vegasim.sweep.results import comparable

POLICIES = parse_axis("player.policy=vega,random")
CONFIGS = parse_axis("device.config=cpu,cpu+gpu+npu")


@pytest.fixture(scope="module")
def tiny_stream():
    from vegasim.player import open_stream
    from vegasim.scenario import load_scenario

    return open_stream(load_scenario("quickstart", TINY))


@pytest.fixture(scope="module")
def reference(tiny_stream, tmp_path_factory):
    """POLICIES x CONFIGS, timeline-only, in this process: the table every other way must give."""
    return sweep(
        "quickstart",
        tmp_path_factory.mktemp("ref") / "sw",
        axes=[POLICIES, CONFIGS],
        overrides=TINY,
        render=False,
        in_process=True,
    )


def _sets(over: dict) -> list[str]:
    out = []
    for k, v in over.items():
        out += ["--set", f"{k}={json.dumps(v) if isinstance(v, str) else v}"]
    return out


# -- grids --------------------------------------------------------------------------------
def test_values_split_and_take_their_keys_types():
    assert split_values("vega, random,all") == ["vega", "random", "all"]
    assert split_values('{a = 1, b = [2, 3]},{},"x,y"') == ["{a = 1, b = [2, 3]}", "{}", '"x,y"']
    a = parse_axis("player.target_fps=30,60.5")
    assert a.keys == ("player.target_fps",) and a.points == ((30,), (60.5,))
    g = build_grid("quickstart", axes=[a, POLICIES], seeds=2)
    assert g.keys == ("player.target_fps", "player.policy", "seed")
    assert [c.overrides() for c in g.cells[:3]] == [
        {"player.target_fps": 30.0, "player.policy": "vega", "seed": 0},
        {"player.target_fps": 30.0, "player.policy": "vega", "seed": 1},
        {"player.target_fps": 30.0, "player.policy": "random", "seed": 0},
    ]
    assert isinstance(g.cells[0].values[0][1], float)  # the key's own type, not the int given
    assert len(g.cells) == 8 and len({c.name for c in g.cells}) == 8
    assert [s.player.target_fps for s in g.scenarios[::4]] == [30.0, 60.5]


def test_grid_file_with_zipped_axes(tmp_path):
    f = tmp_path / "grid.toml"
    f.write_text(
        'seeds = 2\n[set]\n"scene.frames" = 12\n[axes]\ndevice.name = ["galaxy-s24", "galaxy-s25"]\n'
        '[[zip]]\n"player.policy" = ["vega", "critical"]\n'
        '"player.policy_params" = [{}, {error_weight = 0.5}]\n'
    )
    axes, fixed, seeds, vary = read_grid_file(f)
    assert fixed == {"scene.frames": 12} and seeds == 2 and vary is None
    g = build_grid("quickstart", axes=axes, overrides=fixed, seeds=seeds)
    assert (
        g.keys == ("device.name", "player.policy", "player.policy_params", "seed")
        and len(g.cells) == 8
    )
    pairs = {(s.player.policy, json.dumps(s.player.policy_params)) for s in g.scenarios}
    assert pairs == {("vega", "{}"), ("critical", '{"error_weight": 0.5}')}  # zipped, not crossed
    assert all(s.scene.frames == 12 for s in g.scenarios)


@pytest.mark.parametrize(
    "args, msg",
    [
        (
            ["--grid", "player.target_fps=30,fast"],
            "--grid player.target_fps: value 'fast' is not valid: "
            "player.target_fps: Input should be a valid number",
        ),
        (
            ["--grid", "player.policy=vega,nope"],
            "--grid player.policy: value 'nope' is not valid: unknown policy 'nope'",
        ),
        (
            ["--grid", "player.polcy=vega"],
            "--grid player.polcy: value 'vega' is not valid: player.polcy: unknown key",
        ),
        (
            ["--grid", "device.config=cpu,npu"],
            "--grid device.config: value 'npu' is not valid: device.config",
        ),
        (
            ["--grid", "viewpoint.trace=traces/none.csv"],
            "--grid viewpoint.trace: value 'traces/none.csv' is not valid: "
            "file not found: traces/none.csv",
        ),
        (["--grid", "player.policy"], "--grid: expected KEY=V1,V2,..., got 'player.policy'"),
        (
            ["--grid", "player.policy=vega,,all"],
            "--grid player.policy: value '' is not valid: unknown policy ''",
        ),
        (["--grid", "seed=1,2", "--seeds", "2"], "--seeds: seed is a grid axis"),
        (
            ["--grid", "player.policy=vega", "--grid", "player.policy=all"],
            "player.policy: the key is in two axes",
        ),
        (["--grid", "player.policy=vega", "--workers", "0"], "--workers: must be at least 1"),
        (
            ["--grid", "player.policy=vega", "--in-process", "--workers", "2"],
            "--workers: sizes the local cluster only",
        ),
        (
            ["--grid", "player.policy=vega", "--in-process", "--scheduler", "tcp://x:1"],
            "--in-process: runs without Dask",
        ),
    ],
)
def test_bad_grids_are_one_line_before_anything_runs(cli, tmp_path, args, msg):
    out = tmp_path / "sw"
    code, stdout, err = cli("sweep", "quickstart", "--out", out, *args)
    assert code == 2 and msg in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    "text, msg",
    [
        (
            '[axes]\n"player.policy" = "vega"\n',
            "axes.player.policy: must be a non-empty array of values",
        ),
        (
            '[[zip]]\n"player.policy" = ["vega", "all"]\n"seed" = [1]\n',
            "[[zip]] 1: zipped keys need as many values each (player.policy has 2, seed has 1)",
        ),
        ("seeds = 0\n", "seeds: seeds must be a positive integer"),
        ("[axis]\n", "unknown key 'axis'"),
        ("[axes\n", "not valid TOML"),
    ],
)
def test_bad_grid_files(cli, tmp_path, text, msg):
    f = tmp_path / "g.toml"
    f.write_text(text)
    code, _, err = cli("sweep", "quickstart", "--grid-file", f, "--out", tmp_path / "sw")
    assert code == 2 and msg in err and err.count("\n") == 1, err


# -- storage ------------------------------------------------------------------------------
class _OneWorker:
    """A client whose one worker runs in this process with its own environment."""

    def __init__(self, env: dict[str, str]):
        self.env = env

    def run(self, fn, *args, on_error="raise"):
        old = {k: os.environ.get(k) for k in self.env}
        os.environ.update(self.env)
        try:
            return {"tcp://10.0.0.7:4001": fn(*args)}
        finally:
            for k, v in old.items():
                os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)

    def scheduler_info(self, n_workers=-1):
        return {"workers": {"tcp://10.0.0.7:4001": {"nthreads": 2}}}


def test_a_worker_on_another_cache_is_named(tmp_path):
    from vegasim.sweep.storage import check_storage, threads_per_worker

    views = check_storage(_OneWorker({}), tmp_path / "sw")
    assert [v.address for v in views] == ["tcp://10.0.0.7:4001"] and views[0].nthreads == 2
    assert threads_per_worker(views) == {"tcp://10.0.0.7:4001": max(1, views[0].cores // 2)}
    with pytest.raises(UserError) as e:
        check_storage(_OneWorker({"VEGASIM_CACHE": str(tmp_path / "elsewhere")}), tmp_path / "sw")
    text = str(e.value)
    assert text.startswith("worker tcp://10.0.0.7:4001 on ") and "does not see the cache" in text
    assert str(tmp_path / "elsewhere") in text and "VEGASIM_CACHE" in text
    assert [p.name for p in (tmp_path / "sw").iterdir()] == []  # the tokens are removed


# -- sweeps -------------------------------------------------------------------------------
def test_in_process_sweep_writes_the_table(reference):
    out = reference.parquet.parent
    assert (reference.ran, reference.reused, reference.failed, reference.streams) == (4, 0, 0, 1)
    df = pd.read_parquet(out / "results.parquet")
    assert df.equals(reference.table)
    assert list(df.columns[:7]) == [
        "player.policy",
        "device.config",
        "seed",
        "cell",
        "run_dir",
        "status",
        "error",
    ]
    assert list(df["player.policy"]) == ["vega", "vega", "random", "random"]  # grid order
    assert list(df["device.config"]) == ["cpu", "cpu+gpu+npu"] * 2 and (df.status == "ok").all()
    for _, row in df.iterrows():  # every scalar of each run's summary.json, nested ones dotted
        s = json.loads((out / row.run_dir / "summary.json").read_text())
        assert row.policy == s["policy"] == row["player.policy"] and row.fps == s["fps"]
        assert (
            row["utilisation.cpu"] == s["utilisation"]["cpu"]
            and row["wall.wall_total_s"] == s["wall"]["wall_total_s"]
        )
        assert (out / row.run_dir / "run-key.txt").is_file()
    assert df.groupby("player.policy").fps.describe().shape[0] == 2
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(df.columns) and len(csv) == 4


def test_cli_sweep_reuses_finished_cells(reference, cli):
    out = reference.parquet.parent
    code, stdout, err = cli(
        "sweep",
        "quickstart",
        *_sets(TINY),
        "--grid",
        "player.policy=vega,random",
        "--grid",
        "device.config=cpu,cpu+gpu+npu",
        "--no-render",
        "--out",
        out,
    )
    assert code == 0, err
    assert (
        "4 cell(s): 0 run now, 4 reused, 0 failed; 0 stream task(s)" in stdout
        and "results: " in stdout
    )
    assert pd.read_parquet(out / "results.parquet").equals(reference.table)


def test_report_of_a_sweep(reference, cli):
    out = reference.parquet.parent
    code, stdout, err = cli("report", out, "--policies", "vega,random")
    assert code == 0, err
    assert "4 run(s)" in stdout and (out / "report.html").is_file() and (out / "figures").is_dir()
    md = (out / "report.md").read_text()
    assert "From the sweep in" in md and "timeline-only" in md
    code, _, err = cli("report", out, "--policies", "nope")
    assert (
        code == 2
        and "--policies: policy 'nope' has no finished run here (policies: random, vega)" in err
    )
    code, _, err = cli(
        "sweep",
        "quickstart",
        *_sets(TINY),
        "--grid",
        "player.policy=vega,random",  # still a sweep
        "--grid",
        "device.config=cpu,cpu+gpu+npu",
        "--no-render",
        "--in-process",
        "--out",
        out,
    )
    assert code == 0, err


def test_a_folder_of_other_files_is_refused(cli, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    code, _, err = cli("sweep", "quickstart", "--grid", "player.policy=vega", "--out", tmp_path)
    assert code == 2 and "holds notes.txt" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_local_cluster_gives_the_in_process_table(reference, tmp_path):
    seen = []
    b = sweep(
        "quickstart",
        tmp_path / "b",
        axes=[POLICIES, CONFIGS],
        overrides=TINY,
        render=False,
        workers=2,
        on_start=seen.append,
    )
    assert (
        b.workers == 2
        and b.ran == 4
        and "2 worker(s) at tcp://127.0.0.1:" in seen[0]
        and "dashboard" in seen[0]
    )
    a, b = comparable(reference.table), comparable(b.table)
    assert a.to_csv(index=False) == b.to_csv(
        index=False
    )  # byte for byte but the wall-clock columns
    assert "wall.wall_total_s" not in a.columns and "fps" in a.columns and a.equals(b)


def test_a_cell_that_raises_is_a_failed_row(tiny_stream, cli, tmp_path):
    bad = tmp_path / "bad-trace.csv"
    bad.write_text("time_s,px\nnot,numbers\n")
    out = tmp_path / "sw"
    code, stdout, err = cli(
        "sweep",
        "quickstart",
        *_sets(TINY),
        "--grid",
        f"viewpoint.trace=,{bad}",
        "--grid",
        "player.policy=vega",
        "--no-render",
        "--in-process",
        "--out",
        out,
    )
    assert code == 1, err  # one cell failed
    df = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert list(df.status) == ["ok", "failed"]
    failed = df[df.status == "failed"]
    assert all(str(bad) in e or "bad-trace.csv" in e for e in failed.error), list(failed.error)
    assert all("\n" not in e for e in failed.error) and (df[df.status == "ok"].error == "").all()
    assert failed.fps.eq("").all()  # no summary for a failed run
    assert "vegasim sweep: failed:" in err and sorted(
        p.stem for p in (out / "failed").iterdir()
    ) == sorted(failed.cell)
    assert "Traceback" in (out / "failed" / f"{failed.cell.iloc[0]}.txt").read_text()


def test_an_interrupted_sweep_resumes(reference, tmp_path, monkeypatch):
    from vegasim.sweep import exec as ex
    from vegasim.sweep.graph import KEY_FILE

    kw = dict(axes=[POLICIES, CONFIGS], overrides=TINY, render=False, in_process=True)
    ref = reference.table
    calls = []
    real = ex.run_cell

    def interrupted(task, stream):
        calls.append(task.cell.index)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task, stream)

    monkeypatch.setattr(ex, "run_cell", interrupted)
    out = tmp_path / "sw"
    with pytest.raises(KeyboardInterrupt):
        sweep("quickstart", out, **kw)
    monkeypatch.setattr(ex, "run_cell", real)
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 2 and not (out / "results.parquet").exists()
    # One of the two as a run killed after its rename but before its key: not finished.
    (runs[1] / KEY_FILE).unlink()
    kept = (runs[0] / "summary.json").stat().st_mtime_ns
    res = sweep("quickstart", out, **kw)
    assert (res.ran, res.reused, res.failed) == (3, 1, 0)
    assert (runs[0] / "summary.json").stat().st_mtime_ns == kept  # reused as it was
    assert comparable(res.table).equals(comparable(ref))


# -- a separately started cluster (slow) ---------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str) -> list[str]:
    return [sys.executable, "-m", "distributed.cli.dask_" + args[0], *args[1:]]


@pytest.fixture
def dask_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes (no nanny: a SIGKILL is a lost
    worker) on 127.0.0.1; always torn down."""
    from distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    logs = tmp_path / "dask-logs"
    logs.mkdir()
    procs: dict[str, subprocess.Popen] = {}

    def start(name: str, cmd: list[str]) -> None:
        with open(logs / f"{name}.log", "w") as f:
            procs[name] = subprocess.Popen(
                cmd, env=env, stdout=f, stderr=subprocess.STDOUT, cwd=tmp_path
            )

    try:
        start(
            "scheduler",
            _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"),
        )
        for i in range(2):
            start(
                f"worker{i}",
                _dask(
                    "worker",
                    addr,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    f"w{i}",
                ),
            )
        client = Client(addr, timeout="60s")
        client.wait_for_workers(2, timeout=90)
        yield addr, client, procs
        client.close()
    finally:
        for name, p in procs.items():  # workers killed outright, the scheduler asked first
            if p.poll() is None:
                p.kill() if name != "scheduler" else p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_nothing(tiny_stream, cli, tmp_path, dask_cluster):
    addr, client, procs = dask_cluster
    grid = dict(
        axes=[parse_axis("player.policy=vega,random,all,critical"), CONFIGS],
        overrides=TINY,
        render=False,
        scheduler=addr,
    )
    victim = procs["worker1"]
    addr_of = {w["name"]: a for a, w in client.scheduler_info(n_workers=-1)["workers"].items()}
    assert client.run(os.getpid)[addr_of["w1"]] == victim.pid
    box: dict = {}
    th = threading.Thread(
        target=lambda: box.update(res=sweep("quickstart", tmp_path / "a", **grid))
    )
    th.start()
    killed = False
    deadline = time.monotonic() + 120
    while th.is_alive() and time.monotonic() < deadline and not killed:
        if any(str(k).startswith("run-") for k in client.processing().get(addr_of["w1"], ())):
            os.kill(victim.pid, signal.SIGKILL)
            killed = True
        time.sleep(0.02)
    th.join(timeout=300)
    assert killed, "worker w1 never got a run to kill it in"
    res = box["res"]
    assert (res.failed, len(res.table)) == (0, 8) and (res.table.status == "ok").all()
    # The same grid on the one worker left, into a fresh folder: the same table.
    one = sweep("quickstart", tmp_path / "b", **grid)
    assert one.workers == 1 and one.ran == 8
    assert comparable(one.table).equals(comparable(res.table))
    # And through the command line: everything finished is reused (no task is submitted).
    code, stdout, err = cli(
        "sweep",
        "quickstart",
        *_sets(TINY),
        "--grid",
        "player.policy=vega,random,all,critical",
        "--grid",
        "device.config=cpu,cpu+gpu+npu",
        "--no-render",
        "--scheduler",
        addr,
        "--out",
        tmp_path / "a",
    )
    assert code == 0 and "0 run now, 8 reused" in stdout, err
    assert pd.read_parquet(tmp_path / "a" / "results.parquet").equals(res.table)


@pytest.mark.slow
def test_a_killed_scheduler_stops_the_sweep_and_it_resumes(tiny_stream, tmp_path, dask_cluster):
    addr, client, procs = dask_cluster
    kw = dict(
        axes=[parse_axis("player.policy=vega,random,all,critical"), CONFIGS],
        overrides=TINY,
        render=False,
    )
    out = tmp_path / "sw"
    box: dict = {}

    def go():
        try:
            sweep("quickstart", out, scheduler=addr, **kw)
        except UserError as e:
            box["error"] = str(e)

    th = threading.Thread(target=go)
    th.start()
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not list(out.glob("runs/*/run-key.txt")):
        time.sleep(0.05)
    procs["scheduler"].kill()
    th.join(timeout=120)
    assert (
        not th.is_alive() and "lost the scheduler" in box.get("error", "") and addr in box["error"]
    ), box
    done = len(list(out.glob("runs/*/run-key.txt")))
    assert 1 <= done < 8 and not (out / "results.parquet").exists()
    res = sweep("quickstart", out, in_process=True, **kw)  # started again: only the rest is run
    assert (res.reused, res.ran, res.failed) == (done, 8 - done, 0)


@pytest.mark.slow
def test_no_scheduler_there_is_one_line(cli, tmp_path):
    code, _, err = cli(
        "sweep",
        "quickstart",
        "--grid",
        "player.policy=vega",
        "--no-render",
        "--scheduler",
        f"tcp://127.0.0.1:{_free_port()}",
        "--out",
        tmp_path / "sw",
    )
    assert code == 2 and "cannot connect to the scheduler" in err and err.count("\n") == 1, err


def test_task_threads_cap_the_encoders_training_threads(monkeypatch):
    from vegasim._jit import num_threads
    from vegasim.codec.colour_train import default_threads
    from vegasim.sweep.exec import task_threads

    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(16)))
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before = num_threads()
    assert default_threads() == 16
    with task_threads(3):
        assert default_threads() == 3 and os.environ["OMP_NUM_THREADS"] == "3"
        import numba

        assert num_threads() == min(3, numba.config.NUMBA_NUM_THREADS)
    assert "OMP_NUM_THREADS" not in os.environ and num_threads() == before


@pytest.mark.slow
def test_two_sweeps_building_one_stream_at_once(tmp_path):
    """Two sweeps on one fresh cache at the same moment: both encode the same stream, one
    rename wins, the other discards its copy; both tables are complete and alike."""
    env = {**os.environ, "VEGASIM_CACHE": str(tmp_path / "cache")}
    cmd = [
        sys.executable,
        "-m",
        "vegasim",
        "sweep",
        "quickstart",
        *_sets(TINY),
        "--grid",
        "player.policy=vega,random",
        "--no-render",
        "--in-process",
        "--no-progress",
    ]
    procs = [
        subprocess.Popen(
            cmd + ["--out", str(tmp_path / f"sw{i}")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    streams = [p.name for p in (tmp_path / "cache" / "streams").iterdir()]
    assert len(streams) == 1 and not streams[0].startswith("."), streams
    a, b = (pd.read_parquet(tmp_path / f"sw{i}" / "results.parquet") for i in range(2))
    assert (a.status == "ok").all() and comparable(a).equals(comparable(b))


# -- seeds per stage ------------------------------------------------------------------------
def test_seeds_per_stage():
    from vegasim.codec.encoder import stream_key
    from vegasim.report.grid import plan_grid
    from vegasim.scenario import load_scenario
    from vegasim.scene import build_scene
    from vegasim.sweep.graph import stream_identity

    old = load_scenario("quickstart", {**TINY, "seed": 7})  # an older file: one seed for all three
    assert (old.seed, old.scene_seed, old.encoder_seed) == (7, 7, 7)
    scene = build_scene(old)
    pinned = old.with_overrides({"encoder.seed": 7, "scene.seed": 7})
    assert stream_key(pinned, build_scene(pinned), "vega") == stream_key(
        old, scene, "vega"
    )  # caches stay valid
    run_only = pinned.with_overrides({"seed": 8})
    assert stream_key(run_only, build_scene(run_only), "vega") == stream_key(old, scene, "vega")
    enc = pinned.with_overrides({"encoder.seed": 8})
    assert stream_key(enc, build_scene(enc), "vega") != stream_key(old, scene, "vega")
    sc8 = pinned.with_overrides({"scene.seed": 8})
    assert build_scene(sc8).content_hash() != scene.content_hash()
    # --seeds varies the run alone by default: one stream for every replicate.
    g = build_grid("quickstart", axes=[POLICIES], overrides=TINY, seeds=3)
    assert (
        g.keys == ("player.policy", "seed")
        and len({stream_identity(s, "vega") for s in g.scenarios}) == 1
    )
    assert {(s.scene_seed, s.encoder_seed) for s in g.scenarios} == {(0, 0)} and {
        s.seed for s in g.scenarios
    } == {0, 1, 2}
    g = build_grid("quickstart", axes=[POLICIES], overrides=TINY, seeds=3, vary_seeds="stream")
    assert g.keys == ("player.policy", "seed", "encoder.seed")
    assert len({stream_identity(s, "vega") for s in g.scenarios}) == 3 and {
        s.scene_seed for s in g.scenarios
    } == {0}
    g = build_grid("quickstart", axes=[POLICIES], overrides=TINY, seeds=2, vary_seeds="scene")
    assert {(s.seed, s.encoder_seed, s.scene_seed) for s in g.scenarios} == {(0, 0, 0), (1, 1, 1)}
    with pytest.raises(UserError, match="--vary-seeds: encoder.seed is a grid axis"):
        build_grid(
            "quickstart", axes=[parse_axis("encoder.seed=1,2")], seeds=2, vary_seeds="stream"
        )
    # vegasim compare --seeds follows the same rule.
    plan = plan_grid("quickstart", policies=["vega"], seeds=3, overrides=dict(TINY))
    assert {s.seed for s in plan.scenarios} == {0, 1, 2} and {
        s.encoder_seed for s in plan.scenarios
    } == {0}
    from vegasim.sweep.compare import seeds_note

    note = seeds_note(plan.scenarios)
    assert "vary the run's seed (0..2" in note and "encoder seed 0" in note
    g = build_grid("quickstart", axes=[POLICIES], overrides=TINY, seeds=2, vary_seeds="stream")
    assert "and the encoder's (0..1: a stream each); scene seed 0" in seeds_note(g.scenarios)
    assert seeds_note(plan.scenarios[:1]) == ""


# -- vegasim compare on the sweep engine ----------------------------------------------------
def test_compare_runs_its_grid_as_a_sweep(tiny_stream, tmp_path, monkeypatch):
    """compare's cells go through the sweep (in process here): its run directories keep
    their names, the first replicate saves the image grid's frames, finished runs are reused,
    an incomplete one and one whose key changed run again, results.parquet is written."""
    import vegasim.report.compare as RC
    import vegasim.run
    from vegasim.report.compare import ReportResult
    from vegasim.sweep.compare import compare

    calls, reported = [], []

    def fake_run(sc, *, out, render, progress, save_frames, stream):
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps({"policy": sc.player.policy, "fps": 30.0}))
        for n in ("frames.csv", "objects.csv", "trace.json"):
            (out / n).write_text("")
        if save_frames:
            (out / "frames").mkdir(exist_ok=True)
            (out / "frames" / f"{save_frames[0]:05d}-render.png").write_bytes(b"")
        calls.append((sc.player.policy, sc.seed, tuple(save_frames or ())))

    def fake_report(run_dirs, out, *, labels, about, **kw):
        reported.append(([d.name for d in run_dirs], labels, about))
        return ReportResult(out / "report.html", out / "report.md", (), tuple(run_dirs))

    monkeypatch.setattr(vegasim.run, "run_scenario", fake_run)
    monkeypatch.setattr(RC, "build_report", fake_report)
    kw = dict(policies=["vega,random"], seeds=2, overrides=dict(TINY), in_process=True)
    r1 = compare("quickstart", tmp_path, **kw)
    assert (r1.ran, r1.reused, r1.failed) == (4, 0, 0)
    names = [
        "vega-galaxy-s24-cpu+gpu+npu-seed0",
        "random-galaxy-s24-cpu+gpu+npu-seed0",
        "vega-galaxy-s24-cpu+gpu+npu-seed1",
        "random-galaxy-s24-cpu+gpu+npu-seed1",
    ]
    assert reported[-1][0] == names and [lb["seed"] for lb in reported[-1][1]] == [0, 0, 1, 1]
    assert [c[:2] for c in calls] == [("vega", 0), ("random", 0), ("vega", 1), ("random", 1)]
    assert calls[0][2] == (2, 4) and calls[2][2] == ()  # 40% and 80% of 6 frames; replicate 0
    assert "vary the run's seed (0..1" in reported[-1][2] and "encoder seed 0" in reported[-1][2]
    df = pd.read_parquet(tmp_path / "results.parquet")
    assert list(df.cell) == names and list(df.columns[:4]) == [
        "seed",
        "device.name",
        "device.config",
        "player.policy",
    ]
    r2 = compare("quickstart", tmp_path, **kw)
    assert (r2.ran, r2.reused) == (0, 4) and len(calls) == 4
    (tmp_path / "runs" / names[1] / "objects.csv").unlink()  # an incomplete run is run again
    r3 = compare("quickstart", tmp_path, **kw)
    assert (r3.ran, r3.reused) == (1, 3) and calls[-1][:2] == ("random", 0)
    kw["overrides"] = {**TINY, "player.safety_margin": 0.2}  # a changed key is a new run
    assert compare("quickstart", tmp_path, **{**kw, "seeds": 1}).ran == 2


def test_compare_failed_runs_are_counted_and_all_failed_is_one_line(
    tiny_stream, tmp_path, monkeypatch
):
    import vegasim.run
    from vegasim.sweep.compare import compare

    def broken(sc, **kw):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(vegasim.run, "run_scenario", broken)
    with pytest.raises(UserError, match=r"every run failed \(1\); the first, vega-galaxy-s24"):
        compare("quickstart", tmp_path, policies=["vega"], overrides=dict(TINY), in_process=True)


def test_compare_cli_passes_the_sweep_options_and_exits_with_the_failures(
    cli, tmp_path, monkeypatch
):
    import vegasim.sweep.compare as SC
    from vegasim.report.compare import ReportResult

    seen = {}

    def fake(scenario, out, **kw):
        seen.update(kw)
        return ReportResult(
            tmp_path / "report.html", tmp_path / "report.md", (), (), 3, 0, 1.0, 1, ("c1: boom",)
        )

    monkeypatch.setattr(SC, "compare", fake)
    code, out, err = cli(
        "compare", "quickstart", "--policies", "vega", "--seeds", "2", "--vary-seeds", "stream",
        "--workers", "3", "--out", tmp_path, "--no-progress",
    )  # fmt: skip
    assert code == 1 and "vegasim compare: failed: c1: boom" in err
    assert (seen["vary_seeds"], seen["workers"], seen["scheduler"], seen["in_process"]) == (
        "stream",
        3,
        None,
        False,
    )


def test_a_dashboard_is_named_only_where_something_answers():
    """A scheduler started with --no-dashboard still lists the default port among its
    services; the sweep names a dashboard only where a connection is accepted."""
    import socket

    from vegasim.sweep.exec import answers

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert answers(f"http://127.0.0.1:{port}/status")
    assert not answers(f"http://127.0.0.1:{port}/status")  # closed now
    assert not answers("http://127.0.0.1/status") and not answers("not a url")
