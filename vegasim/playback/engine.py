"""The player as DES processes on the simulated device (paper §6; docs/player.md).

Processes (all on one :class:`vegasim.core.Environment`, times in integer ns):

* ``link`` (:class:`vegasim.network.Link`): downloads the GOV chunks in order.
* one **lane server** per processor lane (:mod:`.lanes`): it pulls the highest-priority
  ready task from its processor's queue, holds the lane for the latency model's *actual*
  time (jitter, thermal speed), then releases the task's dependents.
* ``player``: the frame clock. Each frame runs the steps of :mod:`.steps`: it submits the
  serial part (GOV switch, reconstruction of the objects whose attributes change, culling),
  waits for it, culls and ranks for real, asks the policy (which sees *estimates*), submits
  every computed object's task graph (:mod:`.pipeline`: hash → MLP and the sort, queue key =
  the object's rank) and, when every task of the frame is done, the raster. The frame is
  shown when the raster ends (or at the next display refresh); the next frame starts then.

Frame clock: playback starts (``t0``) once ``network.startup_s`` of video has arrived and the
pre-roll has computed every visible object of video frame 0. Media time is
``now − t0 − stalled``; a frame shows the video frame and viewpoint of its start time, so
video frames that fall between two shown frames are skipped. A frame whose GOV has not
arrived stalls: media time pauses until it has. The run gives up when simulated time passes
the video's length plus ``network.stall_allowance_s`` (a dead link never hangs a run).

The engine talks to the images only through :class:`QualityHooks` and to the outputs only
through :class:`Sink`; its totals come back from :meth:`Engine.run` as a
:class:`~.stats.RunStats`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Sequence
from typing import Any, Protocol, TypeVar

from ..camera import Camera
from ..core import AnyOf, Environment, Event
from ..errors import UserError
from ..network import NS, BandwidthTrace, Chunk, Link
from ..policies.base import ErrorProbe, View, needs_probe, require_rendering
from ..soc.device import Device
from ..tasks.raster import raster_features
from ..trace import NullTrace
from .dispatch import Dispatcher, FrameTasks, index_map
from .lanes import Lanes
from .layout import StreamLayout
from .pipeline import VEGA, Estimates, Pipeline, record_processors, route
from .records import FrameRecord, ObjectRecord, Quality
from .settings import PlayerSettings
from .stats import ReuseErrors, RunStats
from .steps import (
    Drawn,
    FrameTiming,
    ObjectResults,
    Plan,
    Playhead,
    Ranked,
    cull,
    decide,
    frame_budget,
    frame_record,
    make_view,
    object_records,
    rank,
    serial_part,
)

T = TypeVar("T")
Proc = Generator[Event, Any, T]
"""A DES process (or a part of one, run with ``yield from``) that returns a ``T``."""


class CameraSource(Protocol):
    def camera_at(self, t_s: float) -> Camera: ...


class QualityHooks(Protocol):
    """The real computation beside the timeline (:mod:`vegasim.playback.quality`)."""

    def compute(self, frame: int, video_frame: int, camera: Camera, objects: Sequence[int]) -> None:
        """Decode and sort ``objects`` at this frame and view (the policy computed them)."""

    def show(
        self,
        frame: int,
        video_frame: int,
        camera: Camera,
        visible: Sequence[int],
        drawn: Sequence[int],
        computed: Sequence[int],
        truth_frame: int,
    ) -> Quality | None:
        """Rasterize the drawn objects of ``video_frame`` in pipeline order and measure them
        against the ground truth of ``truth_frame``, the media frame the viewer should see
        (the same frame unless ``video_frame`` conceals a corrupt GOV)."""

    def probe(
        self,
        frame: int,
        video_frame: int,
        camera: Camera,
        visible: Sequence[int],
        truth_frame: int,
    ) -> ErrorProbe:
        """The frame's image measurements for a policy that declares ``needs_probe``, asked
        before it decides (:mod:`vegasim.playback.probe`); host time only."""

    def displayed(
        self, frame: int, start_ns: int, display_ns: int, t0_ns: int, stalled_ns: int
    ) -> None:
        """The frame just shown is on screen from ``display_ns`` (started at ``start_ns``,
        after ``stalled_ns`` of stalls since playback start ``t0_ns``): score the display's
        refreshes until then (:mod:`vegasim.playback.display`)."""


class Sink(Protocol):
    def frame(self, rec: FrameRecord) -> None: ...

    def objects(self, recs: list[ObjectRecord]) -> None: ...


class Engine:
    """One run's player on ``device`` (see the module docstring). :meth:`run` returns the
    run's totals when playback ends; rows go to ``sink``, the trace to ``trace`` (a
    :class:`~vegasim.trace.NullTrace` turns tracing off)."""

    def __init__(
        self,
        env: Environment,
        device: Device,
        layout: StreamLayout,
        policy: Any,
        cameras: CameraSource,
        settings: PlayerSettings,
        bandwidth: BandwidthTrace,
        *,
        seed: int,
        sink: Sink,
        trace: Any,
        quality: QualityHooks | None = None,
        progress: Callable[[int], None] | None = None,
        corrupt: dict[int, str] | None = None,
        on_corrupt: str = "stop",
        pipeline: Pipeline = VEGA,
    ) -> None:
        self.env, self.device, self.layout, self.policy = env, device, layout, policy
        self.cameras, self.s, self.sink, self.trace, self.quality = (
            cameras,
            settings,
            sink,
            trace,
            quality,
        )
        self.progress = progress
        self.corrupt = dict(corrupt or {})
        self.on_corrupt = on_corrupt
        self.policy_name = getattr(policy, "name", type(policy).__name__)
        require_rendering(policy, quality is not None)
        self.probing = needs_probe(policy)
        self.policy_state = policy.initialize_state(seed)
        self.tracing = not isinstance(trace, NullTrace)  # skip formatting what nobody writes
        self.routing = route(pipeline, device.config, layout.colour == "hash")
        self.placeable, self.processors = record_processors(device.profile, pipeline)
        self.period_ns = int(round(NS / settings.target_fps))
        self.pixels = settings.width * settings.height
        self.lanes = Lanes(env, device, trace, tracing=self.tracing)
        self.est = Estimates(device, self.routing, layout.gaussians)
        self.dispatch = Dispatcher(self.lanes, self.routing, self.est, trace, tracing=self.tracing)
        self.results = ObjectResults(layout.n_objects)
        self.reuse = ReuseErrors(layout.object_ids)
        self.held = Playhead()
        self.observed: dict[str, float | None] = {p: None for p in device.processors}
        self.total_frames = layout.n_frames * settings.loops
        self.stats = RunStats(policy=getattr(policy, "name", None), video_frames=self.total_frames)
        self.link = Link(
            env,
            self._chunks(),
            bandwidth,
            rtt_ms=settings.rtt_ms,
            buffer_s=settings.buffer_s,
            on_level=self._on_level,
            on_arrival=self._on_arrival,
        )
        self.bound_ns = self._media_ns(self.total_frames) + int(
            round(settings.stall_allowance_s * NS)
        )
        self.player = env.process(self._player(), name="player")

    def _chunks(self) -> list[Chunk]:
        """The stream's chunks, ``player.loops`` times over, with their media times."""
        lay = self.layout
        f, g = lay.n_frames, lay.n_govs
        chunks = []
        for loop in range(self.s.loops):
            for i in range(g):
                a, b = lay.gov_frames(i)
                chunks.append(
                    Chunk(
                        loop * g + i,
                        int(lay.chunk_bytes[i]),
                        self._media_ns(loop * f + a),
                        self._media_ns(loop * f + b),
                        lay.chunk_names[i],
                    )
                )
        return chunks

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

    # ---------------------------------------------------------------- network callbacks
    def _on_level(self, now: int, buffered_ns: int) -> None:
        self.trace.counter("buffer", now, {"seconds": round(buffered_ns / NS, 6)})

    def _on_arrival(self, a: Any) -> None:
        c = self.link.chunks[a.index]
        self.trace.slice(
            "network",
            f"chunk {c.name}",
            a.request_ns,
            a.end_ns,
            {"chunk": a.index, "bytes": a.nbytes},
            cat="network",
        )

    def _await(self, chunk: int) -> Proc[bool]:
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
    def run(self) -> RunStats:
        """Run until playback ends and return the run's totals; a :class:`UserError` raised
        inside the simulation (a corrupt chunk, a bad decision) comes out as itself."""
        from ..core import SimulationError

        try:
            self.env.run(until=self.player)
        except SimulationError as e:
            if isinstance(e.__cause__, UserError):
                raise e.__cause__ from None
            raise
        self.lanes.flush_counters()
        self.stats.bytes_downloaded = self.link.bytes_done
        return self.stats

    def _shown_frame(self, v_abs: int) -> int:
        """The video frame to show for media frame ``v_abs``: itself, or, inside a corrupt
        GOV that is concealed, the last frame of the last good GOV before it."""
        lay = self.layout
        v = v_abs % lay.n_frames
        g = lay.gov_of(v)
        if g not in self.corrupt:
            return v
        if self.on_corrupt != "conceal":
            raise UserError(
                f'{self.corrupt[g]}; set network.on_corrupt = "conceal" to play on', where="stream"
            )
        good = [i for i in range(g - 1, -1, -1) if i not in self.corrupt]
        if not good:
            raise UserError(
                f"{self.corrupt[g]}; no earlier good GOV to conceal it with", where="stream"
            )
        self.stats.concealed_govs.add(g)
        self.stats.frames_concealed += 1
        return lay.gov_frames(good[0])[1] - 1

    def _start(self) -> Proc[bool]:
        """Wait for the first chunk, pre-roll video frame 0, wait for the start-up buffer;
        returns whether playback can start."""
        ok = yield from self._await(0)
        if ok:
            self._shown_frame(0)
            yield from self._frame(-1, 0, 0, self.cameras.camera_at(0.0), preroll=True)
            need = next(
                (c.index for c in self.link.chunks if c.media_end_ns >= int(self.s.startup_s * NS)),
                len(self.link.chunks) - 1,
            )
            ok = yield from self._await(need)
        return ok

    def _stall(self, chunk: int) -> Proc[tuple[bool, int]]:
        """Wait for ``chunk`` if it has not arrived (a stall: media time pauses); returns
        (whether it arrived, the stall in ns)."""
        env, st = self.env, self.stats
        if self.link.arrived[chunk].triggered:
            return True, 0
        t_stall = env.now
        st.stalls += 1
        ok = yield from self._await(chunk)
        stall_ns = env.now - t_stall
        st.stall_ns += stall_ns
        self.trace.slice("player", "stall", t_stall, env.now, {"chunk": chunk}, cat="stall")
        return ok, stall_ns

    def _player(self) -> Proc[None]:
        env, lay, st = self.env, self.layout, self.stats
        ok = yield from self._start()
        if not ok:
            st.gave_up = True
            st.end_ns = env.now
            return
        st.t0_ns = st.last_display_ns = t0 = env.now
        k = 0
        while True:
            v_abs = self._frame_at(env.now - t0 - st.stall_ns)
            if v_abs >= self.total_frames:
                break
            chunk = lay.gov_of(v_abs % lay.n_frames) + (v_abs // lay.n_frames) * lay.n_govs
            # The link learns where the playhead is before the player waits on it: a buffer
            # smaller than a GOV only frees room when the playhead reaches the chunk's end.
            self.link.playhead_moved(env.now - t0 - st.stall_ns)
            ok, stall_ns = yield from self._stall(chunk)
            if not ok:
                st.gave_up = True
                break
            self.link.playhead_moved(env.now - t0 - st.stall_ns)
            v_show = self._shown_frame(v_abs)
            if v_show != v_abs % lay.n_frames:
                chunk = self.held.chunk  # concealed: nothing new to reconstruct or switch to
            cam = self.cameras.camera_at((env.now - t0) / NS)
            start = env.now
            rec = yield from self._frame(
                k, v_show, chunk, cam, stall_ms=stall_ns / 1e6, truth=v_abs % lay.n_frames
            )
            assert rec is not None  # only the pre-roll has no record
            yield from self._pace(start, rec.display_ns)
            k += 1
            if self.progress is not None:
                self.progress(v_abs)
            if env.now >= self.bound_ns:
                st.gave_up = True
                break
        st.end_ns = env.now

    def _pace(self, start_ns: int, display_ns: int) -> Proc[None]:
        """Hold the next frame until this one is displayed and, with ``player.max_fps``, until
        the frame limiter allows it."""
        env = self.env
        if display_ns > env.now:
            yield env.timeout(display_ns - env.now)
        if self.s.max_fps > 0:
            earliest = start_ns + math.ceil(NS / self.s.max_fps)
            if earliest > env.now:
                yield env.timeout(earliest - env.now)

    # ---------------------------------------------------------------- one frame
    def _frame(
        self,
        k: int,
        v: int,
        chunk: int,
        cam: Camera,
        *,
        preroll: bool = False,
        stall_ms: float = 0.0,
        truth: int | None = None,
    ) -> Proc[FrameRecord | None]:
        """One frame showing video frame ``v``; ``truth`` is the media frame it stands for
        (``v`` itself unless ``v`` conceals a corrupt GOV), what its quality is scored on.
        Returns its record (None for the pre-roll)."""
        env = self.env
        run = FrameTasks(k, v, env, preroll, v if truth is None else truth, tracing=self.tracing)
        start = env.now
        part = serial_part(
            self.layout,
            self.held,
            v,
            chunk,
            early_cull=self.s.early_cull,
            reconstruct_features=self.est.features[self.routing.pipeline.reconstruct],
            order=self.routing.pipeline.serial,
        )
        ended = env.event()
        serial_ms = self.dispatch.serial(run, part, ended)
        self.held = part.playhead
        yield ended  # the policy decides when the serial part ends
        decide_ns = env.now
        ranked, view, plan = self._decide(k, v, cam, serial_ms, preroll, run.truth)
        drawn = self._dispatch(run, cam, ranked, plan)
        yield run.done
        end = env.now
        self.observed.update(run.observed())
        if preroll:
            return None
        self.dispatch.flows_into_raster(run)
        timing = FrameTiming(start, decide_ns, end, self._display(end))
        return self._finish(run, cam, ranked, view, plan, drawn, timing, stall_ms, part.switch)

    def _decide(
        self, k: int, v: int, cam: Camera, serial_ms: float, preroll: bool, truth: int
    ) -> tuple[Ranked, View, Plan]:
        """Cull, rank, budget, view and the policy's plan for frame ``k`` (whose quality is
        scored against media frame ``truth``: what a probe measures against)."""
        lay, s, r = self.layout, self.s, self.routing
        vis = cull(lay, v, cam, early_cull=s.early_cull)
        ranked = rank(
            lay,
            v,
            k,
            vis,
            cam,
            proximity_by=s.proximity,
            has_result=self.results.has_result,
            last_k=self.results.last_k,
        )
        feats = raster_features(
            int(lay.gaussians[vis].sum()), float(ranked.tile_pairs.sum()), self.pixels, len(vis)
        )
        raster_ms = self.est.models[(r.pipeline.raster, r.raster_on)].predict_ms(**feats)
        period_ms = self.period_ns / 1e6
        budget = frame_budget(
            serial_ms,
            raster_ms,
            period_ms=period_ms,
            placement=r.placement,
            safety_margin=s.safety_margin,
        )
        probe = None  # only an instrument policy measures the images (host time only)
        if self.probing and not preroll and self.quality is not None:
            probe = self.quality.probe(k, v, cam, [int(lay.object_ids[i]) for i in vis], truth)
        view = make_view(
            k,
            v,
            lay,
            ranked,
            budget,
            est_ms=self.est.view_ms,
            own_ms=self.est.own_ms,
            reuse_error=self.reuse.error,
            placement=r.placement,
            offload=r.offload,
            period_ms=period_ms,
            safety_margin=s.safety_margin,
            observed=self.observed,
            probe=probe,
        )
        plan = decide(self.policy, self.policy_state, view, name=self.policy_name, preroll=preroll)
        return ranked, view, plan

    def _dispatch(self, run: FrameTasks, cam: Camera, ranked: Ranked, plan: Plan) -> Drawn:
        """Submit the computed objects' tasks, then the raster once they are done (none for
        the pre-roll); returns what the raster draws."""
        if self.quality is not None and plan.computed:
            self.quality.compute(run.k, run.v, cam, [o.id for o in plan.computed])
        index_of = index_map(self.layout.object_ids, ranked.visible)
        self.dispatch.objects(run, plan, index_of)
        self.results.computed([index_of[o.id] for o in plan.computed], run.k)
        drawn = self.results.draw(self.layout, ranked)
        if run.preroll:
            if run.outstanding == 0:
                run.done.succeed()
            return drawn
        feats = raster_features(drawn.gaussians, drawn.tile_pairs, self.pixels, len(drawn.ids))

        def raster() -> None:
            self.dispatch.raster(run, feats)

        if run.outstanding == 0:
            raster()
        else:
            run.raster_cb = raster
        return drawn

    def _finish(
        self,
        run: FrameTasks,
        cam: Camera,
        ranked: Ranked,
        view: View,
        plan: Plan,
        drawn: Drawn,
        timing: FrameTiming,
        stall_ms: float,
        switch: bool,
    ) -> FrameRecord:
        """Measure the shown frame (rendering runs), learn from it, write its rows, count it."""
        lay, k, v = self.layout, run.k, run.v
        q = None
        if self.quality is not None:
            q = self.quality.show(
                k,
                v,
                cam,
                [o.id for o in view.objects],
                list(drawn.ids),
                [o.id for o in plan.computed],
                run.truth,
            )
            st = self.stats
            assert st.t0_ns is not None  # only shown frames get here
            self.quality.displayed(k, timing.start_ns, timing.display_ns, st.t0_ns, st.stall_ns)
        if q is not None:
            self.reuse.learn(q.object_share, plan.decision)
        rec = frame_record(
            k=k,
            v=v,
            gov=lay.gov_of(v),
            timing=timing,
            period_ns=self.period_ns,
            stall_ms=stall_ms,
            n_objects=lay.n_objects,
            view=view,
            plan=plan,
            drawn=drawn,
            switch=switch,
            busy_ns=run.act_ns,
            placeable=self.placeable,
            processors=self.processors,
            buffer_s=self.link.buffered_ns / NS,
            quality=q,
        )
        self.sink.frame(rec)
        self.sink.objects(
            object_records(
                k,
                v,
                lay,
                view,
                plan.decision,
                drawn,
                ranked.distance_all,
                q.object_mse if q is not None else {},
            )
        )
        if self.tracing:
            self._trace_frame(rec, timing)
        self.stats.add_frame(rec, q, drawn.tile_pairs)
        self.stats.prio_sum += sum(o.prio for o in plan.computed)  # Eq. 8's objective
        return rec

    def _trace_frame(self, rec: FrameRecord, timing: FrameTiming) -> None:
        """The frame's slice on the trace's frames track: start to display."""
        self.trace.slice(
            "frames",
            f"frame {rec.frame}",
            timing.start_ns,
            timing.display_ns,
            {
                "video_frame": rec.video_frame,
                "latency_ms": round(rec.latency_ms, 6),
                "deadline_met": rec.deadline_met,
                "computed": rec.objects_computed,
                "visible": rec.objects_visible,
            },
            cat="frame",
        )
