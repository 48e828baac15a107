"""One frame of the player as named steps, each a plain function of frozen values.

The engine (:mod:`.engine`) runs them in this order, holding simulated time only where a
step needs the processors (the serial part and the object tasks, :mod:`.dispatch`):

1. :func:`serial_part`: the frame's serial CPU tasks (GOV switch, reconstruction of the
   objects whose attributes change, early cull) from what the player holds
   (:class:`Playhead`) → :class:`SerialPart`;
2. :func:`cull` and :func:`rank`: the visible objects and Eq. 8's terms → :class:`Ranked`;
3. :func:`frame_budget`: the serial part's and the raster's estimates against the frame
   period → :class:`Budget`;
4. :func:`make_view` and :func:`decide`: the policy's :class:`~vegasim.policies.View` and its
   checked decision in queue order → :class:`Plan`;
5. dispatch (:mod:`.dispatch`), then :meth:`ObjectResults.draw`: what the raster draws →
   :class:`Drawn`;
6. :func:`frame_record` and :func:`object_records`: the rows of frames.csv and objects.csv.

Nothing here touches the DES, the trace or a file, so each step can be tested on its own
(tests/test_engine_steps.py).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from ..camera import Camera
from ..policies.base import (
    REUSE,
    Decision,
    ErrorProbe,
    ObjectView,
    View,
    fresh_first,
    validate_decision,
)
from ..tasks.cull import cull_features, visible_boxes
from ..tasks.priority import DELTA, box_distance, priority, proximity
from ..tasks.raster import estimate_tile_pairs
from ..tasks.reconstruct import gov_switch_features
from .layout import StreamLayout
from .pipeline import SERIAL_TASKS
from .records import FrameRecord, ObjectRecord, Quality


@dataclass(frozen=True, slots=True)
class Playhead:
    """What the player holds from its last frame: the chunk it entered (GOV and loop), the
    key colour in use (loop, key frame) and the video frame it rebuilt."""

    chunk: int = -1
    key: tuple[int, int] = (-1, -1)
    video_frame: int = -1


class SerialTask(NamedTuple):
    """One task of the serial part: its features, and the object it concerns (id and index;
    -1 for a task of the whole frame). A named tuple: a frame has one per changed object."""

    name: str
    features: Mapping[str, float]
    obj: int = -1
    obj_index: int = -1


@dataclass(frozen=True, slots=True)
class SerialPart:
    """The frame's serial tasks in queue order, whether it switches key colour, and what the
    player holds after it."""

    tasks: tuple[SerialTask, ...]
    switch: bool
    playhead: Playhead


def serial_part(
    layout: StreamLayout,
    held: Playhead,
    v: int,
    chunk: int,
    *,
    early_cull: bool,
    reconstruct_features: Sequence[Mapping[str, float]],
    order: Sequence[str] = SERIAL_TASKS,
) -> SerialPart:
    """The serial part of a frame showing video frame ``v`` of ``chunk``: a GOV switch when
    the key colour changes (and has bytes to load), a reconstruction of every object on
    entering a chunk, of the objects frame ``v`` stores otherwise (none when ``v`` is shown
    again), and the cull when early culling is on; in ``order``."""
    lay = layout
    entering = chunk != held.chunk
    key = (chunk // lay.n_govs, int(lay.colour_key[v]))
    switch = bool(lay.colour_key[v] >= 0 and key != held.key and lay.colour_key_bytes[v] > 0)
    if entering:
        changed = np.ones(lay.n_objects, bool)
    elif v != held.video_frame:
        changed = lay.stored[v]
    else:  # the same video frame again (a new view of it): nothing to rebuild
        changed = np.zeros(lay.n_objects, bool)
    tasks: list[SerialTask] = []
    for name in order:
        if name == "gov_switch" and switch:
            tasks.append(SerialTask(name, gov_switch_features(int(lay.colour_key_bytes[v]))))
        elif name == "reconstruct":
            tasks += [
                SerialTask(name, reconstruct_features[i], int(lay.object_ids[i]), int(i))
                for i in np.flatnonzero(changed).tolist()
            ]
        elif name == "cull" and early_cull:
            tasks.append(SerialTask(name, cull_features(lay.n_objects)))
    return SerialPart(tuple(tasks), switch, Playhead(chunk, key, v))


def cull(layout: StreamLayout, v: int, camera: Camera, *, early_cull: bool) -> np.ndarray:
    """Indices [V] of the objects whose boxes at frame ``v`` meet the view frustum (every
    object without early culling)."""
    if not early_cull:
        return np.arange(layout.n_objects, dtype=np.intp)  # what flatnonzero of all-True gives
    return np.flatnonzero(visible_boxes(layout.boxes[v], camera.frustum_planes()))


@dataclass(frozen=True, slots=True)
class Ranked:
    """The visible objects of a frame with Eq. 8's terms (arrays [V] over ``visible``, in
    object order) and the distance of every object [K]."""

    visible: np.ndarray  # [V] int64 object indices
    distance_all: np.ndarray  # [K] float64
    distance: np.ndarray  # [V]
    prox: np.ndarray  # [V]
    fresh: np.ndarray  # [V] bool: no results yet
    age: np.ndarray  # [V] shown frames since last computed (0 when fresh)
    dyn: np.ndarray  # [V]
    prio: np.ndarray  # [V] Eq. 8
    tile_pairs: np.ndarray  # [V] estimated Gaussian-tile pairs


def rank(
    layout: StreamLayout,
    v: int,
    k: int,
    visible: np.ndarray,
    camera: Camera,
    *,
    proximity_by: str,
    has_result: np.ndarray,
    last_k: np.ndarray,
) -> Ranked:
    """Eq. 8 for the visible objects of frame ``k`` (video frame ``v``): dynamicity of the
    GOV, proximity by box or by Gaussians (``player.proximity``), age since last computed."""
    lay = layout
    boxes = lay.boxes[v]
    if proximity_by == "gaussians":
        dist_all = lay.distance(v, camera.position)
    else:
        dist_all = box_distance(boxes, camera.position)
    dist = dist_all[visible]
    prox = proximity(dist)
    fresh = ~has_result[visible]
    age = np.where(fresh, 0, k - last_k[visible])
    dyn = lay.dyn[lay.gov_of(v), visible]
    prio = priority(dyn, prox, age, DELTA)
    tp = estimate_tile_pairs(
        lay.gaussians[visible], lay.mean_scale[visible], boxes[visible], camera
    )
    return Ranked(visible, dist_all, dist, prox, fresh, age, dyn, prio, tp)


@dataclass(frozen=True, slots=True)
class Budget:
    """The frame's estimated serial part and raster (``fixed_ms``) and what is left of the
    period for the policy on each placement processor."""

    fixed_ms: float
    budgets_ms: Mapping[str, float]


def frame_budget(
    serial_ms: float,
    raster_ms: float,
    *,
    period_ms: float,
    placement: Sequence[str],
    safety_margin: float,
) -> Budget:
    """``budget = (period − serial − raster) · (1 − margin)`` on every placement processor."""
    fixed_ms = serial_ms + raster_ms
    raw = max(0.0, period_ms - fixed_ms)
    return Budget(fixed_ms, MappingProxyType({p: raw * (1.0 - safety_margin) for p in placement}))


def make_view(
    k: int,
    v: int,
    layout: StreamLayout,
    ranked: Ranked,
    budget: Budget,
    *,
    est_ms: Sequence[Mapping[str, float]],
    own_ms: Sequence[float] | None,
    reuse_error: Any,
    placement: tuple[str, ...],
    offload: bool,
    period_ms: float,
    safety_margin: float,
    observed: Mapping[str, float | None],
    probe: ErrorProbe | None = None,
) -> View:
    """The policy's view of frame ``k``: each visible object with its terms and estimates
    (``est_ms[i]`` per placement processor, ``own_ms[i]`` on the offloaded tasks' processor,
    ``reuse_error(i)`` learnt from the images), the budgets and the last frame's ratios; and
    ``probe``, the frame's image measurements for a policy that declares ``needs_probe``."""
    r = ranked
    vis = r.visible
    # Whole arrays to Python scalars at once (tolist gives what float()/int()/bool() of each
    # element gives), then one ObjectView per visible object.
    idx = vis.tolist()
    own = [float(own_ms[i]) for i in idx] if own_ms is not None else [None] * len(idx)
    objs = tuple(
        map(
            ObjectView,
            layout.object_ids[vis].tolist(),
            r.dyn.astype(np.float64, copy=False).tolist(),
            r.prox.astype(np.float64, copy=False).tolist(),
            r.age.astype(np.int64, copy=False).tolist(),
            r.fresh.astype(bool, copy=False).tolist(),
            layout.gaussians[vis].astype(np.int64, copy=False).tolist(),
            r.distance.astype(np.float64, copy=False).tolist(),
            r.prio.astype(np.float64, copy=False).tolist(),
            [est_ms[i] for i in idx],
            own,
            [reuse_error(i) for i in idx],
        )
    )
    return View(
        k,
        v,
        objs,
        budget.budgets_ms,
        placement,
        offload,
        DELTA,
        period_ms,
        budget.fixed_ms,
        safety_margin,
        MappingProxyType(dict(observed)),
        probe,
    )


@dataclass(frozen=True, slots=True)
class Plan:
    """The checked decision, the computed objects in the order their tasks queue, and the
    processor each of them is placed on (``decision`` of each, in that order)."""

    decision: Decision
    computed: tuple[ObjectView, ...]
    placed_on: tuple[str, ...]

    @staticmethod
    def of(decision: Decision, computed: Sequence[ObjectView]) -> Plan:
        """The plan of ``decision`` with ``computed`` in queue order."""
        return Plan(decision, tuple(computed), tuple([decision[o.id] for o in computed]))


def decide(
    policy: Any, state: dict[str, Any], view: View, *, name: str, preroll: bool = False
) -> Plan:
    """Ask the policy (the pre-roll places every visible object itself: :func:`balanced`),
    check the answer, and order the computed objects: the decision's own order, else Eq. 8's
    with fresh objects first."""
    if preroll:
        decision = balanced(view)
    else:
        decision = validate_decision(policy.decide(view, state), view, name)
    order: tuple[int, ...] | None = decision.order
    if order is not None:
        by_id = view.by_id()
        computed = tuple(by_id[i] for i in order)
    else:
        computed = tuple(
            fresh_first([o for o in view.objects if decision[o.id] != REUSE], key=lambda o: o.prio)
        )
    return Plan.of(decision, computed)


def balanced(view: View) -> Decision:
    """The pre-roll's placement: every visible object, largest first, to the processor whose
    estimated load would end first (longest-processing-time list scheduling)."""
    load = {p: 0.0 for p in view.processors}
    out = {}
    for o in sorted(view.objects, key=lambda o: (-max(o.est_ms.values()), o.id)):
        p = min(view.processors, key=lambda p: (load[p] + o.est_ms[p], view.processors.index(p)))
        load[p] += o.est_ms[p]
        out[o.id] = p
    return Decision(out)


@dataclass(frozen=True, slots=True)
class Drawn:
    """What the raster draws: the visible objects with results (ids), their Gaussians and
    estimated tile pairs."""

    ids: tuple[int, ...]
    gaussians: int
    tile_pairs: float


class ObjectResults:
    """Which objects have results and the shown frame each was last computed in (the
    player's per-object state between frames)."""

    __slots__ = ("has_result", "last_k")

    def __init__(self, n_objects: int) -> None:
        self.has_result = np.zeros(n_objects, bool)
        self.last_k = np.full(n_objects, -(1 << 40), np.int64)

    def computed(self, indices: Sequence[int], k: int) -> None:
        """Objects ``indices`` were computed in frame ``k``."""
        if len(indices):
            idx = np.asarray(indices, np.intp)
            self.has_result[idx] = True
            self.last_k[idx] = k

    def draw(self, layout: StreamLayout, ranked: Ranked) -> Drawn:
        """The visible objects that have results now."""
        vis = ranked.visible
        mask = self.has_result[vis]
        return Drawn(
            tuple(layout.object_ids[vis[mask]].tolist()),
            int(layout.gaussians[vis][mask].sum()),
            float(ranked.tile_pairs[mask].sum()),
        )


@dataclass(frozen=True, slots=True)
class FrameTiming:
    """A frame's instants (simulated ns): start, decision (the serial part's end), the
    raster's end and the display."""

    start_ns: int
    decide_ns: int
    end_ns: int
    display_ns: int


def frame_record(
    *,
    k: int,
    v: int,
    gov: int,
    timing: FrameTiming,
    period_ns: int,
    stall_ms: float,
    n_objects: int,
    view: View,
    plan: Plan,
    drawn: Drawn,
    switch: bool,
    busy_ns: Mapping[str, int],
    placeable: Sequence[str],
    processors: Sequence[str],
    buffer_s: float,
    quality: Quality | None,
) -> FrameRecord:
    """frames.csv's row of a shown frame; per-processor figures for ``placeable`` (objects,
    budgets, plans) and every processor (busy time)."""
    t, q = timing, quality
    computed = plan.computed
    planned = {p: 0.0 for p in view.processors}
    placed = {p: 0 for p in placeable}
    for o, p in zip(computed, plan.placed_on, strict=True):
        planned[p] += o.est_ms[p]
        if p in placed:
            placed[p] += 1
    n_vis = len(view.objects)
    return FrameRecord(
        frame=k,
        video_frame=v,
        gov=gov,
        start_ns=t.start_ns,
        decide_ns=t.decide_ns,
        end_ns=t.end_ns,
        display_ns=t.display_ns,
        latency_ms=(t.end_ns - t.start_ns) / 1e6,
        motion_to_photon_ms=(t.display_ns - t.start_ns) / 1e6,
        deadline_met=(t.end_ns - t.start_ns) <= period_ns,
        stall_before_ms=stall_ms,
        objects_visible=n_vis,
        objects_computed=len(computed),
        objects_reused=len(drawn.ids) - len(computed),
        objects_culled=n_objects - n_vis,
        objects_undrawn=n_vis - len(drawn.ids),
        gov_switch=bool(switch),
        fixed_ms=view.fixed_ms,
        gaussians_drawn=drawn.gaussians,
        tile_pairs_est=round(drawn.tile_pairs, 3),
        buffer_s=buffer_s,
        objects_on=MappingProxyType(placed),
        budget_ms=MappingProxyType({p: view.budgets_ms.get(p) for p in placeable}),
        planned_ms=MappingProxyType({p: planned.get(p) for p in placeable}),
        busy_ms=MappingProxyType({p: busy_ns.get(p, 0) / 1e6 for p in processors}),
        tile_pairs_real=q.tile_pairs_real if q else None,
        psnr_db=q.psnr_db if q else None,
        ssim=q.ssim if q else None,
        delta_e2000=q.delta_e2000 if q else None,
        psnr_fresh_db=q.psnr_fresh_db if q else None,
        ssim_fresh=q.ssim_fresh if q else None,
        delta_e2000_fresh=q.delta_e2000_fresh if q else None,
    )


def object_records(
    k: int,
    v: int,
    layout: StreamLayout,
    view: View,
    decision: Decision,
    drawn: Drawn,
    distance_all: np.ndarray,
    mse: Mapping[int, float],
) -> list[ObjectRecord]:
    """objects.csv's rows of a shown frame, one per object of the stream, in id order."""
    lay = layout
    by_id = {o.id: o for o in view.objects}
    drawn_set = set(drawn.ids)
    gov = lay.gov_of(v)
    recs = []
    dyn = lay.dyn[gov].astype(np.float64, copy=False).tolist()
    gaussians = lay.gaussians.astype(np.int64, copy=False).tolist()
    dist = np.asarray(distance_all, np.float64).tolist()
    for i, oid in enumerate(lay.object_ids.tolist()):
        o = by_id.get(oid)
        if o is None:
            recs.append(
                ObjectRecord(
                    frame=k,
                    video_frame=v,
                    object=oid,
                    state="culled",
                    visible=False,
                    prio=None,
                    dyn=dyn[i],
                    prox=None,
                    age=None,
                    gaussians=gaussians[i],
                    distance=dist[i],
                    est_ms=None,
                    mse=None,
                )
            )
            continue
        p = decision[oid]
        state = p if p != REUSE else ("reuse" if oid in drawn_set else "undrawn")
        recs.append(
            ObjectRecord(
                frame=k,
                video_frame=v,
                object=oid,
                state=state,
                visible=True,
                prio=o.prio,
                dyn=o.dyn,
                prox=o.prox,
                age=o.age,
                gaussians=o.gaussians,
                distance=o.distance,
                est_ms=o.est_ms[p] if p != REUSE else None,
                mse=mse.get(oid),
            )
        )
    return recs
