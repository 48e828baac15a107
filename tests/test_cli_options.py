"""The options several subcommands share (vegasim.cli.options): read the same by each."""

from __future__ import annotations

import argparse

import pytest

from vegasim.cli.options import add_scenario_options, scenario_overrides
from vegasim.errors import UserError


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_scenario_options(p)
    return p.parse_args(list(argv))


def test_set_in_order_on_top_of_the_base_then_frames():
    args = _args("--set", "seed=3", "--set", "seed=4", "--set", "scene.frames=9", "--frames", "5")
    got = scenario_overrides(args, {"seed": 1, "render.width": 320})
    assert got == {"seed": 4, "render.width": 320, "scene.frames": 5}
    assert scenario_overrides(_args()) == {}


@pytest.mark.parametrize("n", ["0", "-2"])
def test_frames_not_positive_names_the_option(n):
    with pytest.raises(UserError, match="positive number of frames") as e:
        scenario_overrides(_args("--frames", n))
    assert "--frames" in str(e.value)


# Each command with what it needs besides the options under test.
COMMANDS = {
    "run": ["quickstart"],
    "compare": ["quickstart", "--policies", "vega"],
    "sweep": ["quickstart", "--seeds", "2"],
    "demo": [],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_refuses_bad_frames_and_set_in_one_line(cli, tmp_path, command):
    lead = [command, *COMMANDS[command]]
    for bad, word in ((["--frames", "0"], "--frames"), (["--set", "nokey"], "nokey")):
        code, _, err = cli(*lead, *bad, "--out", tmp_path / "out")
        assert code == 2 and word in err and "Traceback" not in err, (command, bad, err)
        assert len(err.strip().splitlines()) == 1
        assert not (tmp_path / "out").exists()
