"""The sweep as a task graph: each distinct stream once, upstream of the runs that play it.

Two kinds of task:

* a **stream task** encodes one stream into the cache (:func:`vegasim.codec.encoder.
  encode_scenario`), or finds it there. Cells share a stream when everything the encoder
  reads is equal: the scene table and its seed, the encoder table and its seed, the display
  (width, height, background) and ``player.stream`` (the run's own seed is not among them). An ablation rung's stream (``base``, ``big``, ``tiny``)
  takes Vega's GOVs, so its task depends on the Vega stream's task of the same scene.
* a **run task** plays one cell into ``DIR/runs/<cell>`` from the stream its stream task
  built (:func:`vegasim.run.run_scenario`) and returns its summary.

Ground truth is not a task of its own: a rendering run compares each shown frame with the
scene rendered from the viewer's camera at the moment the frame is shown, which depends on
the schedule the run simulates. Its cache entries (one per video frame and exact camera) are
shared by every run that sees the same view at the same frame.

A cell is finished when its run directory is complete: the run directory is renamed into
place only when every file is written (:class:`vegasim.playback.outputs.RunDir`), and the run
key (:func:`vegasim.report.grid.run_key`, a hash of the resolved scenario, the files it names
and vegasim's version) is written beside it only after that rename. A finished cell of an
earlier, interrupted sweep with the same key is reused as it is; nothing else is.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..scenario import Scenario
from .grid import Cell, Grid

KEY_FILE = "run-key.txt"
"""The run key beside a finished run's files (the same file ``vegasim compare`` writes)."""

RUNG_CODECS = ("base", "big", "tiny")


@dataclass(frozen=True)
class StreamTask:
    """Encode (or find) one stream. ``needs``: the task whose stream's GOVs it takes."""

    key: str
    codec: str
    scenario: Scenario
    needs: str | None = None


@dataclass(frozen=True)
class RunTask:
    """Play one cell into ``run_dir`` from the stream of task ``stream``."""

    key: str
    cell: Cell
    scenario: Scenario
    stream: str
    run_dir: Path
    run_key: str
    render: bool
    save_frames: tuple[int, ...] = ()
    """Video frames whose images the run writes (``vegasim compare``'s image grid)."""


@dataclass(frozen=True)
class SweepGraph:
    """The tasks still to run, and the cells finished before (reused as they are)."""

    out: Path
    streams: tuple[StreamTask, ...]
    """In dependency order: a rung's Vega stream comes before it."""
    runs: tuple[RunTask, ...]
    finished: tuple[tuple[Cell, Path], ...]


def stream_identity(sc: Scenario, codec: str) -> str:
    """A hash of everything the encoder reads from a scenario (module docstring)."""
    d = sc.to_dict()
    files = {}
    if sc.scene.source != "preset":
        files["scene.path"] = str(sc.resolve_path(sc.scene.path, "scene.path").resolve())
    if sc.scene.labels:
        files["scene.labels"] = str(sc.resolve_path(sc.scene.labels, "scene.labels").resolve())
    scene = {k: v for k, v in d["scene"].items() if k != "seed"}
    encoder = {k: v for k, v in d["encoder"].items() if k != "seed"}
    blob = json.dumps(
        {
            "scene": scene,
            "files": files,
            "scene_seed": sc.scene_seed,
            "encoder": encoder,
            "encoder_seed": sc.encoder_seed,
            "display": [d["render"]["width"], d["render"]["height"], d["render"]["background"]],
            "codec": codec,
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def cell_run_key(sc: Scenario, render: bool, save_frames: Sequence[int] = ()) -> str:
    """The run key of a cell (:func:`vegasim.report.grid.run_key` of its scenario and the
    frames whose images it saves), marked when timeline-only."""
    from ..report.grid import run_key

    return run_key(sc, tuple(save_frames) if render else ()) + ("" if render else "-timeline")


def is_finished(run_dir: Path, key: str, sc: Scenario, save_frames: Sequence[int] = ()) -> bool:
    """Whether ``run_dir`` holds a complete run with run key ``key`` (and, when it was to
    save images, at least one rendered image)."""
    from ..report.runs import RUN_FILES

    kf = run_dir / KEY_FILE
    try:
        if kf.read_text().strip() != key:
            return False
    except OSError:
        return False
    need = list(RUN_FILES) + (["trace.json"] if sc.output.trace else [])
    if not all((run_dir / n).is_file() for n in need):
        return False
    if save_frames and sc.output.render and not key.endswith("-timeline"):
        return any((run_dir / "frames").glob("*-render.png"))
    return True


def write_key(run_dir: Path, key: str) -> None:
    """Write the run key beside a committed run (temporary name, then rename)."""
    from ..outdir import write_file

    write_file(run_dir / KEY_FILE, key + "\n", what="run key")


def build_graph(
    grid: Grid,
    out: str | Path,
    *,
    render: bool = True,
    force: bool = False,
    dir_name: Callable[[Cell], str] | None = None,
    save_frames: Callable[[Cell], Sequence[int]] | None = None,
) -> SweepGraph:
    """The tasks for ``grid`` with its runs under ``out/runs`` (finished cells left out
    unless ``force``). ``dir_name`` names a cell's run directory (default: ``cell.name``),
    ``save_frames`` says which video frames' images a cell's run writes (default: none);
    ``vegasim compare`` uses both to keep its run directories as they were."""
    out = Path(out).resolve()
    runs_dir = out / "runs"
    streams: dict[str, StreamTask] = {}
    runs: list[RunTask] = []
    finished: list[tuple[Cell, Path]] = []

    def stream_task(sc: Scenario, codec: str) -> str:
        key = f"stream-{codec}-{stream_identity(sc, codec)}"
        if key not in streams:
            needs = stream_task(sc, "vega") if codec in RUNG_CODECS else None
            streams[key] = StreamTask(key, codec, sc, needs)
        return key

    for cell, sc in zip(grid.cells, grid.scenarios):
        d = runs_dir / (dir_name(cell) if dir_name is not None else cell.name)
        rendering = render and sc.output.render
        save = tuple(save_frames(cell)) if save_frames is not None and rendering else ()
        rk = cell_run_key(sc, rendering, save)
        if not force and is_finished(d, rk, sc, save):
            finished.append((cell, d))
            continue
        skey = stream_task(sc, sc.player.stream)
        runs.append(RunTask(f"run-{cell.key}", cell, sc, skey, d, rk, render, save))
    return SweepGraph(out, tuple(streams.values()), tuple(runs), tuple(finished))


# -- the tasks themselves (run on the workers) ---------------------------------------------
def one_line(e: BaseException) -> str:
    """An exception as one line: a user error's own message, else ``Type: first line``."""
    from ..errors import UserError

    text = str(e).strip()
    first = text.splitlines()[0] if text else ""
    if isinstance(e, UserError):
        return first
    return f"{type(e).__name__}: {first}" if first else type(e).__name__


def build_stream(task: StreamTask, needed: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Encode the stream of ``task`` (or find it in the cache): ``{"ok", "path" | "error"}``.
    Never raises for a failed build: the runs that play it become failed rows naming it."""
    import time
    import traceback

    from ..codec.encoder import encode_scenario

    if needed is not None and not needed.get("ok"):
        return {"ok": False, "error": needed.get("error", "the Vega stream was not built")}
    t0 = time.perf_counter()
    try:
        key_frames = None
        if task.codec in RUNG_CODECS and needed is not None:
            key_frames = needed["key_frames"]
        res = encode_scenario(
            task.scenario, codec=task.codec, progress=False, key_frames=key_frames
        )
        return {
            "ok": True,
            "path": str(res.path),
            "cached": res.cached,
            "key_frames": [g.key_frame for g in res.manifest.govs],
            "seconds": time.perf_counter() - t0,
        }
    except Exception as e:  # noqa: BLE001 - every failure is reported through the runs' rows
        return {
            "ok": False,
            "error": f"stream {task.codec} not built: {one_line(e)}",
            "traceback": traceback.format_exc(),
        }


def run_cell(task: RunTask, stream: Mapping[str, Any]) -> dict[str, Any]:
    """Play one cell (idempotent: a finished run directory with the same key is read back,
    so a task rerun after its worker died repeats nothing). ``{"status", "summary" |
    "error", ...}``; never raises for a failed run."""
    import traceback

    if not stream.get("ok"):
        return {"status": "failed", "error": stream.get("error", "stream not built")}
    try:
        if not is_finished(task.run_dir, task.run_key, task.scenario, task.save_frames):
            from ..codec.container import StreamReader
            from ..run import run_scenario

            (task.run_dir / KEY_FILE).unlink(missing_ok=True)
            run_scenario(
                task.scenario,
                out=task.run_dir,
                render=task.render,
                progress=False,
                save_frames=list(task.save_frames) if task.save_frames else False,
                stream=StreamReader(Path(stream["path"])),
            )
            write_key(task.run_dir, task.run_key)
        summary = json.loads((task.run_dir / "summary.json").read_text())
        return {"status": "ok", "summary": summary}
    except Exception as e:  # noqa: BLE001 - a failed run is a row, and the sweep goes on
        return {"status": "failed", "error": one_line(e), "traceback": traceback.format_exc()}
