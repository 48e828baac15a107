"""The tables of a scenario file, one pydantic model each (``[scene]``, ``[render]``,
``[viewpoint]``, ``[network]``, ``[encoder]``, ``[device]``, ``[player]``, ``[output]``):
their keys, defaults, ranges and the checks between keys of one table. The whole scenario,
loading it, overrides and paths are :mod:`vegasim.scenario`.
"""

from __future__ import annotations

import math
import string
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from . import limits as L

PosInt = Annotated[int, Field(gt=0, le=1_000_000)]
Count = Annotated[int, Field(ge=0, le=1_000_000)]
Seconds = Annotated[float, Field(ge=0, le=86_400)]
Rate = Annotated[float, Field(ge=0, le=L.MAX_FPS)]
OUTPUT_PLACEHOLDERS = ("name", "policy", "device", "config", "seed")
PRESET_FPS = 30.0
"""The frame rate every preset is made at (``vegasim.scene.synth.presets.FPS``)."""


def check_output_dir(pattern: str) -> None:
    """``output.dir`` must be a non-empty path whose ``{...}`` placeholders are among
    :data:`OUTPUT_PLACEHOLDERS` (literal braces doubled, as in Python's ``str.format``);
    raises ``ValueError`` saying what is wrong."""
    if not pattern.strip():
        raise ValueError("must not be empty")
    known = ", ".join(f"{{{k}}}" for k in OUTPUT_PLACEHOLDERS)
    try:
        fields = [f for _, f, _, _ in string.Formatter().parse(pattern) if f is not None]
    except ValueError as e:
        raise ValueError(f"not a valid pattern ({e}); write a literal {{ or }} twice") from None
    for f in fields:
        if f not in OUTPUT_PLACEHOLDERS:
            raise ValueError(f"unknown placeholder {{{f}}} (known: {known})")
    try:
        pattern.format(name="n", policy="p", device="d", config="c", seed=0)
    except (ValueError, TypeError, KeyError, IndexError, AttributeError) as e:
        raise ValueError(f"cannot be expanded ({e}); placeholders: {known}") from None


def _rate(v: float) -> float:
    """A display rate or frame limiter: 0 (off) or 1..1000 Hz (below 1 Hz a frame waits
    longer than simulated time can hold over a long run)."""
    if 0 < v < 1:
        raise ValueError("must be 0 (off) or at least 1 Hz")
    return v


class _Section(BaseModel):
    """Base of every scenario table: frozen, unknown keys rejected, docs on every field, no
    NaN or infinity in any float."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, use_attribute_docstrings=True, allow_inf_nan=False
    )


class MotionSpec(_Section):
    """A scripted motion applied to one object of a static PLY (``scene.source = "ply-motion"``)."""

    object: int
    """Object id the motion applies to."""
    kind: Literal["path", "spin", "bounce", "orbit", "sway"]
    """Motion family: a rigid ``path`` through waypoints, a ``spin`` about an axis, a ``bounce``
    (a ball's vertical hops), an ``orbit`` about a centre, a ``sway`` (small oscillation)."""
    params: dict[str, Any] = Field(default_factory=dict)
    """Parameters of the motion family (see docs/scenarios.md), e.g. ``{axis = [0, 1, 0],
    period_s = 4}`` for a spin."""


class SceneConfig(_Section):
    """Where the Gaussians come from."""

    source: Literal["preset", "ply-sequence", "ply-motion"] = "preset"
    """``preset``: a built-in synthetic video; ``ply-sequence``: a folder of per-frame 3DGS
    PLYs; ``ply-motion``: one PLY animated by scripted per-object motions."""
    preset: str = "quickstart"
    """Preset name when ``source = "preset"`` (``quickstart``, ``kitchen``, ``court``)."""
    path: str = ""
    """PLY folder (``ply-sequence``) or PLY file (``ply-motion``)."""
    labels: str = ""
    """Optional per-Gaussian object labels for PLY sources (a JSON array, a .npy array, a
    segmentation export, vegasim's labels.json, or Gaussian Grouping classifier weights
    .pt/.safetensors/.npz for the PLY's obj_dc_* features); empty: the PLY's own
    ``object_id`` property, else a spatial clustering."""
    cluster_objects: Annotated[int, Field(gt=0, le=4096)] = 8
    """Objects to cluster into when a PLY has no labels."""
    motions: tuple[MotionSpec, ...] = ()
    """Scripted motions for ``ply-motion``."""
    frames: Annotated[int, Field(ge=0, le=L.MAX_FRAMES)] = 0
    """Frames to use from the start of the video; 0 uses all of them."""
    fps: Annotated[float, Field(ge=L.MIN_FPS, le=L.MAX_FPS)] = 30.0
    """Video frame rate in frames per second of PLY sequences and ``ply-motion``; presets are
    made at 30 fps and any other value is an error for them."""
    duration_s: Annotated[float, Field(gt=0, le=L.MAX_TRACE_TIME_S)] = 3.0
    """Length of a ``ply-motion`` video in seconds."""
    scale: Annotated[float, Field(gt=0, le=100)] = 1.0
    """Multiplies preset Gaussian counts (e.g. 0.25 for quick experiments; each object keeps
    at least 64)."""
    up: tuple[float, float, float] = (0.0, -1.0, 0.0)
    """World up of a PLY scene: orients its training rig and is the default axis of spins,
    bounces and orbits. The default is the COLMAP/3DGS convention (y down), which the real
    scene follows; presets are y-up and ignore this key."""
    front: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Direction from a PLY scene's centre towards its training rig (the side the scene
    faces); unused when a PLY folder has a cameras.json, and by presets."""
    seed: Annotated[int, Field(ge=0, le=(1 << 63) - 1)] | None = None
    """Seed of the scene: a preset's generator, a PLY's clustering into objects. None: the
    scenario's ``seed`` (an older file's single seed drives the scene, the encoder and the run)."""

    @field_validator("up", "front")
    @classmethod
    def _nonzero(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(c) for c in v) or not 1e-6 <= math.hypot(*v) <= 1e6:
            raise ValueError("must be a finite, non-zero [x, y, z] vector (length 1e-6..1e6)")
        return v

    @field_validator("fps")
    @classmethod
    def _preset_fps(cls, v: float, info: ValidationInfo) -> float:
        if info.data.get("source") == "preset" and v != PRESET_FPS:
            raise ValueError(
                f"presets are made at {PRESET_FPS:g} fps and cannot be played at another "
                "rate; remove the key"
            )
        return v

    @field_validator("duration_s")
    @classmethod
    def _motion_frames(cls, v: float, info: ValidationInfo) -> float:
        fps = info.data.get("fps")
        if info.data.get("source") == "ply-motion" and fps and round(v * fps) > L.MAX_FRAMES:
            raise ValueError(f"duration_s x fps is {v * fps:.3g} frames (at most {L.MAX_FRAMES:,})")
        return v

    @model_validator(mode="after")
    def _path_needed(self) -> SceneConfig:
        if self.source != "preset" and not self.path:
            raise ValueError(f"path is required when source = {self.source!r}")
        return self


class RenderConfig(_Section):
    """The display: resolution and field of view of the viewer's camera."""

    width: Annotated[int, Field(gt=0, le=L.MAX_IMAGE_SIDE)] = 480
    """Image width in pixels."""
    height: Annotated[int, Field(gt=0, le=L.MAX_IMAGE_SIDE)] = 270
    """Image height in pixels."""
    fov_deg: Annotated[float, Field(gt=1, lt=179)] = 60.0
    """Horizontal field of view in degrees (a viewpoint trace may override it per sample)."""
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Background colour, RGB in [0, 1]."""

    @field_validator("background")
    @classmethod
    def _unit(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if any(not 0.0 <= c <= 1.0 for c in v):
            raise ValueError("each background channel must lie in [0, 1]")
        return v


class ViewpointConfig(_Section):
    """How the viewer moves (6DoF)."""

    trace: str = ""
    """Viewpoint trace CSV (time_s, px, py, pz, qw, qx, qy, qz[, fov_deg]); empty: the scene's
    default trace."""
    generator: Literal["", "orbit", "walk", "seated"] = ""
    """Generate a trace instead of reading one: ``orbit``, ``walk`` (walk-through) or
    ``seated`` (small head motion with occasional quick turns)."""


class NetworkConfig(_Section):
    """The link that delivers the stream."""

    trace: str = "traces/bw-constant-300.csv"
    """Bandwidth trace CSV (time_s, mbps), repeated when the run outlasts it."""
    rtt_ms: Annotated[float, Field(ge=0, le=60_000)] = 20.0
    """Round-trip time per chunk request in milliseconds."""
    startup_s: Annotated[float, Field(ge=0, le=3600)] = 0.5
    """Seconds of video buffered before playback starts (start-up delay)."""
    buffer_s: Annotated[float, Field(gt=0, le=86_400)] = 10.0
    """Player buffer capacity in seconds of video; the link pauses when it is full."""
    on_corrupt: Literal["stop", "conceal"] = "stop"
    """A chunk failing its checksum stops the run, or is concealed by reusing the last good GOV."""
    stall_allowance_s: Seconds = 30.0
    """Playback gives up when simulated time passes the video's length plus this many seconds
    (a dead or far too slow link ends the run, reporting its stalls, instead of hanging it)."""

    @model_validator(mode="after")
    def _startup_fits(self) -> NetworkConfig:
        if self.startup_s > self.buffer_s:
            raise ValueError(
                f"startup_s ({self.startup_s:g} s) exceeds buffer_s ({self.buffer_s:g} s): playback "
                "would wait for more video than the buffer holds, and never start"
            )
        return self


class EncoderConfig(_Section):
    """The Vega encoder (paper §5). Defaults reproduce the paper's table sizes."""

    levels: Annotated[int, Field(gt=0, le=32)] = 16
    """Hash-grid levels L."""
    features: Annotated[int, Field(gt=0, le=8)] = 2
    """Features per level F."""
    base_resolution: Annotated[int, Field(gt=0, le=1 << 20)] = 16
    """Coarsest grid resolution N_min."""
    finest_resolution: Annotated[int, Field(gt=0, le=1 << 24)] = 2048
    """Finest grid resolution N_max (growth b = exp(ln(N_max/N_min)/(L-1)))."""
    big_log2_table: Annotated[int, Field(ge=8, le=24)] = 19
    """log2 of the big (key-frame) hash table size T."""
    tiny_log2_table: Annotated[int, Field(ge=4, le=20)] = 11
    """log2 of the tiny (residual-frame) hash table size T."""
    mlp_hidden: Annotated[int, Field(gt=0, le=1024)] = 64
    """Width of the MLP's hidden layers."""
    mlp_layers: Annotated[int, Field(gt=0, le=16)] = 2
    """Number of hidden layers."""
    key_iters: PosInt = 400
    """Training iterations for a key frame's big hash and MLP (paper: 15,000 photometric)."""
    key_warm_iters: Count = 0
    """Training iterations of every key frame after the first, warm-started from the previous
    key frame's big hash and MLP; 0: as many as ``key_iters``, which reaches the first key
    frame's colour fit (fewer leave the objects that moved since the previous key at their old
    colours: 50 of 200 steps cost quickstart 10 dB; docs/codec-colour.md). The summary's
    ``key_quality`` says how far each key frame falls short of the first, and why."""
    residual_iters: PosInt = 60
    """Training iterations for a residual frame's tiny hash (paper: 2,000)."""
    lr: Annotated[float, Field(gt=0, le=1)] = 2e-2
    """Adam learning rate for hash tables and MLP (2e-2 trained 2.5 dB better than 1e-2 in
    400 steps on the court preset; docs/benchmarks/colour.md)."""
    batch: Annotated[int, Field(gt=0, le=1 << 22)] = 32768
    """Gaussians × view directions per training step (32768: a 250K-Gaussian key frame takes
    about 40 CPU-seconds; docs/benchmarks/colour.md)."""
    dynamicity: Literal["gradient", "gradient-pixel", "displacement"] = "gradient-pixel"
    """How dynamicity is measured: Eq. 2-4 gradients (``gradient``, the paper's), the same per
    pixel of each Gaussian's footprint (``gradient-pixel``: Eq. 3 alone ranks background
    splats bordering a mover above the movers on court and the real scene;
    docs/benchmarks/encode.md), or attribute displacement."""
    dyn_threshold: Annotated[float, Field(ge=0, le=1)] = 0.1
    """Objects with dyn > threshold store their non-colour attributes in residual frames. The
    paper's 0.5 assumes trained Gaussians' noise floor; on noise-free scenes static objects
    measure 0 and 0.5 drops slow movers (court: 26.7 dB instead of 45; encode.md)."""
    dyn_iters: Annotated[int, Field(gt=0, le=1000)] = 8
    """K, the iterations the gradient magnitudes are averaged over (Eq. 3)."""
    dyn_width: Annotated[int, Field(gt=0, le=L.MAX_IMAGE_SIDE)] = 320
    """Training-image width for the dynamicity pass (reduced resolution)."""
    gov: Literal["rd", "fixed"] = "rd"
    """GOV planning: greedy rate-distortion (§5.4) or fixed length."""
    gov_length: Annotated[int, Field(gt=0, le=10_000)] = 30
    """GOV length in frames when ``gov = "fixed"``; also the longest GOV the RD planner makes."""
    rd_lambda: Annotated[float, Field(gt=0, le=1e12)] = 0.5
    """λ in C = R + λ·D (R in bytes, D the SSE over 8-bit RGB of the ``rd_views`` views).
    0.5 starts a new GOV about when residual frames fall to 30 dB on court and kitchen, and
    keeps 30-frame GOVs while they do not (encode.md); the paper's 0.003 never would."""
    rd_window: Annotated[int, Field(gt=0, le=10_000)] = 5
    """Sliding-window length estimating C_res."""
    quantize: Literal["none", "fp16", "int16"] = "int16"
    """Quantisation of non-colour attributes in residual frames (int16: relative to each
    object's range, scales in log; halves residual geometry at no measurable quality cost)."""
    rig_width: Annotated[int, Field(gt=0, le=L.MAX_IMAGE_SIDE)] = 320
    """Width of the training rig's images (ground truth for distortion and dynamicity)."""
    rd_views: Annotated[int, Field(gt=0, le=1000)] = 6
    """Rig views (evenly spaced) whose summed SSE is a frame's distortion D in GOV planning."""
    quality_views: Annotated[int, Field(gt=0, le=1000)] = 3
    """Cameras of the rig, at the display resolution and between the distortion views, that
    the encoder-only quality (PSNR/SSIM against ground truth) is measured from."""
    seed: Annotated[int, Field(ge=0, le=(1 << 63) - 1)] | None = None
    """Seed of the encoder (training batches and initialisation). None: the scenario's ``seed``.
    A new encoder seed is a new stream; a new run seed alone replays the same one."""

    @model_validator(mode="after")
    def _resolutions(self) -> EncoderConfig:
        if self.base_resolution > self.finest_resolution:
            raise ValueError(
                f"base_resolution ({self.base_resolution}) must not exceed "
                f"finest_resolution ({self.finest_resolution})"
            )
        return self


class DeviceConfig(_Section):
    """The simulated phone."""

    name: str = "galaxy-s24"
    """Device profile: a name from ``vegasim profiles`` or a path to a profile TOML."""
    config: Literal["cpu", "cpu+gpu", "cpu+gpu+npu"] = "cpu+gpu+npu"
    """Processor configuration (paper Table 2): which processors the tasks may use."""
    jitter: bool = True
    """Apply the profile's multiplicative latency jitter."""
    thermal: bool = False
    """Enable the profile's thermal/DVFS throttling model."""


class PlayerConfig(_Section):
    """The view-adaptive player (paper §6)."""

    policy: str = "vega"
    """Scheduling policy (``vegasim profiles`` lists devices; policies: vega, random, all, ...)."""
    target_fps: Annotated[float, Field(ge=1, le=L.MAX_FPS)] = 30.0
    """Frame-rate target: the frame deadline is 1/target_fps."""
    safety_margin: Annotated[float, Field(ge=0, lt=1)] = 0.1
    """Fraction of each budget held back to absorb latency jitter (0 = the paper's rule)."""
    reuse: Literal["colour", "object"] = "colour"
    """What a reused object keeps: its last colours and depth order on current geometry
    (``colour``), or its whole last state including geometry (``object``)."""
    order: Literal["pipeline", "exact"] = "pipeline"
    """Raster blending order: as the pipeline sorted it (stale for reused objects), or
    re-sorted by true depth (separates stale-order from stale-colour error)."""
    vsync_hz: Rate = 0.0
    """Show frames at the next display refresh of this rate (0: as soon as done; else at
    least 1 Hz)."""
    display_hz: Annotated[float, Field(ge=1, le=L.MAX_FPS)] = 60.0
    """The phone panel's refresh rate (not the video's): quality as displayed is scored at
    its refreshes, each showing the last frame whose raster had finished (docs/outputs.md)."""
    policy_params: dict[str, Any] = Field(default_factory=dict)
    """Knobs passed to the policy (its dataclass fields)."""
    stream: str = "vega"
    """Which stream to play: ``vega``, ``3dgs`` (per-frame 3DGS, explicit SH, no hash or MLP)
    or an ablation rung of Fig. 11 (``base``: explicit SH; ``big``: + big hash; ``tiny``:
    + tiny hash; Vega adds dynamicity filtering)."""
    max_fps: Rate = 0.0
    """Frame limiter: start a frame no sooner than 1/max_fps after the previous one started
    (0: none, the loop runs free as Vega's player does; else at least 1 Hz)."""
    loops: Annotated[int, Field(gt=0, le=100_000)] = 1
    """Play the video this many times in a row (long runs from a short stream)."""
    early_cull: bool = True
    """Object-level early culling (paper §6.2). False: no cull task, every object counts as
    visible and is offered to the policy (the raster still drops what is off screen), the
    reading of "Vega (Base) renders every Gaussian" (Table 1)."""
    proximity: Literal["box", "gaussians"] = "box"
    """The distance Eq. 8's ``prox`` is normalised from: to the nearest point of the object's
    bounding box (``box``: 0 for a room the viewer stands in, which then ranks first, as
    the paper's "closer objects have a greater impact" has it for what fills the view), or
    the mean distance to its Gaussians (``gaussians``: the paper's "how close the Gaussians
    forming an object are"; a room around the viewer is a few metres away). Measured both
    ways in docs/benchmarks/player.md."""

    _rates = field_validator("vsync_hz", "max_fps")(_rate)


class OutputConfig(_Section):
    """What a run writes."""

    dir: str = "runs/{name}-{policy}-{device}"
    """Run directory; ``{name}``, ``{policy}``, ``{device}``, ``{config}``, ``{seed}`` expand
    (any other placeholder is an error; write a literal brace twice, ``{{``)."""
    save_frames: bool = False
    """Write rendered and ground-truth images per frame."""
    trace: bool = True
    """Write trace.json (Chrome Trace Event format, for Perfetto)."""
    render: bool = True
    """Decode and rasterize every frame to measure quality (False: timeline only)."""
    fresh_every: Count = 10
    """Every this many shown frames, also measure the all-computed image (every visible
    object decoded fresh): the encoder's own loss beside the scheduling loss (0: never)."""
    display_stride: Annotated[int, Field(strict=True, gt=0, le=1_000_000)] = 1
    """Score quality as displayed at every this many display refreshes (1: all of them;
    docs/outputs.md measures what sampling costs and changes)."""

    @field_validator("dir")
    @classmethod
    def _placeholders(cls, v: str) -> str:
        check_output_dir(v)
        return v
