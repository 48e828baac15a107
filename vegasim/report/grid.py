"""The comparison grid: which runs a report needs, which of them already exist, running the rest.

A grid cell is (policy, device, configuration, seed, viewpoint trace). Every cell's scenario
is the base scenario with the cell's keys set, loaded from its file again so that relative
paths keep resolving against it. Each run is keyed by a hash of

* the resolved scenario's content hash (every key, defaults included),
* the bytes of the files it names (viewpoint and bandwidth traces, a device profile TOML),
* vegasim's version and the video frames whose images the report asks for,

and a run directory under ``DIR/runs/`` holding a complete run with the same key
(``run-key.txt`` beside summary.json, frames.csv, objects.csv, trace.json and the requested
images) is reused as it is. Streams, ground truth and decoded objects are reused through
vegasim's cache (:mod:`vegasim.cache`) whatever happens here. A code change that alters
results without changing any of these inputs is not detected: ``--force`` reruns every cell.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError
from ..scenario import Scenario, load_scenario
from .runs import RUN_FILES

log = logging.getLogger(__name__)

GENERATORS = ("orbit", "walk", "seated")
"""``--traces`` values that name a viewpoint generator rather than a trace file."""

KEY_FILE = "run-key.txt"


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
                        c = Cell(pol, dev, cfg, seed, trace)
                        cells.append(c)
                        scenarios.append(load_scenario(scenario, {**overrides, **c.overrides()}))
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


def is_complete(run_dir: Path, key: str, sc: Scenario, save_at: Sequence[int]) -> bool:
    """Whether ``run_dir`` holds a finished run with key ``key`` and everything the report reads."""
    kf = run_dir / KEY_FILE
    if not kf.is_file() or kf.read_text().strip() != key:
        return False
    need = list(RUN_FILES) + (["trace.json"] if sc.output.trace else [])
    if any(not (run_dir / n).is_file() for n in need):
        return False
    if save_at and sc.output.render:
        frames = run_dir / "frames"
        if not frames.is_dir() or not any(frames.glob("*-render.png")):
            return False
    return True


@dataclass(frozen=True)
class GridResult:
    """Where each cell's run is, and how many were run now versus reused."""

    cells: tuple[Cell, ...]
    run_dirs: tuple[Path, ...]
    ran: int
    reused: int


def run_grid(
    plan: Plan,
    out: Path,
    *,
    progress: bool = True,
    force: bool = False,
    render: bool = True,
    on_run: Callable[[Cell, bool], None] | None = None,
) -> GridResult:
    """Run every cell of ``plan`` whose run under ``out/runs`` is missing or stale, with one
    progress bar over all the video frames to play; returns where the runs are."""
    from ..run import run_scenario

    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo, dirs = [], []
    for cell, sc in zip(plan.cells, plan.scenarios):
        save = plan.save_at if plan.first_replicate(cell) and render else ()
        key = run_key(sc, save) + ("" if render else "-timeline")
        d = runs_dir / cell.name
        dirs.append(d)
        if force or not is_complete(d, key, sc, save):
            todo.append((cell, sc, d, key, save))
        elif on_run is not None:
            on_run(cell, False)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        total = sum(_video_frames(sc) * max(1, sc.player.loops) for _, sc, *_ in todo)
        bar = tqdm(
            total=total or None, unit="frame", desc="compare", dynamic_ncols=True, mininterval=0.5
        )
    try:
        for i, (cell, sc, d, key, save) in enumerate(todo):
            if bar is not None:
                bar.set_description(
                    f"run {i + 1}/{len(todo)} {cell.policy} {Path(cell.device).stem}"
                )
                # The bar stands still while a stream is encoded (the first run of a new stream).
                bar.set_postfix_str("encoding the stream unless cached" if i == 0 else "")
            done = [0]
            expected = _video_frames(sc) * max(1, sc.player.loops)

            def tick(v_abs: int, done: list[int] = done) -> None:
                if bar is not None and v_abs + 1 > done[0]:
                    bar.update(v_abs + 1 - done[0])
                    done[0] = v_abs + 1

            (d / KEY_FILE).unlink(missing_ok=True)
            log.info("running %s", cell.name)
            run_scenario(
                sc,
                out=d,
                render=render,
                progress=False,
                save_frames=list(save) if save else False,
                on_frame=tick,
            )
            (d / KEY_FILE).write_text(key + "\n")
            if bar is not None and expected > done[0]:  # skipped video frames at the end
                bar.update(expected - done[0])
            if on_run is not None:
                on_run(cell, True)
    finally:
        if bar is not None:
            bar.close()
    return GridResult(plan.cells, tuple(dirs), len(todo), len(plan.cells) - len(todo))
