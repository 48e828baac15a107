"""The simulated Vega player (paper §6): one scenario, one policy, one device, one run.

:func:`play` wires the parts together and writes a run directory:

1. validate the names first (policy, device, configuration, bandwidth trace): a bad one is a
   one-line :class:`~vegasim.errors.UserError` before anything slow happens;
2. build the scene and get the stream through the encoder's cache (``player.stream``: the
   Vega stream, the per-frame 3DGS baseline or an ablation rung), check every chunk;
3. run the DES (:mod:`vegasim.playback.engine`) with the network link, the device's
   processors and the policy, streaming rows to frames.csv/objects.csv and events to
   trace.json; beside it (unless timeline-only) decode, rasterize and measure every shown
   frame (:mod:`vegasim.playback.quality`);
4. summarise (:mod:`vegasim.playback.summary`) into summary.json.

docs/player.md describes the model: what is simulated, what is really computed, the frame
clock, the network and the outputs.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .errors import UserError
from .playback.outputs import CsvSink, RunDir, write_json
from .scenario import Scenario

log = logging.getLogger(__name__)

STREAMS = ("vega", "3dgs", "base", "big", "tiny")
"""``player.stream`` keys: Vega; per-frame 3DGS; the Fig. 11 ablation rungs (explicit SH,
+big hash, +tiny hash; Vega adds dynamicity filtering)."""


class Cameras:
    """The viewer's camera at a time since playback started (a viewpoint trace's pose at the
    run's resolution and field of view)."""

    def __init__(self, trace: Any, width: int, height: int, fov_deg: float) -> None:
        self.trace, self.width, self.height, self.fov_deg = trace, width, height, fov_deg

    def camera_at(self, t_s: float) -> Any:
        return self.trace.camera_at(t_s, self.width, self.height, self.fov_deg)


def viewpoint_of(sc: Scenario, scene: Any) -> Any:
    """The scenario's viewpoint trace (:func:`vegasim.viewpoint.viewpoint_for`), long enough
    for the video, its loops and a few seconds of stalls."""
    from .viewpoint import viewpoint_for

    return viewpoint_for(sc, scene, scene.n_frames / scene.fps * max(1, sc.player.loops) + 2.0)


def check_names(sc: Scenario, policy: Any = None) -> tuple[Any, Any, Any, Any]:
    """Policy, device profile, configuration and bandwidth trace, each validated. ``policy``
    (a class or an instance) replaces the scenario's ``player.policy`` name."""
    from .network import BandwidthTrace
    from .policies import get_policy
    from .soc import get_config, load_profile

    if policy is None:
        policy = get_policy(sc.player.policy, sc.player.policy_params)
    else:  # a class takes the scenario's knobs; an instance has its own
        policy = get_policy(policy, sc.player.policy_params if isinstance(policy, type) else None)
    name = sc.device.name
    profile = load_profile(sc.resolve_path(name, "device.name") if name.endswith(".toml") else name)
    config = get_config(sc.device.config)
    bandwidth = BandwidthTrace.from_csv(sc.resolve_path(sc.network.trace, "network.trace"))
    if sc.player.stream not in STREAMS:
        raise UserError(
            f"unknown stream {sc.player.stream!r}; valid names: {', '.join(STREAMS)}",
            where="player.stream",
        )
    return policy, profile, config, bandwidth


def open_stream(sc: Scenario, progress: bool = False, scene: Any = None) -> Any:
    """A reader of the scenario's stream (``player.stream``) from the encoder's cache, encoded
    on demand (``scene``: the scenario's scene, if built already). The ablation rungs get
    Vega's GOVs (as the encoder's ablation does), so that only the colour coding differs
    between them."""
    from .codec.container import StreamReader
    from .codec.encoder import encode_scenario

    kind = sc.player.stream
    key_frames = None
    if kind in ("base", "big", "tiny"):
        vega = encode_scenario(sc, codec="vega", progress=progress, scene=scene)
        key_frames = [g.key_frame for g in vega.manifest.govs]
    res = encode_scenario(sc, codec=kind, progress=progress, key_frames=key_frames, scene=scene)
    return StreamReader(res.path)


def play(
    sc: Scenario,
    run_dir: RunDir,
    *,
    render: bool = True,
    progress: bool = False,
    save_frames: bool | Sequence[int] = False,
    stream: Any = None,
    scene: Any = None,
    layout: Any = None,
    cameras: Any = None,
    on_frame: Callable[[int], None] | None = None,
    policy: Any = None,
) -> dict[str, Any]:
    """Run scenario ``sc`` into ``run_dir`` (not committed here); returns the summary.

    ``save_frames``: True saves every shown frame's images; a list of video frames saves the
    first shown frame at or after each (what ``vegasim compare`` shows).
    ``stream``, ``scene``, ``layout`` and ``cameras`` may be given to skip building them (tests
    and benchmarks pass hand-made layouts and cameras for timeline-only runs). ``policy`` (a
    policy class or instance, registered or not) plays instead of ``player.policy``."""
    from .core import Environment
    from .playback.engine import Engine
    from .playback.pipeline import VEGA, record_processors
    from .playback.records import FrameColumns
    from .playback.settings import PlayerSettings
    from .playback.summary import concealment_warning, summarize
    from .policies import require_rendering
    from .soc import build_device
    from .trace import NullTrace, TraceWriter

    wall0 = time.perf_counter()
    given = policy is not None
    policy, profile, config, bandwidth = check_names(sc, policy)
    require_rendering(policy, render)  # an instrument policy has nothing to measure without images
    if given:  # scenario.json and summary.json name what played, with its knobs
        sc = sc.with_overrides(
            {"player.policy": policy.name, "player.policy_params": _knobs(policy)}
        )
    if layout is None:
        from .playback.content import check_chunks, layout_from_reader
        from .scene import build_scene

        scene = scene if scene is not None else build_scene(sc)
        stream = stream if stream is not None else open_stream(sc, progress, scene)
        layout = layout_from_reader(stream, sc.player.stream)
        corrupt = check_chunks(stream)
    else:
        corrupt = {}
    if cameras is None:
        if scene is None:
            raise ValueError("play() needs a scene or cameras")
        cameras = Cameras(
            viewpoint_of(sc, scene), sc.render.width, sc.render.height, sc.render.fov_deg
        )
    settings = PlayerSettings.from_scenario(sc)
    if corrupt and sc.network.on_corrupt == "stop":
        first = min(corrupt)
        log.warning("chunk %d is corrupt; the run stops when it needs it", first)

    quality = None
    if render:
        if stream is None or scene is None:
            raise ValueError("a rendering run needs the stream and the scene")
        if layout.n_frames != scene.n_frames:
            raise UserError(
                f"the stream has {layout.n_frames} frames and the scene {scene.n_frames}: "
                "a rendering run compares each frame with the scene's",
                where=str(getattr(stream, "path", "stream")),
            )
        from .playback.display import DisplayQuality
        from .playback.groundtruth import GroundTruth
        from .playback.quality import FrameQuality

        frames_dir = None
        if save_frames:
            frames_dir = run_dir.path("frames")
            frames_dir.mkdir()
        quality = FrameQuality(
            stream,
            layout,
            GroundTruth(scene, sc.render.background),
            mlp="int8" if config.mlp_on_npu else "fp32",
            reuse=sc.player.reuse,
            order=sc.player.order,
            background=sc.render.background,
            fresh_every=sc.output.fresh_every,
            frames_dir=frames_dir,
            save_at=None if save_frames is True else list(save_frames or ()),
            display=DisplayQuality(
                scene,
                cameras,
                fps=layout.fps,
                n_frames=layout.n_frames,
                total_frames=layout.n_frames * settings.loops,
                hz=sc.player.display_hz,
                stride=sc.output.display_stride,
                background=sc.render.background,
                csv_path=run_dir.path("displays.csv"),
            ),
        )
    env = Environment()
    device = build_device(
        env, profile, config, seed=sc.seed, jitter=sc.device.jitter, thermal=sc.device.thermal
    )
    sink = CsvSink(
        run_dir.path("frames.csv"),
        run_dir.path("objects.csv"),
        FrameColumns(*record_processors(profile, VEGA)),
    )
    trace = (
        TraceWriter(run_dir.path("trace.json"), process_name=f"{profile.name} ({config.name})")
        if sc.output.trace
        else NullTrace()
    )
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=layout.n_frames * settings.loops,
            unit="frame",
            desc=f"{sc.name} {policy.name}",
            leave=False,
            mininterval=0.5,
        )
    last = [0]

    def tick(v_abs: int) -> None:
        if bar is not None and v_abs + 1 > last[0]:
            bar.update(v_abs + 1 - last[0])
            last[0] = v_abs + 1
        if on_frame is not None:
            on_frame(v_abs)

    engine = Engine(
        env,
        device,
        layout,
        policy,
        cameras,
        settings,
        bandwidth,
        seed=sc.seed,
        sink=sink,
        trace=trace,
        quality=quality,
        progress=tick,
        corrupt=corrupt,
        on_corrupt=sc.network.on_corrupt,
        pipeline=VEGA,
    )
    wall1 = time.perf_counter()
    try:
        stats = engine.run()
        if quality is not None:
            quality.end_display(stats.end_ns, stats.stall_ns)
    finally:
        sink.close()
        if quality is not None and quality.display is not None:
            quality.display.close()
        if bar is not None:
            bar.close()
    wall2 = time.perf_counter()
    summary = summarize(
        sc,
        stats,
        layout,
        device,
        quality,
        bandwidth,
        wall={"setup_s": wall1 - wall0, "run_s": wall2 - wall1},
    )
    note = concealment_warning(summary, layout)
    if note:
        log.warning(note)
    trace.close(
        {
            "scenario": sc.name,
            "policy": policy.name,
            "device": profile.name,
            "config": config.name,
            "seed": sc.seed,
            "stream": layout.name,
            "stream_hash": layout.content_hash,
        }
    )
    summary["wall"]["wall_total_s"] = time.perf_counter() - wall0
    # The resolved scenario, so that the run can be looked at again (vegasim viz rebuilds its scene).
    write_json(run_dir.path("scenario.json"), {**sc.to_dict(), "source_file": sc.source_file})
    return write_json(run_dir.path("summary.json"), summary)


def _knobs(policy: Any) -> dict[str, Any]:
    """A dataclass policy's knobs that a scenario file can hold (numbers, strings, booleans)."""
    import dataclasses

    if not dataclasses.is_dataclass(policy):
        return {}
    vals = {f.name: getattr(policy, f.name) for f in dataclasses.fields(policy) if f.init}
    return {k: v for k, v in vals.items() if isinstance(v, (bool, int, float, str))}


def default_run_dir(sc: Scenario) -> Path:
    """``output.dir`` with its placeholders filled."""
    return Path(
        sc.output.dir.format(
            name=sc.name,
            policy=sc.player.policy,
            device=Path(sc.device.name).stem,
            config=sc.device.config,
            seed=sc.seed,
        )
    )
