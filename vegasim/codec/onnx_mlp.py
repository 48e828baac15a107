"""The colour MLP as ONNX graphs for onnxruntime, the stand-in for the phone's NPU.

Two graphs are built directly with ``onnx.helper`` (no exporter, no files):

- **fp32**: ``embedding @ W0e + dir_sh @ W0d + b0 -> ReLU -> Gemm -> ReLU -> Gemm -> out``,
  the same arithmetic as :func:`vegasim.codec.mlp.forward` (inputs ``embedding`` [M, L·F] and
  ``dir_sh`` [M, 16], output ``rgb`` [M, 3]).
- **int8** (QDQ, as a QNN/TFLite int8 model runs): static per-tensor quantisation.
  Activations are uint8, asymmetric, with scales from the min/max ranges calibrated on real
  embeddings when the key frame was trained (:attr:`KeyColour.act_range`); weights are int8,
  symmetric, per tensor; biases of single-input layers are int32 at scale
  ``s_in · s_w`` (the standard integer-GEMM convention); the first layer's two inputs keep
  separate scales (the SH values span about ±1, the embedding far more, and one shared scale
  would flatten the view dependence) and so its bias stays float; the output is uint8 over
  the calibrated [0, max] after a ReLU output (in steps of 1/255 after a sigmoid). Every
  tensor between layers passes through QuantizeLinear/DequantizeLinear where an int8
  accelerator would hold int8 data, so onnxruntime computes the int8 model's numbers (and
  fuses what it can into integer kernels: QGemm for the hidden layers).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from .mlp import SH_DIM, MLPSpec

OPSET = 17
IR_VERSION = 8  # what every onnxruntime >= 1.14 reads
INPUTS = ("embedding", "dir_sh")
OUTPUT = "rgb"


def _const(name: str, a: np.ndarray) -> TensorProto:
    return numpy_helper.from_array(np.ascontiguousarray(a), name)


def _graph(nodes, inits, spec: MLPSpec, name: str) -> onnx.ModelProto:
    inputs = [
        helper.make_tensor_value_info(INPUTS[0], TensorProto.FLOAT, ["M", spec.n_embedding]),
        helper.make_tensor_value_info(INPUTS[1], TensorProto.FLOAT, ["M", SH_DIM]),
    ]
    output = helper.make_tensor_value_info(OUTPUT, TensorProto.FLOAT, ["M", spec.n_out])
    graph = helper.make_graph(nodes, name, inputs, [output], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = IR_VERSION
    model.producer_name = "vegasim"
    onnx.checker.check_model(model)
    return model


def _check_params(spec: MLPSpec, params: Mapping[str, np.ndarray]) -> list[np.ndarray]:
    out = []
    for i, (n_in, n_out) in enumerate(spec.shapes):
        w = np.asarray(params[f"w{i}"], np.float32)
        b = np.asarray(params[f"b{i}"], np.float32)
        assert w.shape == (n_in, n_out) and b.shape == (n_out,)
        out += [w, b]
    return out


def build_fp32(spec: MLPSpec, params: Mapping[str, np.ndarray]) -> onnx.ModelProto:
    """The fp32 graph of the MLP (``params``: w0 [48, 64], b0 [64], ... as stored)."""
    p = _check_params(spec, params)
    e = spec.n_embedding
    n = len(spec.shapes)
    inits = [_const("w0e", p[0][:e]), _const("w0d", p[0][e:]), _const("b0", p[1])]
    nodes = [
        helper.make_node("Gemm", [INPUTS[0], "w0e", "b0"], ["h0e"]),
        helper.make_node("MatMul", [INPUTS[1], "w0d"], ["h0d"]),
        helper.make_node("Add", ["h0e", "h0d"], ["z0"]),
    ]
    prev = "z0"
    for i in range(1, n):
        nodes.append(helper.make_node("Relu", [prev], [f"a{i}"]))
        inits += [_const(f"w{i}", p[2 * i]), _const(f"b{i}", p[2 * i + 1])]
        nodes.append(helper.make_node("Gemm", [f"a{i}", f"w{i}", f"b{i}"], [f"z{i}"]))
        prev = f"z{i}"
    act = "Sigmoid" if spec.activation == "sigmoid" else "Relu"
    nodes.append(helper.make_node(act, [prev], [OUTPUT]))
    return _graph(nodes, inits, spec, "vegasim_colour_mlp_fp32")


# -- int8 ----------------------------------------------------------------------------------
def uint8_qparams(lo: float, hi: float) -> tuple[float, int]:
    """Scale and zero point of asymmetric uint8 covering [lo, hi] (widened to include 0, as
    ORT's MinMax calibrator does, so that 0 is exact)."""
    lo, hi = min(float(lo), 0.0), max(float(hi), 0.0)
    scale = (hi - lo) / 255.0 if hi > lo else 1.0
    zp = int(np.clip(round(-lo / scale), 0, 255))
    return scale, zp


def int8_weight(w: np.ndarray) -> tuple[np.ndarray, float]:
    """Symmetric per-tensor int8 quantisation of a weight: (int8 values, scale)."""
    amax = float(np.abs(w).max())
    scale = amax / 127.0 if amax > 0 else 1.0
    return np.clip(np.round(w / scale), -127, 127).astype(np.int8), scale


class _QDQ:
    """Accumulates QuantizeLinear/DequantizeLinear pairs and quantised initialisers."""

    def __init__(self) -> None:
        self.nodes: list = []
        self.inits: list = []

    def qdq(self, x: str, scale: float, zp: int) -> str:
        """Quantise ``x`` to uint8 and back (an int8 accelerator's activation)."""
        s, z = f"{x}_scale", f"{x}_zp"
        self.inits += [_const(s, np.float32(scale)), _const(z, np.uint8(zp))]
        self.nodes.append(helper.make_node("QuantizeLinear", [x, s, z], [f"{x}_q"]))
        self.nodes.append(helper.make_node("DequantizeLinear", [f"{x}_q", s, z], [f"{x}_dq"]))
        return f"{x}_dq"

    def const_dq(self, name: str, q: np.ndarray, scale: float) -> str:
        """A quantised initialiser (int8 weight or int32 bias) and its DequantizeLinear."""
        s, z = f"{name}_scale", f"{name}_zp"
        zero = np.int8(0) if q.dtype == np.int8 else np.int32(0)
        self.inits += [_const(f"{name}_q", q), _const(s, np.float32(scale)), _const(z, zero)]
        self.nodes.append(helper.make_node("DequantizeLinear", [f"{name}_q", s, z], [name]))
        return name


def build_int8(
    spec: MLPSpec,
    params: Mapping[str, np.ndarray],
    act_range: np.ndarray,  # [layers + 3, 2]: embedding, dir_sh, each hidden, last pre-activation
) -> onnx.ModelProto:
    """The int8 (QDQ) graph of the MLP, calibrated by ``act_range`` (see the module
    docstring)."""
    p = _check_params(spec, params)
    rng = np.asarray(act_range, np.float32)
    n = len(spec.shapes)
    assert rng.shape == (n + 2, 2)
    e = spec.n_embedding
    q = _QDQ()
    x_e = q.qdq(INPUTS[0], *uint8_qparams(*rng[0]))
    x_d = q.qdq(INPUTS[1], *uint8_qparams(*rng[1]))
    we, se = int8_weight(p[0][:e])
    wd, sd = int8_weight(p[0][e:])
    q.nodes += [
        helper.make_node("MatMul", [x_e, q.const_dq("w0e", we, se)], ["h0e"]),
        helper.make_node("MatMul", [x_d, q.const_dq("w0d", wd, sd)], ["h0d"]),
        helper.make_node("Add", ["h0e", "h0d"], ["h0s"]),
    ]
    q.inits.append(_const("b0", p[1]))
    q.nodes.append(helper.make_node("Add", ["h0s", "b0"], ["z0"]))
    prev = "z0"
    in_scale = 0.0
    for i in range(1, n):
        q.nodes.append(helper.make_node("Relu", [prev], [f"a{i}"]))
        in_scale, zp = uint8_qparams(*rng[1 + i])
        x = q.qdq(f"a{i}", in_scale, zp)
        wq, ws = int8_weight(p[2 * i])
        bq = np.round(p[2 * i + 1] / (in_scale * ws)).astype(np.int32)
        w_name = q.const_dq(f"w{i}", wq, ws)
        b_name = q.const_dq(f"b{i}", bq, in_scale * ws)
        q.nodes.append(helper.make_node("Gemm", [x, w_name, b_name], [f"z{i}"]))
        prev = f"z{i}"
    prev = q.qdq(prev, *uint8_qparams(*rng[n + 1]))
    act = "Sigmoid" if spec.activation == "sigmoid" else "Relu"
    q.nodes.append(helper.make_node(act, [prev], ["out_f"]))
    if spec.activation == "sigmoid":
        out_scale, out_zp = 1.0 / 255.0, 0
    else:
        out_scale, out_zp = uint8_qparams(0.0, max(float(rng[n + 1, 1]), 1e-6))
    s, z = "out_scale", "out_zp"
    q.inits += [_const(s, np.float32(out_scale)), _const(z, np.uint8(out_zp))]
    q.nodes += [
        helper.make_node("QuantizeLinear", ["out_f", s, z], ["out_q"]),
        helper.make_node("DequantizeLinear", ["out_q", s, z], [OUTPUT]),
    ]
    return _graph(q.nodes, q.inits, spec, "vegasim_colour_mlp_int8")


# -- running -------------------------------------------------------------------------------
class OnnxMLP:
    """An onnxruntime session of one of the graphs above (built once per GOV)."""

    def __init__(self, model: onnx.ModelProto, threads: int | None = None) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.inter_op_num_threads = 1
        if threads:
            opts.intra_op_num_threads = int(threads)
        opts.log_severity_level = 3  # ORT warns about QDQ nodes it leaves unfused
        self.model = model
        self.session = ort.InferenceSession(
            model.SerializeToString(), opts, providers=["CPUExecutionProvider"]
        )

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
        return self.session.run([OUTPUT], feeds)[0]
