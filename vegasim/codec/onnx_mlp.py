"""The colour MLP as ONNX graphs for onnxruntime, the stand-in for the phone's NPU.

Two graphs are built directly with ``onnx.helper`` (no exporter, no files):

- **fp32**: ``embedding @ W0e + dir_sh @ W0d + b0 -> ReLU -> Gemm -> ReLU -> Gemm -> out``,
  the same arithmetic as :func:`vegasim.codec.mlp.forward` (inputs ``embedding`` [M, L·F] and
  ``dir_sh`` [M, 16], output ``rgb`` [M, 3]).
- **int8** (QDQ, as a QNN/TFLite int8 model runs): static per-tensor quantisation.
  Activations are uint8, asymmetric, with scales from the min/max ranges calibrated on real
  embeddings when the key frame was trained (:attr:`KeyColour.act_range`); weights are int8,
  symmetric, per tensor, **restricted to 7 bits** ([-63, 63], see below); biases of
  single-input layers are int32 at scale ``s_in · s_w`` (the standard integer-GEMM
  convention); the first layer's two inputs keep separate scales (the SH values span about
  ±1, the embedding far more, and one shared scale would flatten the view dependence) and so
  its bias stays float; the output is uint8 over the calibrated [0, max] after a ReLU output
  (in steps of 1/255 after a sigmoid). Every tensor between layers passes through
  QuantizeLinear/DequantizeLinear where an int8 accelerator would hold int8 data, so
  onnxruntime computes the int8 model's numbers (and fuses what it can into integer kernels:
  MatMulIntegerToFloat for the embedding product, QGemm for the hidden layers).

**Why 7-bit weights.** onnxruntime's u8 × s8 GEMM on x86-64 with AVX2 or AVX-512 but no VNNI
multiplies with ``vpmaddubsw``, which adds each *pair* of raw uint8 × int8 products into an
int16 with saturation. With full-range weights a pair reaches 2 · 255 · 127 = 64,770 > 32,767,
and the sums clip: on an AVX2-only EPYC the previous (±127) graph was up to 43 output steps
(0.44 on a 0-1 scale) away from the exact integer result, while VNNI hosts (``vpdpbusd``,
32-bit sums) do not saturate (ARM64's ``sdot``/``udot`` neither; not measured). Signed int8
activations do not help: onnxruntime rewrites them to uint8 (+128) on x86 and runs the same
kernel (same 43 steps). With |w| <= 63 a pair is at most 2 · 255 · 63 = 32,130, so no kernel
that sums two products in 16 bits can saturate, and every host computes the integer result
(onnxruntime's quantiser calls this ``reduce_range``). A phone NPU would use all 8 weight
bits; the half-resolution weights make vegasim's int8 colours slightly worse than the
phone's (docs/benchmarks/colour.md gives the cost per preset). :func:`int8_reference` is the exact
integer computation and :func:`int8_error_model` the int8-vs-fp32 error that the step sizes
predict (the tolerances are multiples of it); the tests hold onnxruntime to both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from .colour_spec import SH_DIM, MLPSpec
from .onnx_session import INPUTS, OUTPUT, OnnxMLP  # noqa: F401  (OnnxMLP re-exported)

OPSET = 17
IR_VERSION = 8  # what every onnxruntime >= 1.14 reads

ACT_QMAX = 255
"""Largest raw activation value (uint8; the zero point lies inside 0..255, and integer
kernels multiply the raw values, subtracting the zero point afterwards)."""
WEIGHT_QMAX = 63
"""Largest |int8 weight|: 7 bits, so that :func:`pair_sum_bound` fits int16."""
INT16_MAX = 32767
INT8_MAX_SIGMAS = 6.0
"""Tolerance of any one int8 output against fp32, in standard deviations of
:func:`int8_error_model` (after its systematic part): the error is a sum of many small
independent roundings, close to Gaussian, which exceeds 6 σ with probability 2e-9 (so a
million outputs stay inside with probability 0.998; about 4 σ is the largest of 12,000)."""
INT8_RMS_FACTOR = 1.25
"""Tolerance of the int8-vs-fp32 RMS over a batch (after the systematic part) against the RMS
of :func:`int8_error_model`'s standard deviation: the noise model's independence assumption
holds only roughly; it predicts the measured RMS within 20 % on the tests' networks."""


def pair_sum_bound(act_qmax: int = ACT_QMAX, weight_qmax: int = WEIGHT_QMAX) -> int:
    """Largest |a0·w0 + a1·w1| of two raw activation × weight products, what ``vpmaddubsw``
    holds in a saturating int16 (32,130 for this scheme, <= 32,767)."""
    return 2 * act_qmax * weight_qmax


def _const(name: str, a: np.ndarray | np.generic) -> TensorProto:
    arr = np.asarray(a)  # scalars stay 0-d (ascontiguousarray would make them [1])
    return numpy_helper.from_array(arr if arr.ndim == 0 else np.ascontiguousarray(arr), name)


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


# -- the int8 scheme -----------------------------------------------------------------------
@dataclass(frozen=True)
class QParams:
    """Asymmetric uint8 quantisation: value = (q - zero_point) · scale, q in 0..255."""

    scale: float  # float32-representable (the graph stores float32)
    zero_point: int

    @property
    def grid(self) -> tuple[float, float]:
        """The smallest and largest representable values."""
        return -self.zero_point * self.scale, (ACT_QMAX - self.zero_point) * self.scale


def uint8_qparams(lo: float, hi: float) -> QParams:
    """Scale and zero point of asymmetric uint8 covering [lo, hi] (widened to include 0, as
    ORT's MinMax calibrator does, so that 0 is exact)."""
    lo, hi = min(float(lo), 0.0), max(float(hi), 0.0)
    scale = float(np.float32((hi - lo) / ACT_QMAX)) if hi > lo else 1.0
    zp = int(np.clip(round(-lo / scale), 0, ACT_QMAX))
    return QParams(scale, zp)


def int8_weight(w: np.ndarray, qmax: int = WEIGHT_QMAX) -> tuple[np.ndarray, float]:
    """Symmetric per-tensor quantisation of a weight to [-qmax, qmax]: (int8 values,
    float32-representable scale)."""
    amax = float(np.abs(w).max())
    scale = float(np.float32(amax / qmax)) if amax > 0 else 1.0
    q = np.clip(np.round(np.asarray(w, np.float64) / scale), -qmax, qmax)
    return q.astype(np.int8), scale


@dataclass(frozen=True, eq=False)
class QLayer:
    """A single-input layer: uint8 input, int8 weight, int32 bias at ``x.scale · w_scale``."""

    x: QParams
    w: np.ndarray  # int8 [in, out]
    w_scale: float
    b: np.ndarray  # int32 [out]

    @property
    def acc_scale(self) -> float:
        """The scale of the int32 accumulator (and of the bias)."""
        return self.x.scale * self.w_scale


@dataclass(frozen=True, eq=False)
class Int8MLP:
    """Every quantised tensor and parameter of the int8 graph (:func:`quantise`); the graph
    (:func:`build_int8`) and the integer reference (:func:`int8_reference`) both read it."""

    activation: str
    emb: QParams
    dsh: QParams
    w0e: np.ndarray  # int8 [E, H]
    w0e_scale: float
    w0d: np.ndarray  # int8 [16, H]
    w0d_scale: float
    b0: np.ndarray  # float32 [H]
    layers: tuple[QLayer, ...]  # layers 1 .. n-1
    logits: QParams  # the last layer's pre-activation
    out: QParams

    @property
    def out_step(self) -> float:
        """One output quantisation step."""
        return self.out.scale


def quantise(
    spec: MLPSpec,
    params: Mapping[str, np.ndarray],
    act_range: np.ndarray,
    weight_qmax: int = WEIGHT_QMAX,
) -> Int8MLP:
    """The int8 scheme's tensors for ``params`` calibrated by ``act_range`` ([layers + 3, 2]:
    embedding, dir_sh, each hidden, last pre-activation). ``weight_qmax`` other than
    :data:`WEIGHT_QMAX` is for measuring what the 7-bit restriction costs with
    :func:`int8_reference` (127: full-range weights); :func:`build_int8` always uses
    :data:`WEIGHT_QMAX`."""
    p = _check_params(spec, params)
    rng = np.asarray(act_range, np.float32)
    n = len(spec.shapes)
    assert rng.shape == (n + 2, 2)
    e = spec.n_embedding
    we, se = int8_weight(p[0][:e], weight_qmax)
    wd, sd = int8_weight(p[0][e:], weight_qmax)
    layers = []
    for i in range(1, n):
        x = uint8_qparams(*rng[1 + i])
        wq, ws = int8_weight(p[2 * i], weight_qmax)
        bq = np.round(p[2 * i + 1].astype(np.float64) / (x.scale * ws)).astype(np.int32)
        layers.append(QLayer(x, wq, ws, bq))
    if spec.activation == "sigmoid":
        out = QParams(float(np.float32(1.0 / 255.0)), 0)
    else:
        out = uint8_qparams(0.0, max(float(rng[n + 1, 1]), 1e-6))
    return Int8MLP(
        spec.activation, uint8_qparams(*rng[0]), uint8_qparams(*rng[1]),
        we, se, wd, sd, p[1], tuple(layers), uint8_qparams(*rng[n + 1]), out,
    )  # fmt: skip


class _QDQ:
    """Accumulates QuantizeLinear/DequantizeLinear pairs and quantised initialisers."""

    def __init__(self) -> None:
        self.nodes: list = []
        self.inits: list = []

    def qdq(self, x: str, qp: QParams, out: str | None = None) -> str:
        """Quantise ``x`` to uint8 and back (an int8 accelerator's activation)."""
        s, z = f"{x}_scale", f"{x}_zp"
        self.inits += [_const(s, np.float32(qp.scale)), _const(z, np.uint8(qp.zero_point))]
        self.nodes.append(helper.make_node("QuantizeLinear", [x, s, z], [f"{x}_q"]))
        y = out or f"{x}_dq"
        self.nodes.append(helper.make_node("DequantizeLinear", [f"{x}_q", s, z], [y]))
        return y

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
    m = quantise(spec, params, act_range)
    q = _QDQ()
    x_e = q.qdq(INPUTS[0], m.emb)
    x_d = q.qdq(INPUTS[1], m.dsh)
    q.nodes += [
        helper.make_node("MatMul", [x_e, q.const_dq("w0e", m.w0e, m.w0e_scale)], ["h0e"]),
        helper.make_node("MatMul", [x_d, q.const_dq("w0d", m.w0d, m.w0d_scale)], ["h0d"]),
        helper.make_node("Add", ["h0e", "h0d"], ["h0s"]),
    ]
    q.inits.append(_const("b0", m.b0))
    q.nodes.append(helper.make_node("Add", ["h0s", "b0"], ["z0"]))
    prev = "z0"
    for i, layer in enumerate(m.layers, start=1):
        q.nodes.append(helper.make_node("Relu", [prev], [f"a{i}"]))
        x = q.qdq(f"a{i}", layer.x)
        w_name = q.const_dq(f"w{i}", layer.w, layer.w_scale)
        b_name = q.const_dq(f"b{i}", layer.b, layer.acc_scale)
        q.nodes.append(helper.make_node("Gemm", [x, w_name, b_name], [f"z{i}"]))
        prev = f"z{i}"
    prev = q.qdq(prev, m.logits)
    act = "Sigmoid" if spec.activation == "sigmoid" else "Relu"
    q.nodes.append(helper.make_node(act, [prev], ["out"]))
    q.qdq("out", m.out, out=OUTPUT)
    return _graph(q.nodes, q.inits, spec, "vegasim_colour_mlp_int8")


# -- the exact integer reference and the error model ---------------------------------------
def quantize_linear(x: np.ndarray, qp: QParams) -> np.ndarray:
    """ONNX QuantizeLinear to uint8: ``saturate(round_half_even(x / scale) + zero_point)``,
    the division in ``x``'s float type (float32 for the graph's inputs, as onnxruntime);
    int64 values in 0..255."""
    x = np.asarray(x)
    q = np.rint(x / x.dtype.type(qp.scale)) + qp.zero_point
    return np.clip(q, 0, ACT_QMAX).astype(np.int64)


def _dequantize(q: np.ndarray, qp: QParams) -> np.ndarray:
    """DequantizeLinear: (q - zero_point) · scale, in float64 (exact for the values here)."""
    return (q - qp.zero_point) * qp.scale


def _int32(acc: np.ndarray) -> np.ndarray:
    if acc.size and int(np.abs(acc).max()) > np.iinfo(np.int32).max:
        raise OverflowError("int8 MLP accumulator exceeds int32")
    return acc


def int8_reference(
    m: Int8MLP,
    emb: np.ndarray,  # [M, E] float32
    dsh: np.ndarray,  # [M, 16] float32
) -> np.ndarray:
    """What the int8 graph computes, with exact integer products: inputs quantised as
    QuantizeLinear does, each layer's products summed in int32 from the same uint8/int8
    tensors (zero points subtracted), the sum rescaled to the graph's float32 tensor and
    requantised (round half to even, saturating). RGB [M, n_out] float32 on the output grid.

    onnxruntime agrees with it to within :func:`reference_tolerance` on every host: its
    float32 rescaling (one fused multiply instead of a product and a division) can put a
    value that lies within float32 rounding of a rounding boundary on the other side."""
    x_e = quantize_linear(np.asarray(emb, np.float32), m.emb) - m.emb.zero_point
    x_d = quantize_linear(np.asarray(dsh, np.float32), m.dsh) - m.dsh.zero_point
    acc_e = _int32(x_e @ m.w0e.astype(np.int64))
    acc_d = _int32(x_d @ m.w0d.astype(np.int64))
    z = acc_e * (m.emb.scale * m.w0e_scale) + acc_d * (m.dsh.scale * m.w0d_scale)
    z32 = (z + m.b0.astype(np.float64)).astype(np.float32)
    for layer in m.layers:
        x = quantize_linear(np.maximum(z32, 0.0), layer.x) - layer.x.zero_point
        acc = _int32(x @ layer.w.astype(np.int64) + layer.b.astype(np.int64))
        z32 = (acc * layer.acc_scale).astype(np.float32)
    zq = _dequantize(quantize_linear(z32, m.logits), m.logits)
    y = 1.0 / (1.0 + np.exp(-zq)) if m.activation == "sigmoid" else np.maximum(zq, 0.0)
    q = quantize_linear(y.astype(np.float32), m.out)
    return (_dequantize(q, m.out)).astype(np.float32)


def reference_tolerance(m: Int8MLP) -> float:
    """How far onnxruntime's int8 output may lie from :func:`int8_reference`: one float32
    near-tie per output (a value within float32 rounding, 2^-24 relative, of a rounding
    boundary, which onnxruntime's fused float32 rescaling may round the other way). At the
    logits' requantisation that moves the logit one step; at a unit of the last hidden layer
    it moves a logit by ``s_x·|ŵ|``, so the quantised logit by ``floor(s_x·|ŵ| / s_logit) + 1``
    steps. Carried through the output activation (slope at most 1/4 for a sigmoid, 1 for a
    ReLU), plus one output step for the final rounding. A saturating kernel put most outputs
    off, by up to 43 steps."""
    slope = 0.25 if m.activation == "sigmoid" else 1.0
    steps = 1
    if m.layers:
        last = m.layers[-1]
        flip = last.x.scale * float(np.abs(last.w.astype(np.int64)).max()) * last.w_scale
        steps = math.floor(flip / m.logits.scale) + 1
    return slope * steps * m.logits.scale + m.out.scale


def _clip(v: np.ndarray, qp: QParams) -> np.ndarray:
    """``v`` clipped to the grid's range (unchanged inside the calibrated range)."""
    return np.clip(v, *qp.grid)


def _act(activation: str, z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z)) if activation == "sigmoid" else np.maximum(z, 0.0)


def _forward(
    m: Int8MLP, p: Mapping[str, np.ndarray], x_e: np.ndarray, x_d: np.ndarray, clip: bool
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """The fp32 network in float64, optionally with every quantised tensor clipped to its
    grid's range: (each layer's inputs, starting with the embedding and the SH values; each
    pre-activation, the logits last; the output)."""
    c = _clip if clip else (lambda v, qp: v)
    xs = [c(x_e, m.emb), c(x_d, m.dsh)]
    e_cut = m.w0e.shape[0]
    pres = [xs[0] @ p["w0"][:e_cut] + xs[1] @ p["w0"][e_cut:] + p["b0"]]
    for i, layer in enumerate(m.layers, start=1):
        xs.append(c(np.maximum(pres[-1], 0.0), layer.x))
        pres.append(xs[-1] @ p[f"w{i}"] + p[f"b{i}"])
    pres[-1] = c(pres[-1], m.logits)
    return xs, pres, c(_act(m.activation, pres[-1]), m.out)


def int8_error_model(
    m: Int8MLP,
    params: Mapping[str, np.ndarray],
    emb: np.ndarray,  # [M, E]
    dsh: np.ndarray,  # [M, 16]
) -> tuple[np.ndarray, np.ndarray]:
    """The int8 − fp32 error that the scheme's step sizes give at these inputs, as a
    systematic part and a standard deviation, each [M, n_out]: the int8-vs-fp32 tolerance is
    ``|error − systematic| <= INT8_MAX_SIGMAS · sd`` per output, and the batch's RMS of
    ``error − systematic`` at most ``INT8_RMS_FACTOR`` times that of ``sd``.

    Systematic: clipping at the calibrated ranges (a residual frame's embeddings can leave the
    key's), the fp32 network with every quantised tensor clipped to its grid's range minus the
    plain fp32 network. Random: the standard quantisation-noise model about the clipped
    network; every rounding adds an independent error uniform over one step (variance s²/12
    for an activation of step s; a weight of step σ is off by an error of variance σ²/12).
    Through a layer ``z = x·W + b`` with input error variance ``v_x`` per unit, the output
    variance is ``v_x·Ŵ² + s_x²/12·ΣŴ² + σ²/12·Σx²`` (plus ``(s_x·σ)²/12`` for the int32
    bias); a ReLU passes the error of the units that are active or within two standard
    deviations of it and blocks the others; a sigmoid scales it by its slope y(1 − y). The
    worst case (every rounding the same way) is hundreds of times this and says nothing; the
    noise model predicts the measured RMS within 20 % on the tests' networks.
    """
    p = {k: np.asarray(v, np.float64) for k, v in params.items()}
    x_e, x_d = np.asarray(emb, np.float64), np.asarray(dsh, np.float64)
    y_plain = _forward(m, p, x_e, x_d, clip=False)[2]
    xs, pres, y = _forward(m, p, x_e, x_d, clip=True)
    w_e, w_d = m.w0e * m.w0e_scale, m.w0d * m.w0d_scale
    var = (
        m.emb.scale**2 / 12.0 * (w_e**2).sum(0)
        + m.dsh.scale**2 / 12.0 * (w_d**2).sum(0)
        + m.w0e_scale**2 / 12.0 * (xs[0] ** 2).sum(1, keepdims=True)
        + m.w0d_scale**2 / 12.0 * (xs[1] ** 2).sum(1, keepdims=True)
    )
    for layer, x, pre in zip(m.layers, xs[2:], pres):
        w = layer.w * layer.w_scale
        live = pre > -2.0 * np.sqrt(var)
        var = (
            np.where(live, var, 0.0) @ (w * w)
            + layer.x.scale**2 / 12.0 * (w * w).sum(0)
            + layer.w_scale**2 / 12.0 * (x * x).sum(1, keepdims=True)
            + layer.acc_scale**2 / 12.0
        )
    var = var + m.logits.scale**2 / 12.0
    if m.activation == "sigmoid":
        slope = y * (1.0 - y)
    else:
        slope = (pres[-1] > -2.0 * np.sqrt(var)).astype(np.float64)
    return y - y_plain, np.sqrt(var * slope**2 + m.out.scale**2 / 12.0)
