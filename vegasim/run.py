"""The Python API of ``vegasim run``, for notebooks and scripts.

::

    from vegasim.run import run_scenario
    r = run_scenario("quickstart", overrides={"player.policy": "random"}, out="runs/qs-random")
    r.summary["psnr_mean"], r.frames.latency_ms.describe(), r.objects.groupby("state").size()

``run_scenario`` validates the scenario and overrides, plays it (:func:`vegasim.player.play`)
into a temporary folder and renames it into place only when complete; on any error the
temporary folder is removed and an existing run directory is left as it was. Only an empty
folder or a previous run directory is ever replaced (:mod:`vegasim.outdir`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from .scenario import Scenario, load_scenario


@dataclass(frozen=True)
class RunResult:
    """A finished run: its summary and the path of its run directory; the tables load lazily."""

    summary: dict[str, Any]
    run_dir: Path

    @cached_property
    def frames(self):  # -> pandas.DataFrame
        """frames.csv as a DataFrame (one row per shown frame)."""
        import pandas as pd

        return pd.read_csv(self.run_dir / "frames.csv")

    @cached_property
    def objects(self):  # -> pandas.DataFrame
        """objects.csv as a DataFrame (one row per frame and object)."""
        import pandas as pd

        return pd.read_csv(self.run_dir / "objects.csv")

    @staticmethod
    def load(run_dir: str | Path) -> RunResult:
        """A finished run directory, read back."""
        d = Path(run_dir)
        return RunResult(json.loads((d / "summary.json").read_text()), d)


def resolve(
    scenario_or_path: Scenario | str | Path, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    """A validated scenario with dotted-key overrides applied."""
    if isinstance(scenario_or_path, Scenario):
        return scenario_or_path.with_overrides(dict(overrides)) if overrides else scenario_or_path
    return load_scenario(scenario_or_path, dict(overrides or {}))


def run_scenario(
    scenario_or_path: Scenario | str | Path,
    *,
    overrides: Mapping[str, Any] | None = None,
    out: str | Path | None = None,
    render: bool = True,
    progress: bool = False,
    save_frames: bool | Sequence[int] | None = None,
    policy: Any = None,
    **play_kwargs: Any,
) -> RunResult:
    """Run one scenario; returns its :class:`RunResult`.

    :param overrides: dotted keys, e.g. ``{"player.policy": "random", "seed": 3}``.
    :param out: run directory (default: the scenario's ``output.dir`` with its placeholders).
    :param render: decode, rasterize and measure quality (``False``: timeline only).
    :param save_frames: write PNGs (default: the scenario's ``output.save_frames``); a list of
        video frames writes only the first shown frame at or after each.
    :param policy: a policy class or instance to play instead of ``player.policy`` (no
        registration needed; docs/policies.md); a name works as ``player.policy`` does.
    """
    from .playback.outputs import RunDir
    from .player import default_run_dir, play

    if isinstance(policy, str):
        overrides, policy = {**(overrides or {}), "player.policy": policy}, None
    sc = resolve(scenario_or_path, overrides)
    if policy is not None:  # the output.dir placeholder names what plays
        from .policies import get_policy

        policy = get_policy(policy, sc.player.policy_params if isinstance(policy, type) else None)
        sc = sc.with_overrides({"player.policy": policy.name})
    render = render and sc.output.render
    save = sc.output.save_frames if save_frames is None else save_frames
    if "layout" not in play_kwargs:  # a hand-made layout (tests, benchmarks) is sized by its maker
        from .preflight import announce, preflight

        announce(preflight(sc, render=render))  # refuses what cannot fit; says so when it is long
    target = Path(out) if out is not None else default_run_dir(sc)
    rd = RunDir(target)  # refuses a folder that is neither empty nor a previous run
    try:
        with rd.writing():  # a full or read-only disk: one line naming the run directory
            summary = play(
                sc,
                rd,
                render=render,
                progress=progress,
                save_frames=save if render else False,
                policy=policy,
                **play_kwargs,
            )
            final = rd.commit()
    except BaseException:
        rd.abort()
        raise
    return RunResult(summary, final)
