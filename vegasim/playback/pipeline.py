"""The player's task graph as data: which tasks a frame runs, what releases each, and where.

One :class:`Pipeline` describes the frame (paper §6.2, Fig. 6): a serial part on one
processor (the GOV switch, the reconstruction of the objects whose attributes change, the
early cull), then per computed object a small graph of tasks (Vega: hash → MLP, and the
sort), then the raster of everything drawn. The pipeline names tasks only; the processor
configuration (:class:`vegasim.soc.ProcessorConfig`) says where each runs, and the device
profile which processors exist. :func:`route` joins the three for one run, so that a profile
with another processor, or a configuration without an NPU, plays with no change to the
engine, and :func:`record_processors` gives the processors frames.csv has columns for.

The order of :attr:`Pipeline.objects` is the order one object's tasks are submitted and
their estimates summed into what a policy sees (sort, then hash, then MLP: the floating-point
sums of earlier versions, so the same run gives the same bytes); ``slot`` is their order on
a lane (hash, MLP, sort of one object, objects by rank).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..soc.configs import ProcessorConfig
from ..soc.device import Device
from ..soc.latency import LatencyModel
from ..soc.profile import DeviceProfile
from ..tasks.reconstruct import reconstruct_features
from ..tasks.sort import sort_features

SERIAL_TASKS = ("gov_switch", "reconstruct", "cull")
"""The serial tasks the player knows the rules of (:func:`vegasim.playback.steps.serial_part`):
a GOV switch when the key colour changes, a reconstruction per changed object, the cull."""

Features = Callable[[int], dict[str, float]]
"""An object's cost features (what a latency model reads) from its Gaussian count."""


def gaussian_features(n_gaussians: int) -> dict[str, float]:
    """Cost features of a task linear in an object's Gaussians (hash lookup, MLP)."""
    return {"gaussians": float(n_gaussians)}


@dataclass(frozen=True, slots=True)
class ObjectTask:
    """One task of a computed object.

    ``slot`` orders one object's tasks in its processor's queue (queue key ``(rank,
    slot)``); ``after`` names the task whose end releases this one (None: released at
    dispatch); ``placed``: it always runs on the processor the policy chose (else where the
    configuration puts it: with the placement, or on a processor of its own);
    ``hash_colour``: only a hash-coded stream needs it (an explicit-SH stream has nothing to
    decode)."""

    name: str
    slot: int
    after: str | None = None
    placed: bool = True
    hash_colour: bool = False
    features: Features = gaussian_features


@dataclass(frozen=True)
class Pipeline:
    """A frame's tasks (see the module docstring): ``serial`` in queue order, ``objects``
    per computed object, ``raster`` last; ``reconstruct`` is the serial task run once per
    changed object."""

    serial: tuple[str, ...]
    objects: tuple[ObjectTask, ...]
    raster: str = "raster"
    reconstruct: str = "reconstruct"
    reconstruct_features: Features = reconstruct_features

    def __post_init__(self) -> None:
        unknown = [n for n in self.serial if n not in SERIAL_TASKS]
        if unknown:
            raise ValueError(
                f"pipeline: serial task(s) {unknown}; known: {', '.join(SERIAL_TASKS)}"
            )
        names = [t.name for t in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"pipeline: object tasks named twice in {names}")
        for t in self.objects:
            if t.after is not None and t.after not in names:
                raise ValueError(
                    f"pipeline: {t.name!r} comes after {t.after!r}, which is not an object task"
                )
        if len({t.slot for t in self.objects}) != len(self.objects):
            raise ValueError("pipeline: two object tasks share a queue slot")


VEGA = Pipeline(
    serial=("gov_switch", "reconstruct", "cull"),
    objects=(
        ObjectTask("sort", slot=2, features=sort_features),
        ObjectTask("hash", slot=0, hash_colour=True),
        ObjectTask("mlp", slot=1, after="hash", placed=False, hash_colour=True),
    ),
)
"""Vega's player: per object, the hash lookup releases the MLP; the sort is independent."""


@dataclass(frozen=True)
class Routing:
    """A pipeline resolved for one run: the object tasks the stream needs, their
    dependents, and the processor of every task under the run's configuration."""

    pipeline: Pipeline
    placement: tuple[str, ...]
    """Processors a policy may place an object on."""
    tasks: tuple[ObjectTask, ...]
    """The object tasks this stream's colour coding needs, in submission order."""
    roots: tuple[ObjectTask, ...]
    """Those released at dispatch."""
    children: Mapping[str, tuple[ObjectTask, ...]]
    """Task name -> the tasks its end releases."""
    own: Mapping[str, str | None]
    """Task name -> the processor it runs on whatever the placement (None: the placement's)."""
    serial_on: Mapping[str, str]
    raster_on: str
    offload: bool
    """Whether some object task of the pipeline has a processor of its own under this
    configuration (the MLP on the NPU), whatever the stream: what :attr:`View.mlp_on_npu`
    says."""
    features: Mapping[str, Features] = field(default_factory=dict)
    """Every per-object task (the reconstruction too) -> its cost features, for the
    estimate table."""

    def processor(self, task: ObjectTask, placed: str) -> str:
        """Where ``task`` of an object placed on ``placed`` runs."""
        own = self.own[task.name]
        return placed if own is None else own

    def with_placement(self) -> tuple[ObjectTask, ...]:
        """The tasks that run on the processor an object is placed on."""
        return tuple(t for t in self.tasks if self.own[t.name] is None)

    def offloaded(self) -> tuple[ObjectTask, ...]:
        """The tasks that run on a processor of their own."""
        return tuple(t for t in self.tasks if self.own[t.name] is not None)


def route(pipeline: Pipeline, config: ProcessorConfig, hash_colour: bool) -> Routing:
    """``pipeline`` under processor configuration ``config`` for a stream with hash-coded
    colour or not."""
    missing = [
        n
        for n in (*pipeline.serial, *(t.name for t in pipeline.objects), pipeline.raster)
        if n not in config.allowed
    ]
    if missing:
        raise ValueError(f"configuration {config.name!r} says nothing of task(s) {missing}")
    tasks = tuple(t for t in pipeline.objects if hash_colour or not t.hash_colour)
    names = {t.name for t in tasks}
    own = {t.name: (None if t.placed else config.own_processor(t.name)) for t in pipeline.objects}
    children = {t.name: tuple(c for c in tasks if c.after == t.name) for t in tasks}
    roots = tuple(t for t in tasks if t.after is None or t.after not in names)
    feats = {t.name: t.features for t in pipeline.objects}
    feats[pipeline.reconstruct] = pipeline.reconstruct_features
    return Routing(
        pipeline=pipeline,
        placement=tuple(config.compute_processors),
        tasks=tasks,
        roots=roots,
        children=MappingProxyType(children),
        own=MappingProxyType(own),
        serial_on=MappingProxyType({n: config.runs_on(n) for n in pipeline.serial}),
        raster_on=config.runs_on(pipeline.raster),
        offload=any(v is not None for v in own.values()),
        features=MappingProxyType(feats),
    )


def record_processors(
    profile: DeviceProfile, pipeline: Pipeline = VEGA
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The processors frames.csv has columns for, from a device profile: (those a policy
    could place an object on: a latency model for every placed task of ``pipeline``; every
    processor), each in the profile's order. For the shipped profiles: (cpu, gpu) and (cpu,
    gpu, npu), today's column names."""
    procs: Sequence[str] = tuple(profile.processors)
    placed = [t.name for t in pipeline.objects if t.placed]
    placeable = tuple(p for p in procs if all(profile.has(t, p) for t in placed))
    return placeable, tuple(procs)


class Estimates:
    """Per-object task features and latency estimates of one run (constant over it: Gaussian
    counts do not change), and the per-object estimates a policy sees."""

    __slots__ = ("models", "features", "table", "view_ms", "own_ms")

    def __init__(self, device: Device, routing: Routing, gaussians: np.ndarray) -> None:
        self.models: dict[tuple[str, str], LatencyModel] = {
            key: device.model(*key) for key in device.profile.models
        }
        self.features: dict[str, list[dict[str, float]]] = {
            name: [f(int(n)) for n in gaussians] for name, f in routing.features.items()
        }
        # Every per-object task on every processor it has a model for, in ms.
        self.table: dict[tuple[str, str, int], float] = {}
        for name, feats in self.features.items():
            for p in device.processors:
                m = self.models.get((name, p))
                if m is not None:
                    for i, f in enumerate(feats):
                        self.table[(name, p, i)] = m.predict_ms(**f)
        here, away = routing.with_placement(), routing.offloaded()
        tab = self.table
        self.view_ms: list[Mapping[str, float]] = [
            MappingProxyType({p: sum(tab[(t.name, p, i)] for t in here) for p in routing.placement})
            for i in range(len(gaussians))
        ]
        """Object index -> placement processor -> the tasks that run there, summed (ms)."""
        self.own_ms: list[float] | None = None
        """Object index -> the offloaded tasks on their own processor, summed (ms); None when
        no task is offloaded."""
        if away:
            self.own_ms = [
                sum(tab[(t.name, routing.own[t.name] or "", i)] for t in away)
                for i in range(len(gaussians))
            ]
