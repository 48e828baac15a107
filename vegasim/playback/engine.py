"""The player as DES processes on the simulated device (paper §6; docs/player.md).

Processes (all on one :class:`vegasim.core.Environment`, times in integer ns):

* ``link`` (:class:`vegasim.network.Link`): downloads the GOV chunks in order.
* one **lane server** per processor lane (:mod:`.lanes`): it pulls the highest-priority
  ready task from its processor's queue, holds the lane for the latency model's *actual*
  time (jitter, thermal speed), then releases the task's dependents.
* ``player``: the frame clock. Each frame it submits the serial CPU part (GOV switch,
  reconstruction of the objects whose attributes change, culling), waits for the cull, culls
  and ranks for real, asks the policy (which sees *estimates*), submits every computed
  object's hash, MLP and sort with queue key = the object's rank (hash, then MLP, then sort
  of one object), and when every task of the frame is done, the raster on the GPU. The frame
  is shown when the raster ends (or at the next display refresh); the next frame starts then.

Frame clock: playback starts (``t0``) once ``network.startup_s`` of video has arrived and the
pre-roll has computed every visible object of video frame 0. Media time is
``now − t0 − stalled``; a frame shows the video frame and viewpoint of its start time, so
video frames that fall between two shown frames are skipped. A frame whose GOV has not
arrived stalls: media time pauses until it has. The run gives up when simulated time passes
the video's length plus ``network.stall_allowance_s`` (a dead link never hangs a run).
"""

from __future__ import annotations

import math
from itertools import count
from types import MappingProxyType
from typing import Any, Callable, Generator, Protocol, Sequence

import numpy as np

from ..camera import Camera
from ..core import AnyOf, Environment
from ..errors import UserError
from ..network import NS, BandwidthTrace, Chunk, Link
from ..policies.base import REUSE, Decision, ObjectView, View, fresh_first, validate_decision
from ..soc.device import Device
from ..tasks.cull import cull_features, visible_boxes
from ..tasks.priority import DELTA, box_distance, priority, proximity
from ..tasks.raster import estimate_tile_pairs, raster_features
from ..tasks.reconstruct import gov_switch_features, reconstruct_features
from ..tasks.sort import sort_features
from .lanes import Lanes, Task
from .layout import StreamLayout
from .records import FrameRecord, ObjectRecord, Quality
from .settings import PlayerSettings


class CameraSource(Protocol):
    def camera_at(self, t_s: float) -> Camera: ...


class QualityHooks(Protocol):
    """The real computation beside the timeline (:mod:`vegasim.playback.quality`)."""

    def compute(self, frame: int, video_frame: int, camera: Camera, objects: Sequence[int]) -> None:
        """Decode and sort ``objects`` at this frame and view (the policy computed them)."""

    def show(self, frame: int, video_frame: int, camera: Camera, visible: Sequence[int],
             drawn: Sequence[int], computed: Sequence[int], truth_frame: int) -> Quality:
        """Rasterize the drawn objects of ``video_frame`` in pipeline order and measure them
        against the ground truth of ``truth_frame``, the media frame the viewer should see
        (the same frame unless ``video_frame`` conceals a corrupt GOV)."""


class Sink(Protocol):
    def frame(self, rec: FrameRecord) -> None: ...

    def objects(self, recs: list[ObjectRecord]) -> None: ...


class _FrameRun:
    """Book-keeping of one frame's tasks (the lanes add each task's actual and estimated ns to
    ``act_ns`` and ``est_ns`` by processor as it ends)."""

    __slots__ = ("k", "v", "truth", "outstanding", "done", "act_ns", "est_ns", "last_end", "raster", "preroll",
                 "raster_cb")

    def __init__(self, k: int, v: int, env: Environment, preroll: bool, truth: int):
        self.k, self.v, self.truth, self.preroll = k, v, truth, preroll
        self.outstanding = 0
        self.done = env.event()
        self.act_ns: dict[str, int] = {}
        self.est_ns: dict[str, int] = {}
        self.last_end: dict[int, Task] = {}
        self.raster: Task | None = None
        self.raster_cb: Callable[[], None] | None = None


class Engine:
    """One run's player on ``device`` (see the module docstring). :meth:`run` returns when
    playback ends; results go to ``sink``, the trace to ``trace``."""

    def __init__(self, env: Environment, device: Device, layout: StreamLayout, policy: Any,
                 cameras: CameraSource, settings: PlayerSettings, bandwidth: BandwidthTrace, *,
                 seed: int, sink: Sink, trace: Any, quality: QualityHooks | None = None,
                 progress: Callable[[int], None] | None = None, corrupt: dict[int, str] | None = None,
                 on_corrupt: str = "stop") -> None:
        self.env, self.device, self.layout, self.policy = env, device, layout, policy
        self.cameras, self.s, self.sink, self.trace, self.quality = cameras, settings, sink, trace, quality
        self.progress = progress
        self.corrupt = dict(corrupt or {})
        self.on_corrupt = on_corrupt
        self.concealed_govs: set[int] = set()
        self.frames_concealed = 0
        self.policy_name = getattr(policy, "name", type(policy).__name__)
        self.policy_state = policy.initialize_state(seed)
        cfg = device.config
        self.procs = tuple(cfg.compute_processors)
        self.mlp_on_npu = cfg.mlp_on_npu
        self.hash_colour = layout.colour == "hash"
        self.period_ns = int(round(NS / settings.target_fps))
        self.pixels = settings.width * settings.height
        self._flow = count(1)
        self.lanes = Lanes(env, device, trace)
        self._prepare_estimates()
        # Per-object running state.
        k = layout.n_objects
        self.last_k = np.full(k, -(1 << 40), np.int64)  # shown frame last computed
        self.has_result = np.zeros(k, bool)
        # Measured image-MSE shares (rendering runs): the last when drawn reused, the last
        # when computed; a policy sees their difference, what computing the object would save.
        self.reuse_share: list[float | None] = [None] * k
        self.fresh_share: list[float | None] = [None] * k
        self.cur_gov = -1
        self.cur_key: tuple[int, int] = (-1, -1)
        self.cur_v = -1
        self.observed: dict[str, float | None] = {p: None for p in device.processors}
        # Network.
        f, g = layout.n_frames, layout.n_govs
        chunks = []
        for loop in range(settings.loops):
            for i in range(g):
                a, b = layout.gov_frames(i)
                chunks.append(Chunk(loop * g + i, int(layout.chunk_bytes[i]), self._media_ns(loop * f + a),
                                    self._media_ns(loop * f + b), layout.chunk_names[i]))
        self.total_frames = f * settings.loops
        self.link = Link(env, chunks, bandwidth, rtt_ms=settings.rtt_ms, buffer_s=settings.buffer_s,
                         on_level=self._on_level, on_arrival=self._on_arrival)
        self.bound_ns = self._media_ns(self.total_frames) + int(round(settings.stall_allowance_s * NS))
        # Results.
        self.t0: int | None = None
        self.stall_ns = 0
        self.stalls = 0
        self.gave_up = False
        self.frames_shown = 0
        self.last_display_ns = 0
        self.latencies_ms: list[float] = []
        self.mtp_ms: list[float] = []
        self.deadlines_met = 0
        self.computed_sum = 0
        self.tile_pairs_est_sum = 0.0
        self.video_frames_shown: set[int] = set()
        self.quality_rows: list[Quality] = []
        self.player = env.process(self._player(), name="player")

    # ---------------------------------------------------------------- estimates
    def _prepare_estimates(self) -> None:
        """Per-object task features and the estimates a policy sees (constant over the run:
        Gaussian counts do not change)."""
        dev, lay = self.device, self.layout
        self.m = {key: dev.model(*key) for key in dev.profile.models}
        n = lay.gaussians
        self.f_gauss = [{"gaussians": float(x)} for x in n]
        self.f_sort = [sort_features(int(x)) for x in n]
        self.f_recon = [reconstruct_features(int(x)) for x in n]
        est: list[MappingProxyType] = []
        self.est_npu = np.zeros(len(n))
        for i in range(len(n)):
            e = {}
            for p in self.procs:
                t = self.m[("sort", p)].predict_ms(**self.f_sort[i])
                if self.hash_colour:
                    t += self.m[("hash", p)].predict_ms(**self.f_gauss[i])
                    if not self.mlp_on_npu:
                        t += self.m[("mlp", p)].predict_ms(**self.f_gauss[i])
                e[p] = t
            est.append(MappingProxyType(e))
            if self.mlp_on_npu and self.hash_colour:
                self.est_npu[i] = self.m[("mlp", "npu")].predict_ms(**self.f_gauss[i])
        self.est = est
        # Estimates of every per-object task on every processor it may run on, in ms.
        self.est_ms_tab: dict[tuple[str, str, int], float] = {}
        for i in range(len(n)):
            for task, feats in (("hash", self.f_gauss[i]), ("mlp", self.f_gauss[i]), ("sort", self.f_sort[i]),
                                ("reconstruct", self.f_recon[i])):
                for p in dev.processors:
                    if (task, p) in self.m:
                        self.est_ms_tab[(task, p, i)] = self.m[(task, p)].predict_ms(**feats)

    def _reuse_error(self, i: int) -> float | None:
        """What reusing object ``i`` cost the image when last measured: its share of the image
        MSE when drawn reused, less its share when last computed (the encoder's own error,
        which computing cannot remove); None until it has been seen reused."""
        r = self.reuse_share[i]
        if r is None:
            return None
        f = self.fresh_share[i]
        return r if f is None else max(0.0, r - f)

    # ---------------------------------------------------------------- clock helpers
    def _media_ns(self, v: int) -> int:
        return int(round(v * NS / self.layout.fps))

    def _frame_at(self, media_ns: int) -> int:
        v = int(media_ns * self.layout.fps // NS)
        while self._media_ns(v + 1) <= media_ns:
            v += 1
        while v > 0 and self._media_ns(v) > media_ns:
            v -= 1
        return v

    def _display(self, end_ns: int) -> int:
        hz = self.s.vsync_hz
        if hz <= 0:
            return end_ns
        p = NS / hz
        return int(math.ceil(end_ns / p - 1e-9) * p)

    def _submit(self, t: Task) -> Task:
        return self.lanes.submit(t)

    def _task(self, run: "_FrameRun", task: str, proc: str, feats: dict, key: tuple, obj: int,
              then: Callable[[Task], None], i: int = -1) -> Task:
        """A task of ``run``; per-object tasks (object index ``i``) take their estimate from the
        table built once in :meth:`_prepare_estimates`."""
        est = self.est_ms_tab.get((task, proc, i)) if i >= 0 else None
        return Task(task, proc, self.m[(task, proc)], feats, key, run.k, obj,
                    int(feats.get("gaussians", 0)), then, run, est)

    # ---------------------------------------------------------------- network callbacks
    def _on_level(self, now: int, buffered_ns: int) -> None:
        self.trace.counter("buffer", now, {"seconds": round(buffered_ns / NS, 6)})

    def _on_arrival(self, a: Any) -> None:
        c = self.link.chunks[a.index]
        self.trace.slice("network", f"chunk {c.name}", a.request_ns, a.end_ns,
                         {"chunk": a.index, "bytes": a.nbytes}, cat="network")

    def _await(self, chunk: int) -> Generator:
        """Wait for ``chunk`` (or give up at the run's bound); returns whether it arrived."""
        ev = self.link.arrived[chunk]
        if ev.triggered:
            return True
        left = self.bound_ns - self.env.now
        if left <= 0:
            return False
        yield AnyOf(self.env, [ev, self.env.timeout(left)])
        return ev.triggered

    # ---------------------------------------------------------------- player
    def run(self) -> None:
        """Run until playback ends; a :class:`UserError` raised inside the simulation (a
        corrupt chunk, a bad decision) comes out as itself."""
        from ..core import SimulationError
        from ..errors import UserError

        try:
            self.env.run(until=self.player)
        except SimulationError as e:
            if isinstance(e.__cause__, UserError):
                raise e.__cause__ from None
            raise
        self.lanes.flush_counters()

    def _shown_frame(self, v_abs: int) -> int:
        """The video frame to show for media frame ``v_abs``: itself, or, inside a corrupt
        GOV that is concealed, the last frame of the last good GOV before it."""
        lay = self.layout
        v = v_abs % lay.n_frames
        g = lay.gov_of(v)
        if g not in self.corrupt:
            return v
        if self.on_corrupt != "conceal":
            raise UserError(f"{self.corrupt[g]}; set network.on_corrupt = \"conceal\" to play on",
                            where="stream")
        good = [i for i in range(g - 1, -1, -1) if i not in self.corrupt]
        if not good:
            raise UserError(f"{self.corrupt[g]}; no earlier good GOV to conceal it with", where="stream")
        self.concealed_govs.add(g)
        self.frames_concealed += 1
        return lay.gov_frames(good[0])[1] - 1

    def _player(self) -> Generator:
        env, s = self.env, self.s
        ok = yield from self._await(0)
        if ok:
            self._shown_frame(0)
            yield from self._frame(-1, 0, 0, self.cameras.camera_at(0.0), preroll=True)
            need = next((c.index for c in self.link.chunks if c.media_end_ns >= int(s.startup_s * NS)),
                        len(self.link.chunks) - 1)
            ok = yield from self._await(need)
        if not ok:
            self.gave_up = True
            self.end_ns = env.now
            return
        self.t0 = t0 = env.now
        self.last_display_ns = t0
        k = 0
        while True:
            v_abs = self._frame_at(env.now - t0 - self.stall_ns)
            if v_abs >= self.total_frames:
                break
            chunk = self.layout.gov_of(v_abs % self.layout.n_frames) + (v_abs // self.layout.n_frames) * self.layout.n_govs
            stall_ns = 0
            # The link learns where the playhead is before the player waits on it: a buffer
            # smaller than a GOV only frees room when the playhead reaches the chunk's end.
            self.link.playhead_moved(env.now - t0 - self.stall_ns)
            if not self.link.arrived[chunk].triggered:
                t_stall = env.now
                self.stalls += 1
                ok = yield from self._await(chunk)
                stall_ns = env.now - t_stall
                self.stall_ns += stall_ns
                self.trace.slice("player", "stall", t_stall, env.now, {"chunk": chunk}, cat="stall")
                if not ok:
                    self.gave_up = True
                    break
            self.link.playhead_moved(env.now - t0 - self.stall_ns)
            v_show = self._shown_frame(v_abs)
            if v_show != v_abs % self.layout.n_frames:
                chunk = self.cur_gov  # concealed: nothing new to reconstruct or switch to
            cam = self.cameras.camera_at((env.now - t0) / NS)
            start = env.now
            rec = yield from self._frame(k, v_show, chunk, cam, stall_ms=stall_ns / 1e6,
                                         truth=v_abs % self.layout.n_frames)
            if rec.display_ns > env.now:
                yield env.timeout(rec.display_ns - env.now)
            if s.max_fps > 0:
                earliest = start + math.ceil(NS / s.max_fps)
                if earliest > env.now:
                    yield env.timeout(earliest - env.now)
            k += 1
            if self.progress is not None:
                self.progress(v_abs)
            if env.now >= self.bound_ns:
                self.gave_up = True
                break
        self.end_ns = env.now

    # ---------------------------------------------------------------- one frame
    def _frame(self, k: int, v: int, chunk: int, cam: Camera, *, preroll: bool = False,
               stall_ms: float = 0.0, truth: int | None = None) -> Generator:
        """One frame showing video frame ``v``; ``truth`` is the media frame it stands for
        (``v`` itself unless ``v`` conceals a corrupt GOV), what its quality is scored on."""
        env, lay = self.env, self.layout
        run = _FrameRun(k, v, env, preroll, v if truth is None else truth)
        g = lay.gov_of(v)
        start = env.now
        loop = chunk // lay.n_govs
        entering = chunk != self.cur_gov
        key = (loop, int(lay.colour_key[v]))
        switch = bool(lay.colour_key[v] >= 0 and key != self.cur_key and lay.colour_key_bytes[v] > 0)
        fixed_ms = 0.0
        serial = (-1,)
        culled = env.event()
        tasks: list[tuple[str, dict, int, int]] = []  # the serial CPU part: (task, features, object, index)
        if switch:
            tasks.append(("gov_switch", gov_switch_features(int(lay.colour_key_bytes[v])), -1, -1))
        if entering:
            changed = np.ones(lay.n_objects, bool)
        elif v != self.cur_v:
            changed = lay.stored[v]
        else:  # the same video frame again (a new view of it): nothing to rebuild
            changed = np.zeros(lay.n_objects, bool)
        tasks += [("reconstruct", self.f_recon[i], int(lay.object_ids[i]), int(i)) for i in np.flatnonzero(changed)]
        if self.s.early_cull:
            tasks.append(("cull", cull_features(lay.n_objects), -1, -1))
        # The policy decides when the serial part ends (with early culling off and nothing to
        # rebuild, at once).
        for j, (name, feats, obj, i) in enumerate(tasks):
            then = (lambda _t: culled.succeed()) if j == len(tasks) - 1 else _noop
            t = self._submit(self._task(run, name, "cpu", feats, serial, obj, then, i))
            fixed_ms += t.est_ns / 1e6
        if not tasks:
            culled.succeed()
        self.cur_gov = chunk
        self.cur_key = key
        self.cur_v = v
        yield culled
        decide_ns = env.now

        # Real culling and ranking.
        boxes = lay.boxes[v]
        vis = visible_boxes(boxes, cam.frustum_planes()) if self.s.early_cull else np.ones(lay.n_objects, bool)
        vidx = np.flatnonzero(vis)
        if self.s.proximity == "gaussians":
            dist_all = lay.distance(v, cam.position)
        else:
            dist_all = box_distance(boxes, cam.position)
        dist = dist_all[vidx]
        prox = proximity(dist)
        fresh = ~self.has_result[vidx]
        age = np.where(fresh, 0, k - self.last_k[vidx])
        dyn = lay.dyn[g, vidx]
        prio = priority(dyn, prox, age, DELTA)
        tp = estimate_tile_pairs(lay.gaussians[vidx], lay.mean_scale[vidx], boxes[vidx], cam)
        n_vis_g = int(lay.gaussians[vidx].sum())
        est_raster = self.m[("raster", "gpu")].predict_ms(**raster_features(n_vis_g, float(tp.sum()), self.pixels, len(vidx)))
        fixed_ms += est_raster
        raw = max(0.0, self.period_ns / 1e6 - fixed_ms)
        budgets = {p: raw * (1.0 - self.s.safety_margin) for p in self.procs}
        ids = lay.object_ids
        objs = tuple(
            ObjectView(int(ids[i]), float(dyn[j]), float(prox[j]), int(age[j]), bool(fresh[j]),
                       int(lay.gaussians[i]), float(dist[j]), float(prio[j]), self.est[i],
                       float(self.est_npu[i]) if self.mlp_on_npu and self.hash_colour else None,
                       self._reuse_error(i))
            for j, i in enumerate(vidx)
        )
        view = View(k, v, objs, MappingProxyType(budgets), self.procs, self.mlp_on_npu, DELTA,
                    self.period_ns / 1e6, fixed_ms, self.s.safety_margin, MappingProxyType(dict(self.observed)))
        if preroll:
            decision = _balanced(view)
        else:
            decision = validate_decision(self.policy.decide(view, self.policy_state), view, self.policy_name)
        index_of = {int(ids[i]): int(i) for i in vidx}
        if decision.order is not None:  # the policy's own queue order
            by_id = view.by_id()
            computed = [by_id[i] for i in decision.order]
        else:  # Eq. 8's, fresh objects first
            computed = fresh_first([o for o in objs if decision[o.id] != REUSE], key=lambda o: o.prio)
        if self.quality is not None and computed:
            self.quality.compute(k, v, cam, [o.id for o in computed])

        # Dispatch: queue key = rank (hash, MLP, sort of one object in that order).
        for rank, o in enumerate(computed):
            i, p = index_of[o.id], decision[o.id]
            run.outstanding += 1
            self._submit(self._task(run, "sort", p, self.f_sort[i], (rank, 2), o.id, self._finished, i))
            if self.hash_colour:
                run.outstanding += 2
                mp = self.device.config.mlp_processor(p)
                self._submit(self._task(run, "hash", p, self.f_gauss[i], (rank, 0), o.id,
                                        _then_mlp(self, run, mp, i, rank, o.id), i))
        for o in computed:
            i = index_of[o.id]
            self.has_result[i] = True
            self.last_k[i] = k
        drawn = [int(ids[i]) for i in vidx if self.has_result[i]]
        draw_mask = self.has_result[vidx]
        tile_pairs = float(tp[draw_mask].sum())
        n_drawn_g = int(lay.gaussians[vidx][draw_mask].sum())
        if preroll:
            if run.outstanding == 0:
                run.done.succeed()
        else:
            def raster(_t: Task | None = None) -> None:
                feats = raster_features(n_drawn_g, tile_pairs, self.pixels, len(drawn))
                run.raster = self._submit(self._task(run, "raster", "gpu", feats, (-1,), -1, lambda _r: run.done.succeed()))
            if run.outstanding == 0:
                raster()
            else:
                run.raster_cb = raster
        yield run.done
        end = env.now
        for p, a in run.act_ns.items():
            e = run.est_ns.get(p, 0)
            self.observed[p] = a / e if e > 0 else None
        if preroll:
            return None
        for o, t in (run.last_end.items() if self.lanes.tracing else ()):
            self.trace.flow(next(self._flow), t.track, t.end_ns - 1 if t.end_ns > t.start_ns else t.end_ns,
                            run.raster.track, run.raster.start_ns, "into raster")
        return self._record(run, view, decision, vidx, dist_all, drawn, computed, cam, start, decide_ns,
                            end, stall_ms, switch, n_drawn_g, tile_pairs, budgets)

    def _finished(self, t: Task) -> None:
        run = t.run
        prev = run.last_end.get(t.obj)
        if prev is None or t.end_ns >= prev.end_ns:
            run.last_end[t.obj] = t
        run.outstanding -= 1
        if run.outstanding == 0:
            if run.raster_cb is not None:
                run.raster_cb()
            elif run.preroll:
                run.done.succeed()

    # ---------------------------------------------------------------- results
    def _record(self, run, view, decision, vidx, dist_all, drawn, computed, cam, start, decide_ns,
                end, stall_ms, switch, n_drawn_g, tile_pairs, budgets) -> FrameRecord:
        lay, k, v = self.layout, run.k, run.v
        display = self._display(end)
        latency_ms = (end - start) / 1e6
        mtp_ms = (display - start) / 1e6
        met = (end - start) <= self.period_ns
        q = None
        if self.quality is not None:
            q = self.quality.show(k, v, cam, [o.id for o in view.objects], drawn, [o.id for o in computed],
                                  run.truth)
        if q is not None:
            for oid, share in q.object_share.items():
                i = int(np.searchsorted(lay.object_ids, oid))
                if decision.get(oid) == REUSE:
                    self.reuse_share[i] = share
                elif oid in decision:
                    self.fresh_share[i] = share
            # Only the frame-level numbers are kept (memory stays small over long runs).
            self.quality_rows.append(Quality(q.psnr_db, q.ssim, q.delta_e2000, q.tile_pairs_real, {},
                                             psnr_fresh_db=q.psnr_fresh_db, ssim_fresh=q.ssim_fresh,
                                             delta_e2000_fresh=q.delta_e2000_fresh))
            self.tile_pairs_est_sum += tile_pairs
        n_cpu = sum(1 for o in computed if decision[o.id] == "cpu")
        n_gpu = sum(1 for o in computed if decision[o.id] == "gpu")
        planned = {p: 0.0 for p in self.procs}
        for o in computed:
            planned[decision[o.id]] += o.est_ms[decision[o.id]]
        busy = {p: run.act_ns.get(p, 0) / 1e6 for p in ("cpu", "gpu", "npu")}
        n_vis = len(vidx)
        rec = FrameRecord(
            frame=k, video_frame=v, gov=lay.gov_of(v), start_ns=start, decide_ns=decide_ns, end_ns=end,
            display_ns=display, latency_ms=latency_ms, motion_to_photon_ms=mtp_ms, deadline_met=met,
            stall_before_ms=stall_ms, objects_visible=n_vis, objects_computed=len(computed),
            objects_cpu=n_cpu, objects_gpu=n_gpu, objects_reused=len(drawn) - len(computed),
            objects_culled=lay.n_objects - n_vis, objects_undrawn=n_vis - len(drawn), gov_switch=bool(switch),
            budget_cpu_ms=budgets.get("cpu"), budget_gpu_ms=budgets.get("gpu"),
            planned_cpu_ms=planned.get("cpu"), planned_gpu_ms=planned.get("gpu"), fixed_ms=view.fixed_ms,
            busy_cpu_ms=busy["cpu"], busy_gpu_ms=busy["gpu"], busy_npu_ms=busy["npu"],
            gaussians_drawn=n_drawn_g, tile_pairs_est=round(tile_pairs, 3),
            buffer_s=self.link.buffered_ns / NS,
            tile_pairs_real=q.tile_pairs_real if q else None, psnr_db=q.psnr_db if q else None,
            ssim=q.ssim if q else None, delta_e2000=q.delta_e2000 if q else None,
            psnr_fresh_db=q.psnr_fresh_db if q else None, ssim_fresh=q.ssim_fresh if q else None,
            delta_e2000_fresh=q.delta_e2000_fresh if q else None,
        )
        self.sink.frame(rec)
        by_id = {o.id: o for o in view.objects}
        mse = q.object_mse if q is not None else {}
        drawn_set = set(drawn)
        recs = []
        for i, oid in enumerate(lay.object_ids.tolist()):
            o = by_id.get(oid)
            if o is None:
                recs.append(ObjectRecord(k, v, oid, "culled", False, None, float(lay.dyn[lay.gov_of(v), i]), None,
                                         None, int(lay.gaussians[i]), float(dist_all[i]), None, None))
                continue
            d = decision[oid]
            state = d if d != REUSE else ("reuse" if oid in drawn_set else "undrawn")
            recs.append(ObjectRecord(k, v, oid, state, True, o.prio, o.dyn, o.prox, o.age, o.gaussians, o.distance,
                                     o.est_ms[d] if d != REUSE else None, mse.get(oid)))
        self.sink.objects(recs)
        if self.lanes.tracing:
            self.trace.slice("frames", f"frame {k}", start, display,
                             {"video_frame": v, "latency_ms": round(latency_ms, 6), "deadline_met": met,
                              "computed": len(computed), "visible": n_vis}, cat="frame")
        self.frames_shown += 1
        self.last_display_ns = display
        self.latencies_ms.append(latency_ms)
        self.mtp_ms.append(mtp_ms)
        self.deadlines_met += int(met)
        self.computed_sum += len(computed)
        self.video_frames_shown.add(v)
        return rec


def _noop(_t: Task) -> None:
    pass


def _then_mlp(eng: Engine, run: _FrameRun, mlp_proc: str, i: int, rank: int, oid: int) -> Callable[[Task], None]:
    """After an object's hash: its MLP (on the NPU, or the hash's processor), with a flow arrow."""

    def then(h: Task) -> None:
        def mlp_done(m: Task) -> None:
            eng.trace.flow(next(eng._flow), h.track, h.start_ns, m.track, m.start_ns, "hash->mlp")
            eng._finished(m)

        eng._submit(eng._task(run, "mlp", mlp_proc, eng.f_gauss[i], (rank, 1), oid, mlp_done, i))
        eng._finished(h)

    return then


def _balanced(view: View) -> Decision:
    """The pre-roll's placement: every visible object, largest first, to the processor whose
    estimated load would end first (longest-processing-time list scheduling)."""
    load = {p: 0.0 for p in view.processors}
    out = {}
    for o in sorted(view.objects, key=lambda o: (-max(o.est_ms.values()), o.id)):
        p = min(view.processors, key=lambda p: (load[p] + o.est_ms[p], view.processors.index(p)))
        load[p] += o.est_ms[p]
        out[o.id] = p
    return Decision(out)
