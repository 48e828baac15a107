"""The colour MLP's graphs from the cache are the bytes building them gives, a damaged entry is
built again, and a player whose graphs are cached decodes without importing torch or onnx
(the two imports cost about 3.7 CPU-s of every full run)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from vegasim.cache import cache_dir
from vegasim.codec import onnx_mlp
from vegasim.codec.colour_spec import MLPSpec
from vegasim.codec.onnx_session import graph_bytes


def _params(seed: int) -> tuple[MLPSpec, dict[str, np.ndarray], np.ndarray]:
    spec = MLPSpec()
    rng = np.random.default_rng(seed)
    params = {}
    for i, (n_in, n_out) in enumerate(spec.shapes):
        params[f"w{i}"] = (rng.standard_normal((n_in, n_out)) / np.sqrt(n_in)).astype(np.float32)
        params[f"b{i}"] = (rng.standard_normal(n_out) * 0.1).astype(np.float32)
    act = np.tile(np.array([[-2.0, 2.0]], np.float32), (spec.layers + 3, 1))
    act[-2:] = [[0.0, 1.0], [-4.0, 4.0]]
    return spec, params, act


def _entries() -> set[str]:
    return {p.name for p in cache_dir("onnx").iterdir() if not p.name.startswith(".")}


@pytest.mark.parametrize("kind", ["fp32", "int8"])
def test_a_cached_graph_is_the_built_graph(kind: str) -> None:
    spec, params, act = _params(1)
    rng_arg = act if kind == "int8" else None
    built = (
        onnx_mlp.build_fp32(spec, params)
        if kind == "fp32"
        else onnx_mlp.build_int8(spec, params, act)
    ).SerializeToString()
    before = _entries()
    first = graph_bytes(kind, spec, params, rng_arg)
    (new,) = _entries() - before  # one entry written
    assert first == built
    assert graph_bytes(kind, spec, params, rng_arg) == built and _entries() - before == {new}
    other = dict(params, b0=params["b0"] + np.float32(1e-3))  # other weights: another entry
    assert graph_bytes(kind, spec, other, rng_arg) != built
    assert len(_entries() - before) == 2


def test_a_damaged_entry_is_built_again(caplog) -> None:
    spec, params, act = _params(2)
    good = graph_bytes("int8", spec, params, act)
    (path,) = [p for p in cache_dir("onnx").iterdir() if p.read_bytes()[32:] == good]
    path.write_bytes(path.read_bytes()[:-100])  # truncated
    assert graph_bytes("int8", spec, params, act) == good
    assert "damaged cache entry" in caplog.text
    assert path.read_bytes()[32:] == good


def test_calibration_ranges_go_with_the_int8_graph_only() -> None:
    spec, params, act = _params(3)
    with pytest.raises(ValueError):
        graph_bytes("int8", spec, params, None)
    with pytest.raises(ValueError):
        graph_bytes("fp32", spec, params, act)


def test_a_warm_decoder_imports_neither_torch_nor_onnx() -> None:
    script = textwrap.dedent(
        """
        import sys
        import numpy as np
        from vegasim.codec.colour_spec import ColourSpec, KeyColour
        from vegasim.codec.decode import ColourDecoder
        from vegasim.codec.manifest_parse import colour_spec_from  # a stream's spec
        from vegasim.playback import quality  # the player's decode path
        from vegasim.scenario_tables import EncoderConfig

        spec = ColourSpec.from_config(EncoderConfig(big_log2_table=12))
        rng = np.random.default_rng(0)
        big = (rng.standard_normal((spec.big.n_entries, spec.big.features)) * 1e-2)
        mlp = {}
        for i, (n_in, n_out) in enumerate(spec.mlp.shapes):
            mlp[f"w{i}"] = rng.standard_normal((n_in, n_out)).astype(np.float32) / 8
            mlp[f"b{i}"] = np.zeros(n_out, np.float32)
        act = np.tile(np.array([[-2.0, 2.0]], np.float32), (spec.mlp.layers + 3, 1))
        key = KeyColour(big.astype(np.float16), mlp, np.array([[-1.0] * 3, [1.0] * 3], np.float32), act)
        for kind in ("fp32", "int8"):
            pos = rng.uniform(-1, 1, (100, 3)).astype(np.float32)
            d = pos / np.linalg.norm(pos, axis=1, keepdims=True)
            assert ColourDecoder(spec, key, mlp=kind, threads=1).colours(pos, d).shape == (100, 3)
        print(sorted(m for m in ("torch", "onnx") if m in sys.modules))
        """
    )
    env = dict(os.environ)  # the test session's cache (VEGASIM_CACHE)
    runs = [
        subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300
        )
        for _ in range(2)
    ]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert runs[0].stdout.strip() == "['onnx']"  # the first run builds the graphs
    assert runs[1].stdout.strip() == "[]"  # the second finds them cached


def test_sessions_wait_without_spinning() -> None:
    """A session's threads block while they wait: onnxruntime's default spin-wait cost a
    2-thread session 2.3x the CPU of a 1-thread one, and a full run 6 CPU-s."""
    from vegasim.codec.onnx_session import OnnxMLP

    spec, params, _ = _params(4)
    net = OnnxMLP(graph_bytes("fp32", spec, params), threads=2)
    opts = net.session.get_session_options()
    assert opts.get_session_config_entry("session.intra_op.allow_spinning") == "0"
