"""Player benchmarks: timeline speed, memory over long runs, a full run's time and memory, and
the paper's checks (docs/benchmarks/player.md has the figures and how they were taken).

    python benchmarks/player_bench.py timeline [--scenario court] [--repeats 7]
    python benchmarks/player_bench.py lanes [--scenario court] [--repeats 7]
    python benchmarks/player_bench.py ab --old TREE [--scenario court] [--pairs 30]
    python benchmarks/player_bench.py memory [--frames 300 3000]
    python benchmarks/player_bench.py full [--scenario court] [--policy vega]
    python benchmarks/player_bench.py paper [--seeds 3] [--render]

``--approx`` uses :func:`vegasim.playback.content.layout_from_scene` (the scene's own counts,
boxes and scales, approximate GOVs and chunk sizes) instead of the encoded stream, for a
timeline before the stream exists. Timings are medians of repeats (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

from vegasim.machine import machine_line

ROOT = Path(__file__).resolve().parent.parent


def _rss_mb() -> float:
    """Current resident set size of this process (MB)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


STREAM: str | None = None  # --stream: play this encoded stream folder instead of the cache's


def _content(name: str, approx: bool, overrides: dict | None = None):
    """(scenario, layout, cameras, stream, scene) for a scenario."""
    from vegasim.playback.content import layout_from_reader, layout_from_scene
    from vegasim.player import Cameras, open_stream, viewpoint_of
    from vegasim.scenario import load_scenario
    from vegasim.scene import build_scene

    sc = load_scenario(name, overrides or {})
    scene = build_scene(sc)
    stream = None
    if approx:
        import pickle

        cache = (
            Path(os.environ.get("TMPDIR", "/tmp"))
            / f"vegasim-approx-{name}-{scene.content_hash()}.pkl"
        )
        if cache.exists():
            layout = pickle.loads(cache.read_bytes())
        else:
            layout = layout_from_scene(scene)
            cache.write_bytes(pickle.dumps(layout))
    else:
        if STREAM:
            from vegasim.codec.container import StreamReader

            stream = StreamReader(STREAM)
        else:
            stream = open_stream(sc, progress=True)
        layout = layout_from_reader(stream, sc.player.stream)
    cams = Cameras(viewpoint_of(sc, scene), sc.render.width, sc.render.height, sc.render.fov_deg)
    return sc, layout, cams, stream, scene


def _engine_once(sc, layout, cams, *, trace_path=None, csv_dir=None, sink=None):
    """One timeline run; returns (wall seconds of the DES run alone, the run's RunStats)."""
    from vegasim.core import Environment
    from vegasim.network import BandwidthTrace
    from vegasim.playback.engine import Engine
    from vegasim.playback.outputs import CsvSink
    from vegasim.playback.pipeline import record_processors
    from vegasim.playback.records import FrameColumns
    from vegasim.playback.settings import PlayerSettings
    from vegasim.player import check_names
    from vegasim.soc import build_device
    from vegasim.trace import NullTrace, TraceWriter

    class NullSink:
        def frame(self, r):
            pass

        def objects(self, rs):
            pass

    policy, profile, config, bw = check_names(sc)
    bw = BandwidthTrace.from_csv(sc.resolve_path(sc.network.trace, "network.trace"))
    env = Environment()
    dev = build_device(env, profile, config, seed=sc.seed, jitter=sc.device.jitter)
    cols = FrameColumns(*record_processors(profile))
    if sink is None:
        sink = (
            CsvSink(Path(csv_dir) / "frames.csv", Path(csv_dir) / "objects.csv", cols)
            if csv_dir
            else NullSink()
        )
    trace = TraceWriter(trace_path, process_name="bench") if trace_path else NullTrace()
    eng = Engine(
        env,
        dev,
        layout,
        policy,
        cams,
        PlayerSettings.from_scenario(sc),
        bw,
        seed=sc.seed,
        sink=sink,
        trace=trace,
    )
    t = time.perf_counter()
    stats = eng.run()
    dt = time.perf_counter() - t
    trace.close()
    if csv_dir:
        sink.close()
    return dt, stats


def cmd_timeline(a: argparse.Namespace) -> None:
    import tempfile

    sc, layout, cams, _, _ = _content(a.scenario, a.approx, {"player.policy": a.policy})
    video_s = layout.n_frames / layout.fps
    _engine_once(sc, layout, cams)  # warm-up
    import hashlib

    rows = {}
    digest = None
    for label, kw in (("des only", {}), ("with csv", "csv"), ("with csv + trace", "trace")):
        ts, cpu = [], []
        for _ in range(a.repeats):
            with tempfile.TemporaryDirectory() as d:
                extra = {} if kw == {} else {"csv_dir": d}
                if kw == "trace":
                    extra["trace_path"] = Path(d) / "trace.json"
                c = time.process_time()
                dt, stats = _engine_once(sc, layout, cams, **extra)
                cpu.append(time.process_time() - c)
                ts.append(dt)
                if kw == "trace":
                    digest = hashlib.sha256((Path(d) / "trace.json").read_bytes()).hexdigest()
        med, cmed = statistics.median(ts), statistics.median(cpu)
        rows[label] = med
        print(
            f"{a.scenario} {a.policy} timeline ({label}): median {med * 1e3:.1f} ms wall over "
            f"{a.repeats} (min {min(ts) * 1e3:.1f}), {cmed * 1e3:.1f} ms CPU, for "
            f"{stats.frames_shown} shown frames of {video_s:.1f} s video: {video_s / med:.0f}x real "
            f"time by the wall clock, {video_s / cmed:.0f}x by CPU time (load {os.getloadavg()[0]:.1f})"
        )
    want = None if a.approx else TRACE_SHA256.get((a.scenario, a.policy))
    if digest is not None and want is not None:
        ok = digest.startswith(want)
        print(f"trace.json sha256 {digest[:16]}: {'as' if ok else 'NOT as'} stored ({want[:16]})")
        if not ok:
            sys.exit("trace.json differs from the stored digest: an event time or order changed")


# sha256 prefixes of the timeline's trace.json (csv + trace, the stream of ENCODER_VERSION 4),
# taken before the timeline's fast paths (commit bdf4f9c) and unchanged by them: every event
# time and order. A new encoder version gives a new stream, and these must be taken again.
TRACE_SHA256 = {
    ("quickstart", "vega"): "ffdcdc3b9759438d",
    ("court", "vega"): "b0886d3b50f82199",
}


class ResourceLanes:
    """The player's lanes on the kernel's :class:`vegasim.core.PriorityResource`: one DES
    process per task that requests its processor with the task's queue key, holds a lane
    for the task's time and releases it (what ``Processor.execute`` did, with the same
    accounting and trace as :class:`vegasim.playback.lanes.Lanes`). Only for ``lanes``: the
    measurement behind docs/architecture.md's "One lane mechanism"."""

    def __init__(self, env, device, trace, *, tracing=None):
        from vegasim.resources import PriorityResource
        from vegasim.trace import NullTrace

        self.env, self.trace = env, trace
        self.tracing = not isinstance(trace, NullTrace) if tracing is None else tracing
        self.procs = device.processors
        self.res = {n: PriorityResource(env, p.lanes) for n, p in self.procs.items()}
        self.free = {n: list(range(p.lanes)) for n, p in self.procs.items()}
        for n, p in self.procs.items():
            for lane in range(p.lanes):
                trace.track(n if p.lanes == 1 else f"{n}.{lane}")

    def submit(self, t):
        self.env.process(self._run(t))
        return t

    def _run(self, t):
        env, name = self.env, t.proc
        proc, free = self.procs[name], self.free[name]
        with self.res[name].request(priority=t.key) as req:
            yield req
            lane = free.pop(0)
            dur = proc.duration_ns(t.model, t.feats, t.est_ms)
            t.start_ns = env.now
            yield env.timeout(dur)
            proc.busy_ns += dur
            free.append(lane)
            free.sort()
        t.end_ns = env.now
        t.track = name if proc.lanes == 1 else f"{name}.{lane}"
        run = t.run
        run.act_ns[name] = run.act_ns.get(name, 0) + dur
        run.est_ns[name] = run.est_ns.get(name, 0) + t.est_ns
        if self.tracing:
            self.trace.slice(
                t.track,
                t.task,
                t.start_ns,
                t.end_ns,
                {"frame": t.frame, "object": t.obj, "gaussians": t.gaussians},
            )
        t.then(t)

    def flush_counters(self):
        pass


def cmd_lanes(a: argparse.Namespace) -> None:
    """The court timeline (DES only) on the lane heap and on :class:`ResourceLanes`,
    alternating, with how many shown frames' times differ between the two."""
    import vegasim.playback.engine as engine_mod
    from vegasim.playback.lanes import Lanes

    sc, layout, cams, _, _ = _content(a.scenario, a.approx, {"player.policy": a.policy})

    class Keep:
        def __init__(self):
            self.rows = []

        def frame(self, r):
            self.rows.append((r.start_ns, r.decide_ns, r.end_ns, r.objects_computed))

        def objects(self, rs):
            pass

    def once(lanes_cls, sink=None):
        engine_mod.Lanes = lanes_cls
        try:
            t = time.process_time()
            _, stats = _engine_once(sc, layout, cams, sink=sink)
            return time.process_time() - t, stats
        finally:
            engine_mod.Lanes = Lanes

    heap, res = Keep(), Keep()
    once(Lanes, heap)
    once(ResourceLanes, res)
    differ = sum(x != y for x, y in zip(heap.rows, res.rows)) + abs(len(heap.rows) - len(res.rows))
    ts = {"lane heap": [], "PriorityResource": []}
    for _ in range(a.repeats):
        ts["lane heap"].append(once(Lanes)[0])
        ts["PriorityResource"].append(once(ResourceLanes)[0])
    base = statistics.median(ts["lane heap"])
    for label, xs in ts.items():
        med = statistics.median(xs)
        print(
            f"{a.scenario} {a.policy} timeline on {label}: CPU median {med * 1e3:.1f} ms over {a.repeats} "
            f"(min {min(xs) * 1e3:.1f}), {med / base:.2f}x the lane heap"
        )
    first = next((i for i, (x, y) in enumerate(zip(heap.rows, res.rows)) if x != y), None)
    lat = [statistics.mean((r[2] - r[0]) / 1e6 for r in k.rows) for k in (heap, res)]
    print(
        f"shown frames: {len(heap.rows)} on the lane heap, {len(res.rows)} on PriorityResource; "
        f"{differ} differ in start, decision or end time or objects computed (the first: frame {first}); "
        f"mean latency {lat[0]:.3f} and {lat[1]:.3f} ms"
    )


def cmd_ab(a: argparse.Namespace) -> None:
    """Paired A/B of the timeline against another checkout ``--old`` (a ``git worktree`` of an
    earlier commit): one long-lived worker per tree, taking turns run by run (ABBA), so both
    see the same load; DES only and with frames.csv, objects.csv and trace.json. Prints the
    medians and the median of the per-pair ratios (CPU time of the worker process)."""
    import subprocess

    here = str(ROOT)
    workers = {}
    for label, tree in (("old", str(Path(a.old).resolve())), ("new", here)):
        cmd = [
            sys.executable,
            __file__,
            "_ab",
            "--tree",
            tree,
            "--scenario",
            a.scenario,
            "--policy",
            a.policy,
        ]
        cmd += ["--approx"] if a.approx else []
        w = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONPATH": tree},
        )
        line = w.stdout.readline().strip()
        if not line.startswith("ready"):
            sys.exit(f"{label} worker ({tree}) did not start")
        print(f"{label}: {tree} ({line[6:]})", flush=True)
        workers[label] = w

    def once(label, mode):
        w = workers[label]
        w.stdin.write(mode + "\n")
        w.stdin.flush()
        return json.loads(w.stdout.readline())

    digests = {label: once(label, "digest") for label in workers}
    same = {n: digests["old"][n] == digests["new"][n] for n in digests["new"]}
    print(
        "outputs of the two trees (sha256): "
        + ", ".join(
            f"{n} {'byte-identical' if ok else 'DIFFER'} ({digests['new'][n][:16]})"
            for n, ok in same.items()
        ),
        flush=True,
    )
    res = {m: {"old": [], "new": []} for m in ("des only", "with csv + trace")}
    loads = []
    for i in range(a.pairs):
        for mode in res:
            for label in ("old", "new") if i % 2 == 0 else ("new", "old"):
                res[mode][label].append(once(label, mode))
        loads.append(os.getloadavg()[0])
    for w in workers.values():
        w.stdin.close()
        w.wait()
    print(f"{a.pairs} pairs per mode; load average {min(loads):.1f} to {max(loads):.1f}")
    for mode, r in res.items():
        for clock in ("cpu", "wall"):
            o, n = [x[clock] for x in r["old"]], [x[clock] for x in r["new"]]
            ratio = statistics.median(b / x for x, b in zip(o, n, strict=True))
            print(
                f"{a.scenario} {a.policy} timeline ({mode}, {clock}): old median {statistics.median(o) * 1e3:.1f} ms "
                f"(min {min(o) * 1e3:.1f}), new {statistics.median(n) * 1e3:.1f} ms (min {min(n) * 1e3:.1f}); "
                f"new/old {ratio:.3f} (median of the paired ratios)"
            )
    if not all(same.values()):
        sys.exit("the two trees' outputs differ (see above)")


def cmd_ab_worker(a: argparse.Namespace) -> None:
    """One side of ``ab``: the timeline of checkout ``--tree`` (its own player_bench), one
    run per line read ("des only" or "with csv + trace"), one JSON line of times back."""
    import importlib.util
    import tempfile

    import vegasim

    if not str(Path(vegasim.__file__).resolve()).startswith(a.tree):
        sys.exit(f"vegasim comes from {vegasim.__file__}, not {a.tree}")
    spec = importlib.util.spec_from_file_location(
        "tree_bench", Path(a.tree) / "benchmarks" / "player_bench.py"
    )
    tb = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tb)
    sc, layout, cams, _, _ = tb._content(a.scenario, a.approx, {"player.policy": a.policy})
    for _ in range(2):
        tb._engine_once(sc, layout, cams)
    print(f"ready {machine_line()}", flush=True)
    for line in sys.stdin:
        if line.strip() == "digest":  # the outputs' bytes, for the byte comparison of ``ab``
            import hashlib

            with tempfile.TemporaryDirectory() as d:
                tb._engine_once(sc, layout, cams, csv_dir=d, trace_path=Path(d) / "trace.json")
                names = ("trace.json", "frames.csv", "objects.csv")
                out = {n: hashlib.sha256((Path(d) / n).read_bytes()).hexdigest() for n in names}
            print(json.dumps(out), flush=True)
            continue
        with tempfile.TemporaryDirectory() as d:
            kw = (
                {}
                if line.strip() == "des only"
                else {"csv_dir": d, "trace_path": Path(d) / "trace.json"}
            )
            c = time.process_time()
            dt, _ = tb._engine_once(sc, layout, cams, **kw)
            cpu = time.process_time() - c
        print(json.dumps({"cpu": cpu, "wall": dt}), flush=True)


def cmd_memory(a: argparse.Namespace) -> None:
    for n in a.frames:
        out = subprocess.run(
            [sys.executable, __file__, "_mem", "--scenario", a.scenario, "--frames", str(n)]
            + (["--approx"] if a.approx else [])
            + (["--stream", a.stream] if a.stream else []),
            capture_output=True,
            text=True,
            check=True,
        )
        print(out.stdout.strip())


def cmd_mem_child(a: argparse.Namespace) -> None:
    import tempfile

    from vegasim.playback.outputs import RunDir
    from vegasim.player import play

    sc, layout, cams, stream, scene = _content(a.scenario, a.approx)
    loops = -(-a.frames // layout.n_frames)
    fast = Path(os.environ.get("TMPDIR", "/tmp")) / "vegasim-bw-fast.csv"
    fast.write_text("time_s,mbps\n0,100000\n")  # the link is not what this measures
    sc = sc.with_overrides(
        {
            "player.loops": loops,
            "player.max_fps": layout.fps,
            "player.policy": "vega",
            "network.trace": str(fast),
        }
    )
    samples = {}
    shown = [0]

    def on_frame(v_abs):
        shown[0] += 1
        if shown[0] in (100, 300, 1000, 2000, 3000, a.frames):
            samples[shown[0]] = _rss_mb()

    with tempfile.TemporaryDirectory() as d:
        rd = RunDir(Path(d) / "run")
        t = time.perf_counter()
        before = _rss_mb()
        s = play(sc, rd, render=False, layout=layout, cameras=cams, on_frame=on_frame)
        dt = time.perf_counter() - t
        size = sum(p.stat().st_size for p in rd.tmp.iterdir()) / 2**20
    print(
        f"{a.scenario}: {s['frames_shown']} shown frames ({loops} loops) in {dt:.1f} s; RSS before {before:.0f} MB, "
        + ", ".join(f"at frame {k}: {v:.0f} MB" for k, v in sorted(samples.items()))
        + f"; peak {_peak_mb():.0f} MB; run directory {size:.0f} MB"
    )


def cmd_full(a: argparse.Namespace) -> None:
    import tempfile

    from vegasim.run import run_scenario

    over = {"player.policy": a.policy}
    sc, layout, cams, stream, scene = _content(a.scenario, False, over)
    with tempfile.TemporaryDirectory() as d:
        for label in ("cold ground truth" if a.cold else None, "cached"):
            if label is None:
                continue
            t = time.perf_counter()
            r = run_scenario(
                sc,
                out=Path(d) / "run",
                render=True,
                stream=stream,
                scene=scene,
                layout=layout,
                cameras=cams,
            )
            dt = time.perf_counter() - t
            s = r.summary
            w = s["wall"]
            print(
                f"{a.scenario} {a.policy} full run ({label}): {dt:.1f} s wall, {s['frames_shown']} frames, "
                f"PSNR {s['psnr_mean']:.2f} dB; peak RSS {_peak_mb():.0f} MB"
            )
            print(
                "  where the time goes: "
                + ", ".join(f"{k[5:]} {v:.1f}" for k, v in w.items() if k.endswith("_s"))
            )


PAPER_KEYS = (
    "fps",
    "deadline_met_ratio",
    "latency_p50_ms",
    "latency_p95_ms",
    "objects_computed_mean",
    "psnr_mean",
    "ssim_mean",
    "delta_e2000_mean",
    "psnr_fresh_mean",
    "scheduling_loss_psnr_db",
    "stall_count",
    "energy_per_frame_mj",
)


def cmd_paper(a: argparse.Namespace) -> None:
    """The checks of docs/benchmarks/player.md, one JSON line per run (appended to --out).

    timeline (``--no-render``): Base (``all``, with and without early culling) and every
    budgeted policy per device and configuration. quality: ``vega`` vs ``random`` over seeds and
    viewpoint traces, the other policies, PSNR by configuration; with ``player.vsync_hz = 60``
    so that frames start on the display's grid and policies with the same seed share ground
    truth."""
    import tempfile

    from vegasim.run import run_scenario

    out = open(a.out, "a") if a.out else None
    over0 = dict(json.loads(a.set)) if a.set else {}
    with tempfile.TemporaryDirectory() as d:

        def go(name, content, **over):
            sc, layout, cams, stream, scene = content
            over = {**over0, **over}
            s2 = sc.with_overrides({**over, "output.trace": False})
            t = time.perf_counter()
            r = run_scenario(
                s2,
                out=Path(d) / "r",
                render=a.quality,
                stream=stream,
                scene=scene,
                layout=layout,
                cameras=None if any(k.startswith("viewpoint.") for k in over) else cams,
            )
            row = {
                "scenario": name,
                **over,
                **{k: r.summary.get(k) for k in PAPER_KEYS},
                "wall_s": round(time.perf_counter() - t, 1),
            }
            print(json.dumps(row), flush=True)
            if out:
                out.write(json.dumps(row) + "\n")
                out.flush()

        for name in a.scenarios:
            content = _content(name, a.approx, over0)
            devices = tuple(a.devices)
            if not a.quality:
                for dev in devices:
                    for cull in (True, False):
                        go(
                            name,
                            content,
                            **{
                                "player.policy": "all",
                                "device.name": dev,
                                "player.early_cull": cull,
                            },
                        )
                    for cfg in ("cpu", "cpu+gpu", "cpu+gpu+npu"):
                        for pol in (
                            "vega",
                            "random",
                            "critical",
                            "optimal",
                            "dyn-only",
                            "prox-only",
                        ):
                            go(
                                name,
                                content,
                                **{"player.policy": pol, "device.name": dev, "device.config": cfg},
                            )
                continue
            q = {"player.vsync_hz": 60.0}
            for dev in devices:
                for trace in a.traces or [None]:
                    if trace and trace.startswith(
                        "gen:"
                    ):  # a generated viewpoint (orbit, walk, seated)
                        vt = {"viewpoint.trace": "", "viewpoint.generator": trace[4:]}
                    else:
                        vt = {"viewpoint.trace": trace} if trace else {}
                    for seed in range(a.seeds):
                        for pol in ("vega", "random"):
                            go(
                                name,
                                content,
                                **{
                                    **q,
                                    **vt,
                                    "player.policy": pol,
                                    "device.name": dev,
                                    "seed": seed,
                                },
                            )
                for pol in a.policies:
                    go(name, content, **{**q, "player.policy": pol, "device.name": dev, "seed": 0})
                for cfg in ("cpu", "cpu+gpu"):
                    go(
                        name,
                        content,
                        **{
                            **q,
                            "player.policy": "vega",
                            "device.name": dev,
                            "device.config": cfg,
                            "seed": 0,
                        },
                    )
    if out:
        out.close()


def cmd_table(a: argparse.Namespace) -> None:
    """Markdown tables of a ``paper --out`` file: every row, then vega vs random paired by
    device, viewpoint trace and seed."""
    rows = [json.loads(line) for line in Path(a.file).read_text().splitlines() if line.strip()]
    setting = sorted({k for r in rows for k in r if "." in k or k == "seed"})
    cols = setting + [k for k in PAPER_KEYS if any(r.get(k) is not None for r in rows)]
    print("| scenario | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(f"{v:.3f}" if isinstance(v, float) else ("" if v is None else str(v)))
        print(f"| {r['scenario']} | " + " | ".join(cells) + " |")
    pairs: dict = {}
    for r in rows:
        if (
            r.get("player.policy") in ("vega", "random")
            and r.get("psnr_mean") is not None
            and "device.config" not in r
        ):
            k = (
                r["scenario"],
                r.get("device.name"),
                r.get("viewpoint.trace") or r.get("viewpoint.generator", "default"),
                r.get("seed", 0),
            )
            pairs.setdefault(k, {})[r["player.policy"]] = r["psnr_mean"]
    gaps = [
        (k, v["vega"] - v["random"])
        for k, v in sorted(pairs.items())
        if {"vega", "random"} <= set(v)
    ]
    if gaps:
        print(
            "\n| scenario | device | viewpoint | seed | vega − random PSNR (dB) |\n|---|---|---|---|---:|"
        )
        for (sc_, dev, tr, seed), g in gaps:
            print(f"| {sc_} | {dev} | {Path(str(tr)).stem} | {seed} | {g:+.3f} |")
        vals = [g for _, g in gaps]
        print(
            f"\nmean {statistics.mean(vals):+.3f} dB, min {min(vals):+.3f}, max {max(vals):+.3f}, "
            f"vega ahead in {sum(g > 0 for g in vals)} of {len(vals)}"
        )


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("timeline")
    t.add_argument("--scenario", default="court")
    t.add_argument("--policy", default="vega")
    t.add_argument("--repeats", type=int, default=7)
    ln = sub.add_parser("lanes")
    ln.add_argument("--scenario", default="court")
    ln.add_argument("--policy", default="vega")
    ln.add_argument("--repeats", type=int, default=7)
    ab = sub.add_parser("ab")
    ab.add_argument(
        "--old", required=True, help="the other checkout (e.g. `git worktree add /tmp/old HEAD~3`)"
    )
    ab.add_argument("--scenario", default="court")
    ab.add_argument("--policy", default="vega")
    ab.add_argument("--pairs", type=int, default=30)
    abw = sub.add_parser("_ab")
    abw.add_argument("--tree", required=True)
    abw.add_argument("--scenario", default="court")
    abw.add_argument("--policy", default="vega")
    m = sub.add_parser("memory")
    m.add_argument("--scenario", default="court")
    m.add_argument("--frames", type=int, nargs="+", default=[300, 3000])
    c = sub.add_parser("_mem")
    c.add_argument("--scenario", default="court")
    c.add_argument("--frames", type=int, default=300)
    f = sub.add_parser("full")
    f.add_argument("--scenario", default="court")
    f.add_argument("--policy", default="vega")
    f.add_argument(
        "--cold", action="store_true", help="also time a run with an empty ground-truth cache first"
    )
    q = sub.add_parser("paper")
    q.add_argument("--scenarios", nargs="+", default=["kitchen", "court"])
    q.add_argument("--seeds", type=int, default=3)
    q.add_argument(
        "--quality", action="store_true", help="the rendering grid (else the timeline grid)"
    )
    q.add_argument("--traces", nargs="*", help="viewpoint traces for the vega/random comparison")
    q.add_argument(
        "--set", help="scenario overrides as a JSON object, e.g. the fast-encode settings"
    )
    q.add_argument("--out", help="append the rows (JSON lines) to this file")
    q.add_argument("--devices", nargs="+", default=["galaxy-s24", "galaxy-s25"])
    q.add_argument(
        "--policies",
        nargs="+",
        default=["critical", "optimal", "dyn-only", "prox-only"],
        help="quality grid: the policies run once (seed 0) beside vega and random",
    )
    tb = sub.add_parser("table")
    tb.add_argument("file")
    for s in (t, ln, ab, abw, m, c, f, q):
        s.add_argument(
            "--approx",
            action="store_true",
            help="the scene's approximate layout, no encoded stream",
        )
        s.add_argument(
            "--stream", help="an encoded stream folder to play (instead of the encoder's cache)"
        )
    a = p.parse_args()
    if a.cmd != "_ab":  # a worker's first line is its "ready"
        print(machine_line(), flush=True)
    global STREAM
    STREAM = getattr(a, "stream", None)
    {
        "timeline": cmd_timeline,
        "lanes": cmd_lanes,
        "ab": cmd_ab,
        "_ab": cmd_ab_worker,
        "memory": cmd_memory,
        "_mem": cmd_mem_child,
        "full": cmd_full,
        "paper": cmd_paper,
        "table": cmd_table,
    }[a.cmd](a)


if __name__ == "__main__":
    main()
