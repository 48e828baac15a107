"""The comparison grid: which runs a report needs and the key of each (the sweep runs them).

A grid cell is (policy, device, configuration, seed, viewpoint trace). Every cell's scenario
is the base scenario with the cell's keys set, loaded from its file again so that relative
paths keep resolving against it. Each run is keyed by a hash of

* the resolved scenario's content hash (every key, defaults included),
* the bytes of the files it names (viewpoint and bandwidth traces, a device profile TOML),
* vegasim's version and the video frames whose images the report asks for,

and a run directory under ``DIR/runs/`` holding a complete run with the same key
(``run-key.txt`` beside summary.json, frames.csv, objects.csv, trace.json and the requested
images) is reused as it is. :mod:`vegasim.sweep.compare` runs the grid on the sweep engine. Streams, ground truth and decoded objects are reused through
vegasim's cache (:mod:`vegasim.cache`) whatever happens here. A code change that alters
results without changing any of these inputs is not detected: ``--force`` reruns every cell.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError
from ..scenario import Scenario, load_scenario

GENERATORS = ("orbit", "walk", "seated")
"""``--traces`` values that name a viewpoint generator rather than a trace file."""


@dataclass(frozen=True)
class Cell:
    """One run of the grid; ``trace`` is "" for the scenario's own viewpoint."""

    policy: str
    device: str
    config: str
    seed: int
    trace: str = ""

    @property
    def trace_label(self) -> str:
        return Path(self.trace).stem if self.trace else ""

    @property
    def name(self) -> str:
        """The run directory's name: readable, and unique within the grid."""
        parts = [self.policy, Path(self.device).stem, self.config, f"seed{self.seed}"]
        if self.trace:
            parts.append(self.trace_label)
        return "-".join(parts).replace("/", "_")

    @property
    def replicate(self) -> tuple[int, str]:
        return self.seed, self.trace

    def overrides(self) -> dict[str, Any]:
        o: dict[str, Any] = {
            "player.policy": self.policy,
            "device.name": self.device,
            "device.config": self.config,
            "seed": self.seed,
        }
        if self.trace in GENERATORS:
            o.update({"viewpoint.generator": self.trace, "viewpoint.trace": ""})
        elif self.trace:
            o.update({"viewpoint.trace": self.trace, "viewpoint.generator": ""})
        return o

    def labels(self) -> dict[str, Any]:
        return {
            "policy": self.policy,
            "device": Path(self.device).stem,
            "config": self.config,
            "seed": self.seed,
            "trace": self.trace_label,
        }


@dataclass(frozen=True)
class Plan:
    """The grid to run: the base scenario, the cells and each cell's resolved scenario."""

    base: Scenario
    cells: tuple[Cell, ...]
    scenarios: tuple[Scenario, ...]
    save_at: tuple[int, ...]
    """Video frames whose images the first replicate of each cell saves (the image grid)."""

    def first_replicate(self, cell: Cell) -> bool:
        first = self.cells[0].replicate
        return cell.replicate == first


def _split(values: Sequence[str] | None) -> list[str]:
    """``["vega,random", "all"]`` -> ``["vega", "random", "all"]`` (order kept, no repeats)."""
    out: list[str] = []
    for v in values or ():
        for x in str(v).split(","):
            x = x.strip()
            if x and x not in out:
                out.append(x)
    return out


def plan_grid(
    scenario: str | Path,
    *,
    policies: Sequence[str],
    devices: Sequence[str] = (),
    configs: Sequence[str] = (),
    seeds: int = 1,
    traces: Sequence[str] = (),
    overrides: dict[str, Any] | None = None,
    show_frames: Sequence[int] | None = None,
    n_show: int = 2,
) -> Plan:
    """Validate every name first (one line naming the bad one), then resolve each cell."""
    from ..policies import get_policy
    from ..soc import get_config, load_profile
    from .images import wanted_video_frames

    overrides = dict(overrides or {})
    base = load_scenario(scenario, overrides)
    # Seeds are replicates of the run (jitter, the random policy, viewpoint generators) on one
    # stream: the scene's and the encoder's seeds stay the scenario's unless --set varies them.
    overrides.setdefault("scene.seed", base.scene_seed)
    overrides.setdefault("encoder.seed", base.encoder_seed)
    pols = _split(policies)
    if not pols:
        raise UserError("name at least one policy", where="--policies")
    for p in pols:
        get_policy(p)  # an unknown name is a UserError listing the valid ones
    devs = _split(devices) or [base.device.name]
    for d in devs:
        load_profile(base.resolve_path(d, "--devices") if d.endswith(".toml") else d)
    cfgs = _split(configs) or [base.device.config]
    for c in cfgs:
        get_config(c)
    if seeds < 1:
        raise UserError("must be at least 1", where="--seeds")
    trs = _split(traces) or [""]
    for t in trs:
        if t and t not in GENERATORS:
            base.resolve_path(t, "--traces")
    cells, scenarios = [], []
    # Replicates outermost, so that each replicate's cells are adjacent in the grid's order and
    # the pairing of replicates across policies (same seed, same trace) is by position.
    for seed in range(base.seed, base.seed + seeds):
        for trace in trs:
            for dev in devs:
                for cfg in cfgs:
                    for pol in pols:
                        cell = Cell(pol, dev, cfg, seed, trace)
                        cells.append(cell)
                        scenarios.append(load_scenario(scenario, {**overrides, **cell.overrides()}))
    n_frames = _video_frames(base)
    save = (
        tuple(sorted(set(show_frames)))
        if show_frames
        else tuple(wanted_video_frames(n_frames, n_show))
    )
    bad = [v for v in save if v < 0 or (n_frames and v >= n_frames)]
    if bad:
        raise UserError(
            f"video frame {bad[0]} is outside the video (0..{n_frames - 1})", where="--show-frames"
        )
    return Plan(base, tuple(cells), tuple(scenarios), save)


def _video_frames(sc: Scenario) -> int:
    """Video frames the scenario plays (``scene.frames``, else the scene's length)."""
    if sc.scene.frames:
        return int(sc.scene.frames)
    try:
        from ..scene import build_scene

        return int(build_scene(sc).n_frames)
    except Exception:  # noqa: BLE001 - a scene that cannot be built fails later with its own error
        return 0


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def run_key(sc: Scenario, save_at: Sequence[int]) -> str:
    """The key of a run (see the module docstring)."""
    from .. import __version__

    files = {}
    for key, value in (
        ("viewpoint.trace", sc.viewpoint.trace),
        ("network.trace", sc.network.trace),
        ("device.name", sc.device.name if sc.device.name.endswith(".toml") else ""),
    ):
        if value:
            files[key] = _digest(sc.resolve_path(value, key))
    blob = json.dumps(
        {
            "scenario": sc.content_hash(),
            "files": files,
            "version": __version__,
            "save_at": list(save_at),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]
