"""Before a run starts: does it fit this machine, and how long will it take?

A scenario can validate key by key and still describe a run no machine can hold: ten million
frames, a preset scaled a hundredfold, a 16K display. :func:`estimate` sizes a run from its
scenario and the cheap facts of its scene (frame and Gaussian counts: a preset's nominal size,
a PLY's header), without building anything: peak memory, the stream and outputs on disk,
simulated time, and a rough wall-time for encoding and playing. :func:`preflight` refuses
(one-line :class:`~vegasim.errors.UserError`) what cannot fit in memory or in the simulated
time the DES represents exactly, and returns the estimate, whose :meth:`Estimate.long` says
whether a run should announce itself first (``vegasim run`` logs the estimate as a warning
line; ``vegasim scenario check`` prints it always).

The models are coarse on purpose (within a factor of about three on two cores), fitted to
docs/benchmarks/encode.md (court, kitchen, quickstart at their defaults) and to runs timed on
this project's two-core machine: encoding costs per Gaussian and frame (distortion and
quality views) plus per training sample (Adam steps times the batch); its memory is one GOV
of frames plus the hash tables; playback costs per shown frame and object, rendering per
Gaussian and pixel. Shown frames follow from the device's latency models: a frame takes the
time to compute every object (or the frame budget, when that is shorter) and at least the
raster, bounded by ``player.max_fps`` and ``player.vsync_hz``. An instrument policy that
measures the images (``oracle``) may compute almost nothing in a frame, so its frames are
bounded by the raster alone, and each costs a probe image per visible object: measured, a
kitchen walk played ~750 frames in 19 minutes where every object computed gives ~100, so its
estimate leans long (court: about twice the measured time; quickstart, whose oracle computes
most objects, about six times) rather than twenty times short.
"""

from __future__ import annotations

import logging
import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import limits as L
from .errors import UserError
from .scenario import Scenario

log = logging.getLogger(__name__)

PRESETS: dict[str, tuple[int, int, int]] = {
    "quickstart": (50_000, 6, 90),
    "kitchen": (496_370, 49, 300),
    "court": (252_100, 10, 150),
}
"""Preset -> (nominal Gaussians at scale 1, objects, frames), as vegasim.scene.synth.presets
builds them (every object keeps at least 64 Gaussians): a preset is sized before it is built,
since building one a hundredfold is what must not happen."""
PRESET_MIN_PER_OBJECT = 64

# Cost model (seconds, bytes); see the module docstring.
ENCODE_S_PER_GAUSSIAN_FRAME = 4.8e-6
ENCODE_S_PER_SAMPLE = 1.25e-6
ENCODE_FIXED_S = 10.0
ENCODE_BYTES_PER_GAUSSIAN_FRAME = 240  # float32 attributes and degree-3 SH held per GOV frame
BASE_BYTES = 600 * 10**6  # the interpreter, numpy, torch and numba
SCENE_BYTES_PER_GAUSSIAN = 735  # a built scene, measured on court (peak while sampling)
STREAM_BYTES_PER_GAUSSIAN_KEY = 44  # float32 non-colour attributes of a key frame
STREAM_BYTES_PER_GAUSSIAN_RESIDUAL = 11  # int16 residual attributes of half the Gaussians
PLAY_S_PER_OBJECT_FRAME = 1e-3  # DES, policy, CSV and trace rows per shown frame and object
RENDER_S_PER_FRAME = 0.02
RENDER_S_PER_GAUSSIAN = 2e-6  # decode (hash, MLP) and rasterize: court, docs/benchmarks/player.md
RENDER_S_PER_PIXEL = 8e-7  # metrics and the all-fresh image
PROBE_S_PER_GAUSSIAN = 4e-6  # the oracle's probe per frame (measured 2.6e-6 to 5.8e-6)
PLAY_BYTES_PER_FRAME = 150  # per shown frame: latencies, records, quality rows
PLAY_BYTES_PER_OBJECT_FRAME = 400  # per video frame and object: boxes and flags of the layout
VIEWPOINT_RATE_HZ = 90.0  # generated viewpoint traces sample at a headset's pose rate
VIEWPOINT_BYTES_PER_SAMPLE = 450
VIEWPOINT_S_PER_SAMPLE = 2e-5
OUTPUT_BYTES_PER_FRAME = 300
OUTPUT_BYTES_PER_OBJECT_FRAME = 400  # objects.csv row and trace.json events
GROUND_TRUTH_BYTES_PER_PIXEL = 8  # uint16 RGB and int16 object map per cached frame
LONG_S = 120.0
"""A run estimated to take longer than this says so before it starts."""


@dataclass(frozen=True)
class Estimate:
    """What a run will cost (see the module docstring for the models)."""

    name: str
    frames: int
    gaussians: int
    objects: int
    loops: int
    shown_frames: int
    """Upper bound of the frames the player shows (it runs free unless a limiter is set)."""
    simulated_s: float
    """Upper bound of simulated time: video x loops, start-up, the give-up allowance."""
    memory_bytes: int
    stream_bytes: int
    output_bytes: int
    encode_s: float
    play_s: float

    @property
    def wall_s(self) -> float:
        return self.encode_s + self.play_s

    @property
    def long(self) -> bool:
        """Whether the run should say so before it starts (:data:`LONG_S`)."""
        return self.wall_s > LONG_S

    def line(self) -> str:
        """One line: size, time, memory, disk."""
        loops = f" x {self.loops} loops" if self.loops > 1 else ""
        return (
            f"{self.name}: {self.frames:,} frames{loops} x {self.gaussians:,} Gaussians ({self.objects} objects): "
            f"about {L.human_seconds(self.encode_s)} to encode (if not cached) and "
            f"{L.human_seconds(self.play_s)} to play up to {self.shown_frames:,} frames; "
            f"peak memory {L.human_bytes(self.memory_bytes)}, stream up to {L.human_bytes(self.stream_bytes)}, "
            f"outputs {L.human_bytes(self.output_bytes)}"
        )


def scene_size(sc: Scenario) -> tuple[int, int, int]:
    """(video frames, Gaussians per frame, objects) of a scenario's scene, cheaply: a preset's
    nominal size, a PLY's header and the number of frame files. Objects of a PLY scene are
    estimated as ``scene.cluster_objects``."""
    s = sc.scene
    if s.source == "preset":
        if s.preset in PRESETS:
            n, k, f = PRESETS[s.preset]
        else:  # a preset this table does not know yet: built small, its size scaled up (an overestimate)
            from .scene.synth import build_preset

            small = build_preset(s.preset, seed=sc.scene_seed, scale=0.01)
            n, k, f = small.n_gaussians * 100, len(small.objects), small.n_frames
        gaussians = max(int(round(n * s.scale)), k * PRESET_MIN_PER_OBJECT)
        return (s.frames or f), gaussians, k
    from .scene.ply_format import read_header

    path = sc.resolve_path(s.path, "scene.path")
    if s.source == "ply-sequence":
        plys = sorted(p for p in path.iterdir() if p.suffix.lower() == ".ply" and p.is_file())
        if not plys:
            raise UserError("no .ply files in the PLY sequence folder", where=str(path))
        first, total = plys[0], len(plys)
    else:
        first, total = path, max(1, int(round(s.duration_s * s.fps)))
    gaussians = read_header(first).element("vertex").count
    frames = total if s.frames <= 0 else min(s.frames, total)
    return frames, gaussians, s.cluster_objects


def _measures_images(sc: Scenario) -> bool:
    """Whether the scenario's policy is an instrument that measures the images (its name is
    checked later, where a bad one is the error)."""
    from .policies import get_policy, needs_probe

    try:
        return needs_probe(get_policy(sc.player.policy, sc.player.policy_params))
    except UserError:
        return False


def _frame_ms(sc: Scenario, gaussians: int, objects: int, *, least: bool = False) -> float:
    """A frame's latency from the device's models: the raster of the whole scene plus, within
    the frame budget, every object's per-object tasks on their fastest processor (``least``:
    the raster alone, a frame that computes nothing). 1 ms when the profile cannot say."""
    from .soc import load_profile

    name = sc.device.name
    try:
        profile = load_profile(
            sc.resolve_path(name, "device.name") if name.endswith(".toml") else name
        )
        gpu = next(p for p, spec in profile.processors.items() if spec.kind == "gpu")
        raster = profile.model("raster", gpu).predict_ms(
            gaussians=gaussians,
            tile_pairs=3.0 * gaussians,
            pixels=sc.render.width * sc.render.height,
            objects=objects,
        )
        n = gaussians / max(1, objects)
        feats = {"gaussians": n, "gaussians_log2": n * math.log2(max(n, 2.0)), "objects": 1.0}
        per_object = 0.0
        for task in ("reconstruct", "hash", "mlp", "sort"):
            ms = [m.predict_ms(**feats) for (t, _), m in profile.models.items() if t == task]
            per_object += min(ms, default=0.0)
    except (UserError, StopIteration, ValueError):
        return 1.0
    budget = 1000.0 / sc.player.target_fps
    return max(raster + (0.0 if least else min(per_object * objects, budget)), 0.05)


def estimate(sc: Scenario, render: bool | None = None) -> Estimate:
    """Size and time a run of ``sc`` (nothing is built; see the module docstring); ``render``
    False sizes a timeline-only run (default: ``output.render``)."""
    frames, gaussians, objects = scene_size(sc)
    e, r, p = sc.encoder, sc.render, sc.player
    fps = 30.0 if sc.scene.source == "preset" else sc.scene.fps
    loops = p.loops
    video_s = frames / fps * loops
    simulated_s = video_s + sc.network.startup_s + sc.network.stall_allowance_s
    render = sc.output.render if render is None else render and sc.output.render
    # An instrument policy (``oracle``) may compute next to nothing in a frame, so its frames
    # can be as short as the raster alone, and it renders an image per visible object and
    # frame besides: kitchen's walk showed ~750 frames where every object computed gives 100.
    probing = render and _measures_images(sc)
    rate = 1000.0 / _frame_ms(sc, gaussians, objects, least=probing)
    for cap in (p.max_fps, p.vsync_hz):
        if cap > 0:
            rate = min(rate, cap)
    shown = int(math.ceil(video_s * rate)) + 1
    pixels = r.width * r.height

    # Encoding: per Gaussian and frame, plus training samples.
    govs = max(1, math.ceil(frames / e.gov_length))
    key_samples = (e.key_iters + (govs - 1) * (e.key_warm_iters or e.key_iters)) * e.batch
    samples = key_samples + frames * e.residual_iters * e.batch
    encode_s = (
        ENCODE_FIXED_S
        + frames * gaussians * ENCODE_S_PER_GAUSSIAN_FRAME
        + samples * ENCODE_S_PER_SAMPLE
    )
    table = lambda log2: (1 << log2) * e.levels * e.features  # noqa: E731 - entries of a hash table
    hash_bytes = 16 * table(e.big_log2_table) + 16 * table(e.tiny_log2_table)  # fp32 + Adam moments
    rig_h = max(1, e.rig_width * r.height // max(1, r.width))
    encode_mem = (
        (min(frames, e.gov_length) + 2) * gaussians * ENCODE_BYTES_PER_GAUSSIAN_FRAME
        + hash_bytes
        + (e.rd_views + e.quality_views) * e.rig_width * rig_h * L.RENDER_BYTES_PER_PIXEL
    )
    stream = govs * (
        gaussians * STREAM_BYTES_PER_GAUSSIAN_KEY + 2 * table(e.big_log2_table)
    ) + frames * (gaussians * STREAM_BYTES_PER_GAUSSIAN_RESIDUAL + 2 * table(e.tiny_log2_table))

    # Playback: per shown frame and object, rendering per Gaussian and pixel.
    play_s = shown * (objects + 1) * PLAY_S_PER_OBJECT_FRAME
    if render:
        play_s += shown * (
            RENDER_S_PER_FRAME + gaussians * RENDER_S_PER_GAUSSIAN + pixels * RENDER_S_PER_PIXEL
        )
    if probing:
        play_s += shown * gaussians * PROBE_S_PER_GAUSSIAN
    samples_vp = 0 if sc.viewpoint.trace else int((video_s + 2.0) * VIEWPOINT_RATE_HZ)
    play_s += samples_vp * VIEWPOINT_S_PER_SAMPLE
    play_mem = (
        shown * PLAY_BYTES_PER_FRAME
        + frames * objects * PLAY_BYTES_PER_OBJECT_FRAME
        + samples_vp * VIEWPOINT_BYTES_PER_SAMPLE
        + govs * loops * PLAY_BYTES_PER_FRAME
    )
    if render:
        play_mem += pixels * L.RUN_BYTES_PER_PIXEL + gaussians * ENCODE_BYTES_PER_GAUSSIAN_FRAME * 2
    outputs = shown * (OUTPUT_BYTES_PER_FRAME + objects * OUTPUT_BYTES_PER_OBJECT_FRAME)
    if render:
        outputs += min(shown, frames * loops) * pixels * GROUND_TRUTH_BYTES_PER_PIXEL
    memory = BASE_BYTES + gaussians * SCENE_BYTES_PER_GAUSSIAN + max(encode_mem, play_mem)
    return Estimate(
        sc.name,
        frames,
        gaussians,
        objects,
        loops,
        shown,
        simulated_s,
        int(memory),
        int(stream),
        int(outputs),
        encode_s,
        play_s,
    )


def preflight(sc: Scenario, render: bool | None = None) -> Estimate:
    """:func:`estimate` a run of ``sc`` and refuse, in one line, what cannot run here: more
    memory than the machine has, more simulated time than the DES holds exactly. A stream and
    outputs larger than the cache's free disk space are logged as a warning (a cached stream
    needs no new space)."""
    est = estimate(sc, render)
    size = f"{est.frames:,} frames x {est.gaussians:,} Gaussians"
    if est.simulated_s > L.MAX_SIM_S:
        raise UserError(
            f"the run would simulate up to {L.human_seconds(est.simulated_s)} (video x player.loops, "
            f"plus network.startup_s and network.stall_allowance_s); simulated time is exact only up to "
            f"{L.human_seconds(L.MAX_SIM_S)}",
            where=sc.source_file or sc.name,
        )
    have = L.physical_memory_bytes()
    if have and est.memory_bytes > have:
        raise UserError(
            f"{size} (display {sc.render.width}x{sc.render.height}, player.loops {est.loops}) needs about "
            f"{L.human_bytes(est.memory_bytes)} of memory; this machine has {L.human_bytes(have)} "
            "(fewer scene.frames, a smaller scene.scale or render size)",
            where=sc.source_file or sc.name,
        )
    free = _free_bytes()
    if free is not None and est.stream_bytes + est.output_bytes > free:
        log.warning(
            "%s: the stream (up to %s) and outputs (%s) may not fit the %s free in the cache's disk",
            est.name,
            L.human_bytes(est.stream_bytes),
            L.human_bytes(est.output_bytes),
            L.human_bytes(free),
        )
    return est


def check_scene_fits(sc: Scenario) -> None:
    """Refuse, in one line, a scene whose Gaussians alone would not fit in memory (what
    ``vegasim scene`` builds before it writes anything)."""
    frames, gaussians, _ = scene_size(sc)
    need, have = BASE_BYTES + gaussians * SCENE_BYTES_PER_GAUSSIAN, L.physical_memory_bytes()
    if have and need > have:
        raise UserError(
            f"{gaussians:,} Gaussians per frame need about {L.human_bytes(need)} of memory to build; "
            f"this machine has {L.human_bytes(have)} (a smaller scene.scale)",
            where=sc.source_file or sc.name,
        )


def _free_bytes() -> int | None:
    """Free space on the cache's disk, None when it cannot be read."""
    from .cache import cache_root

    p: Path = cache_root()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return int(shutil.disk_usage(p).free)
    except OSError:
        return None


def check_scenario(sc: Scenario) -> Estimate:
    """Everything ``vegasim scenario check`` asks of a scenario beyond its schema, so that it
    catches what a run would trip on: the names (policy, device profile loaded and validated,
    configuration, stream), the bandwidth and viewpoint traces read, a PLY scene read (its
    frame 0, labels, motions and training rig), and :func:`preflight`. Returns the estimate."""
    from .player import check_names
    from .viewpoint import ViewpointTrace

    check_names(sc)
    if sc.viewpoint.trace:
        ViewpointTrace.from_csv(sc.resolve_path(sc.viewpoint.trace, "viewpoint.trace"))
    est = preflight(sc)
    if sc.scene.source != "preset":
        from .scene import build_scene

        build_scene(sc).rig(sc.render.width, sc.render.height)  # reads a folder's cameras.json
    return est


def announce(est: Any) -> None:
    """Log the estimate as a warning line when the run is long (``vegasim run`` shows it)."""
    if est.long:
        log.warning("%s", est.line())
