"""The Chrome Trace Event writer: exact µs decimals, valid JSON, named tracks, slices with
args, counters, flows; and a player run's trace has what Perfetto needs."""

from __future__ import annotations

import json

from vegasim.trace import NullTrace, TraceWriter, us


def test_us_is_exact():
    assert us(0) == "0" and us(1000) == "1" and us(1234567) == "1234.567" and us(5) == "0.005"
    assert us(-1500) == "-1.500" and us(10**15 + 1) == "1000000000000.001"


def test_us_is_the_quotient_and_remainder_written_out():
    """The digit-slicing fast path against the arithmetic definition, across the boundaries
    (three digits, whole µs, negatives) and at random."""
    import random

    def ref(ns: int) -> str:
        q, r = divmod(abs(ns), 1000)
        sign = "-" if ns < 0 else ""
        return f"{sign}{q}.{r:03d}" if r else f"{sign}{q}"

    rng = random.Random(7)
    values = list(range(-2100, 2100)) + [k * 1000 for k in range(-40, 40)]
    values += [rng.randrange(-(10**13), 10**13) for _ in range(5000)]
    assert [us(v) for v in values] == [ref(v) for v in values]


def test_writer_produces_trace_event_json(tmp_path):
    p = tmp_path / "t.json"
    with TraceWriter(p, process_name="phone") as t:
        t.slice("gpu", "hash", 1000, 3500, {"frame": 1, "object": 2, "gaussians": 10})
        t.slice("npu", "mlp", 3500, 4000)
        t.counter("buffer", 2000, {"seconds": 1.5})
        t.flow(7, "gpu", 1000, "npu", 3500, "hash->mlp")
        t.instant("gpu", "mark", 4200)
        t.close({"seed": 3})
    d = json.loads(p.read_text())
    ev = d["traceEvents"]
    names = {
        e["args"]["name"]: e["tid"] for e in ev if e["ph"] == "M" and e["name"] == "thread_name"
    }
    assert list(names) == ["gpu", "npu"]
    x = [e for e in ev if e["ph"] == "X"]
    assert x[0] == {
        "ph": "X",
        "cat": "task",
        "name": "hash",
        "pid": 1,
        "tid": names["gpu"],
        "ts": 1,
        "dur": 2.5,
        "args": {"frame": 1, "object": 2, "gaussians": 10},
    }
    s, f = [e for e in ev if e["ph"] in "sf"]
    assert (s["id"], f["id"], f["bp"], s["tid"], f["tid"]) == (
        7,
        7,
        "e",
        names["gpu"],
        names["npu"],
    )
    assert [e for e in ev if e["ph"] == "C"][0]["args"] == {"seconds": 1.5}
    assert d["otherData"] == {"seed": 3} and d["displayTimeUnit"] == "ms"


def test_null_trace_accepts_everything():
    t = NullTrace()
    t.slice("a", "b", 0, 1)
    t.counter("c", 0, {})
    t.flow(1, "a", 0, "b", 1)
    t.close()


def test_player_trace_has_tracks_slices_counters_and_flows(tmp_path):
    from test_player import FixedCams, flat_profile, small  # noqa: F401  (the same fixtures)

    from vegasim.core import Environment
    from vegasim.network import BandwidthTrace
    from vegasim.playback.engine import Engine
    from vegasim.playback.settings import PlayerSettings
    from vegasim.policies import get_policy
    from vegasim.soc import build_device, get_config

    class Sink:
        def frame(self, r):
            pass

        def objects(self, rs):
            pass

    env = Environment()
    dev = build_device(env, flat_profile(), get_config("cpu+gpu+npu"), seed=0)
    p = tmp_path / "trace.json"
    tr = TraceWriter(p, process_name="flat")
    eng = Engine(
        env,
        dev,
        small(n_frames=10),
        get_policy("vega"),
        FixedCams(),
        PlayerSettings(rtt_ms=1.0),
        BandwidthTrace.constant(100),
        seed=0,
        sink=Sink(),
        trace=tr,
    )
    eng.run()
    tr.close()
    ev = json.loads(p.read_text())["traceEvents"]
    tracks = {e["args"]["name"] for e in ev if e.get("name") == "thread_name"}
    assert {"cpu", "gpu", "npu", "network", "frames"} <= tracks
    tasks = {e["name"] for e in ev if e["ph"] == "X" and e["cat"] == "task"}
    assert tasks == {"gov_switch", "reconstruct", "cull", "hash", "mlp", "sort", "raster"}
    hashes = [e for e in ev if e["ph"] == "X" and e["name"] == "hash"]
    assert all({"frame", "object", "gaussians"} <= set(e["args"]) for e in hashes)
    counters = {e["name"] for e in ev if e["ph"] == "C"}
    assert {"buffer", "queue cpu", "queue gpu", "queue npu"} <= counters
    flows = {e["name"] for e in ev if e["ph"] == "s"}
    assert flows == {"hash->mlp", "into raster"}
    assert sum(1 for e in ev if e["ph"] == "s") == sum(1 for e in ev if e["ph"] == "f")
