"""The colour MLP's onnxruntime sessions, built from a content-keyed cache of the graphs' bytes.

Building a graph (:mod:`vegasim.codec.onnx_mlp`) needs the ``onnx`` package, whose import
alone (with ``ml_dtypes``) cost about 1.2 CPU-s of every full run, for a few 30 KB graphs.
So the serialized graph is kept under ``cache_dir("onnx")``, named by a hash of everything
its bytes follow from: the graph kind (fp32 or int8), the MLP's shape, the parameters and
calibration ranges (values, dtypes, shapes), the source of ``onnx_mlp.py`` itself and the
installed ``onnx`` release (read from its package metadata, not imported), so that any
change to the builders or to what serializes them is a new entry. A run that finds its graphs there imports
neither ``onnx`` nor the builders, and gives onnxruntime the very bytes that building them
would (the same session, so the same colours bit for bit).

An entry is the SHA-256 of the graph's bytes followed by the bytes, written atomically
(:func:`vegasim.cache.write_atomic`); one whose digest does not match (truncated, damaged) is
discarded with a warning and built again.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cache import cache_dir, discard, write_atomic
from .colour_spec import MLPSpec

if TYPE_CHECKING:
    import onnx

INPUTS = ("embedding", "dir_sh")  # the graphs' inputs and output (onnx_mlp uses these names)
OUTPUT = "rgb"
_BUILDERS = Path(__file__).with_name("onnx_mlp.py")


def _key(
    kind: str, spec: MLPSpec, params: Mapping[str, np.ndarray], act_range: np.ndarray | None
) -> str:
    h = hashlib.sha256(_BUILDERS.read_bytes())
    h.update(f"onnx {_onnx_release()}".encode())
    h.update(json.dumps({"kind": kind, "spec": asdict(spec)}, sort_keys=True).encode())
    arrays = sorted(params.items()) + ([("act_range", act_range)] if act_range is not None else [])
    for name, a in arrays:
        arr = np.ascontiguousarray(a)
        h.update(f"{name}:{arr.dtype.str}:{arr.shape}".encode())
        h.update(arr.tobytes())
    return h.hexdigest()[:24]


def _onnx_release() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("onnx")
    except PackageNotFoundError:
        return "absent"


def graph_bytes(
    kind: str,
    spec: MLPSpec,
    params: Mapping[str, np.ndarray],
    act_range: np.ndarray | None = None,
) -> bytes:
    """The serialized ``kind`` graph (``"fp32"``, or ``"int8"`` calibrated by ``act_range``)
    of the MLP ``params``, from the cache or built (and cached)."""
    if kind not in ("fp32", "int8"):
        raise ValueError(f"kind must be 'fp32' or 'int8', got {kind!r}")
    if (kind == "int8") != (act_range is not None):
        raise ValueError("the int8 graph, and only it, takes calibration ranges")
    path = cache_dir("onnx") / f"{kind}-{_key(kind, spec, params, act_range)}.onnx"
    try:
        entry = path.read_bytes()
    except FileNotFoundError:
        entry = None
    if entry is not None:
        if hashlib.sha256(entry[32:]).digest() == entry[:32]:
            return entry[32:]
        discard(path, f"{path}: its digest does not match its bytes")
    from .onnx_mlp import build_fp32, build_int8

    if act_range is None:
        model = build_fp32(spec, params)
    else:
        model = build_int8(spec, params, act_range)
    data = model.SerializeToString()
    write_atomic(path, lambda f: f.write(hashlib.sha256(data).digest() + data))
    return data


class OnnxMLP:
    """An onnxruntime session of one of the MLP's graphs (built once per GOV), from its
    serialized bytes (:func:`graph_bytes`) or the ``onnx`` model itself.

    Its threads block instead of spinning while they wait for work: onnxruntime's default
    spin-wait made a 2-thread session cost 2.3x the CPU of a 1-thread one for the same
    8,000-row call (6.9 against 3.0 CPU-ms, measured between calls that do other work, as
    the player's do), for no gain in wall time on a shared machine. Waiting changes no
    result."""

    def __init__(self, model: bytes | onnx.ModelProto, threads: int | None = None) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.inter_op_num_threads = 1
        if threads:
            opts.intra_op_num_threads = int(threads)
        opts.log_severity_level = 3  # ORT warns about QDQ nodes it leaves unfused
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        data = model if isinstance(model, bytes) else model.SerializeToString()
        self.session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])

    def __call__(
        self,
        emb: np.ndarray,  # [M, E] float32
        dsh: np.ndarray,  # [M, 16] float32
    ) -> np.ndarray:
        """RGB [M, 3] float32."""
        if emb.shape[0] == 0:
            return np.zeros((0, 3), np.float32)
        feeds = {
            INPUTS[0]: np.ascontiguousarray(emb, np.float32),
            INPUTS[1]: np.ascontiguousarray(dsh, np.float32),
        }
        out: Any = self.session.run([OUTPUT], feeds)[0]
        return out
