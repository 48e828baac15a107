"""The timeline's fast paths write what the plain code would: the trace writer's hand-built
JSON against the json module's, a task slice against a plain slice, and jitter drawn in
blocks against one draw per task."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vegasim.soc.latency import Jitter
from vegasim.trace import TraceWriter, _args, _dumps

ARGS = [
    {"frame": 3, "object": -1, "gaussians": 0},
    {"tasks": 12},
    {"seconds": 0.1 + 0.2, "zero": -0.0, "tiny": 1e-300, "big": 1.5e300},
    {"ok": True, "no": False, "none": None},
    {"name": 'chunk "é"\n', "ünï": 1},
    {"latency_ms": 16.666667, "deadline_met": True, "computed": 4},
]


@pytest.mark.parametrize("args", ARGS)
def test_args_are_the_json_modules_bytes(args: dict[str, object]) -> None:
    assert _args(args, {}) == _dumps(args)
    keys: dict[str, str] = {}
    _args(args, keys)
    assert _args(args, keys) == _dumps(args)  # with the keys already quoted


def test_args_the_json_module_refuses_are_refused() -> None:
    with pytest.raises(ValueError):
        _args({"x": math.nan}, {})
    with pytest.raises(ValueError):
        _args({"x": math.inf}, {})
    with pytest.raises(TypeError):
        _args({"x": np.int64(3)}, {})  # as json.dumps: numpy ints are not JSON
    assert _args({"x": np.float64(0.5)}, {}) == _dumps({"x": np.float64(0.5)})


def _events(path: Path) -> list[dict[str, object]]:
    return json.loads(path.read_text())["traceEvents"]


def test_task_slice_and_counter_fast_paths_write_the_same_bytes(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path, fast in ((a, False), (b, True)):
        w = TraceWriter(path, process_name="p")
        for start, end in ((0, 1500), (1500, 1500), (2001, 7_000_123)):
            if fast:
                w.task_slice("gpu.1", "hash", start, end, 4, 17, 2048)
            else:
                w.slice("gpu.1", "hash", start, end, {"frame": 4, "object": 17, "gaussians": 2048})
        if fast:
            w.counter_int("queue gpu", 1234, "tasks", 3)
        else:
            w.counter("queue gpu", 1234, {"tasks": 3})
        w.flow(1, "gpu.1", 10, "npu", 2000, "hash->mlp")
        w.close({"seed": 1})
        assert w.n_events == 1 + 2 * 2 + 3 + 1 + 2  # process, 2 tracks named and sorted, ...
    assert a.read_bytes() == b.read_bytes()
    ev = _events(b)
    assert ev[3]["args"] == {"frame": 4, "object": 17, "gaussians": 2048}
    assert ev[5]["ts"] == 2.001 and ev[5]["dur"] == 6998.122


def test_jitter_in_blocks_is_one_draw_per_task() -> None:
    jit = Jitter({"cpu": 0.1, "gpu": 0.2, "npu": 0.0}, seed=5)
    names = sorted(["cpu", "gpu", "npu"])
    kids = np.random.SeedSequence([5, 0x5EED]).spawn(len(names))
    ref = {n: np.random.default_rng(c) for n, c in zip(names, kids, strict=True)}
    order = ["cpu", "gpu", "npu", "gpu"] * 200  # past a block on gpu
    for p in order:
        s = {"cpu": 0.1, "gpu": 0.2, "npu": 0.0}[p]
        want = 1.0 if s == 0 else math.exp(s * ref[p].standard_normal() - 0.5 * s * s)
        assert jit.factor(p) == want
