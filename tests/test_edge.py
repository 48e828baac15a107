"""The validation layer end to end: what `run` used to trip on is refused in one line before
anything starts, values at the edge of the ranges run to the end, and a run that gives up
says what the link did."""

from __future__ import annotations

import json

import pytest
from test_run import TINY  # the tiny quickstart encode: one cached stream per session

from vegasim.scenario import load_scenario


def _sets(over: dict) -> list[str]:
    out = []
    for k, v in over.items():
        out += ["--set", f"{k}={json.dumps(v) if isinstance(v, str) else v}"]
    return out


@pytest.mark.parametrize(
    "setting, message",
    [
        ("network.rtt_ms=inf", "network.rtt_ms: Input should be a finite number (got inf)"),
        (
            'network.startup_s="inf"',
            "network.startup_s: Input should be a finite number (got 'inf')",
        ),
        (
            "network.stall_allowance_s=1e9",
            "network.stall_allowance_s: Input should be less than or equal to 86400",
        ),
        ("player.vsync_hz=inf", "player.vsync_hz: Input should be a finite number"),
        ("encoder.lr=inf", "encoder.lr: Input should be a finite number"),
        ("player.loops=100000000", "player.loops: Input should be less than or equal to 100000"),
        ('output.dir="runs/{nosuch}"', "output.dir: unknown placeholder {nosuch}"),
        ('output.dir="runs/{name"', "output.dir: not a valid pattern"),
        ("scene.fps=10", "scene.fps: presets are made at 30 fps"),
    ],
)
def test_run_refuses_in_one_line_before_it_starts(cli, tmp_path, monkeypatch, setting, message):
    monkeypatch.chdir(tmp_path)  # output.dir is relative: nothing may appear here
    code, out, err = cli("run", "quickstart", "--no-render", "--set", setting)
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def tiny_stream():
    from vegasim.player import open_stream

    return open_stream(load_scenario("quickstart", TINY))


def test_a_dead_link_says_it_delivered_nothing(tiny_stream, cli, tmp_path):
    over = {**TINY, "network.trace": "traces/bw-zero.csv", "network.stall_allowance_s": 1.0}
    code, out, err = cli("run", "quickstart", "--out", tmp_path / "z", "--no-render", *_sets(over))
    assert code == 2 and err.count("\n") == 1, err
    assert (
        "playback gave up after 1.2 s simulated: the link delivered nothing (trace traces/bw-zero.csv, "
        "mean 0 Mbps); playback never started (0 of 6 video frames shown)"
    ) in err
    assert "network.stall_allowance_s = 1 s" in err and "0 ms of stalls" not in err


def test_a_round_trip_longer_than_the_run_is_named(tiny_stream, cli, tmp_path):
    over = {**TINY, "network.rtt_ms": 60_000, "network.stall_allowance_s": 1.0}
    code, out, err = cli("run", "quickstart", "--out", tmp_path / "r", "--no-render", *_sets(over))
    assert code == 2 and "each request waits network.rtt_ms = 60000 ms first" in err, err


@pytest.mark.parametrize(
    "over",
    [
        {"player.vsync_hz": 1.0, "player.max_fps": 0.0},
        {"player.target_fps": 1000.0, "network.buffer_s": 1e-9, "network.startup_s": 0.0},
        {"network.startup_s": 10.0, "seed": 2**63 - 1},
        {"network.trace": "slow.csv", "network.stall_allowance_s": 86_400.0},
    ],
    ids=["vsync-1hz", "fast-target-tiny-buffer", "long-startup-huge-seed", "1-bit-per-s"],
)
def test_values_at_the_edge_of_the_ranges_run_to_the_end(tiny_stream, cli, tmp_path, over):
    (tmp_path / "slow.csv").write_text("time_s,mbps\n0,1e-6\n")  # the slowest rate a trace may hold
    sc = tmp_path / "s.toml"
    sc.write_text("[scene]\npreset = 'quickstart'\n")
    code, out, err = cli(
        "run", sc, "--out", tmp_path / "r", "--no-render", *_sets({**TINY, **over})
    )
    assert "Traceback" not in err and code in (0, 2), err
    s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert (code == 2) == s["gave_up"]
    assert s["gave_up"] == (over.get("network.trace") == "slow.csv")
