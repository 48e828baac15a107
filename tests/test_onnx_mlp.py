"""ONNX graphs of the colour MLP: fp32 against torch (1e-5); int8 against the exact integer
reference (on every host) and against fp32 within the tolerance its step sizes give; the
scheme's bounds; the quantisation parameters."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch
from onnx import numpy_helper

from vegasim.codec import mlp, onnx_mlp
from vegasim.codec.mlp import MLPSpec
from vegasim.codec.onnx_mlp import OnnxMLP, QParams


def setup(activation: str = "sigmoid", seed: int = 0):
    spec = MLPSpec(activation=activation)  # type: ignore[arg-type]
    gen = torch.Generator().manual_seed(seed)
    params = mlp.init_mlp(spec, gen)
    # scale up to a trained network's magnitudes, so that the output is not flat 0.5
    params = {k: v * 2.0 for k, v in params.items()}
    emb = torch.randn(4000, 32, generator=gen) * 0.8
    d = torch.randn(4000, 3, generator=gen)
    dsh = mlp.sh_basis_torch(d / d.norm(dim=1, keepdim=True))
    return calibrated(spec, params, emb, dsh)


def calibrated(spec: MLPSpec, params: dict, emb: torch.Tensor, dsh: torch.Tensor):
    """The fp32 reference and min/max calibration of ``params`` on these inputs."""
    ref = mlp.forward(spec, params, emb, dsh).numpy()
    outs = mlp.layer_outputs(spec, params, emb, dsh)
    rng = np.array([[float(t.min()), float(t.max())] for t in [emb, dsh, *outs]], np.float32)
    np_params = {k: v.numpy() for k, v in params.items()}
    return spec, np_params, emb.numpy(), dsh.numpy(), ref, rng


def worst_case_pairs():
    """A network whose every weight quantises to ±WEIGHT_QMAX and whose embeddings sit at the
    top of their range (raw 255): the adjacent products that a 16-bit pairwise kernel adds
    reach 2 · 255 · WEIGHT_QMAX, the scheme's bound."""
    spec = MLPSpec(activation="relu")
    gen = torch.Generator().manual_seed(7)
    sign = lambda *s: torch.randint(0, 2, s, generator=gen).float() * 2 - 1  # noqa: E731
    params = {}
    for i, (n_in, n_out) in enumerate(spec.shapes):
        params[f"w{i}"] = sign(n_in, n_out) / n_in**0.5
        params[f"b{i}"] = torch.zeros(n_out)
    params["b2"] += 0.5
    emb = torch.where(torch.rand(2000, 32, generator=gen) < 0.9, 1.0, 0.0)  # 1.0: raw 255
    d = torch.randn(2000, 3, generator=gen)
    dsh = mlp.sh_basis_torch(d / d.norm(dim=1, keepdim=True))
    return calibrated(spec, params, emb, dsh)


CASES = {
    "sigmoid": lambda: setup("sigmoid", seed=1),
    "relu": lambda: setup("relu", seed=1),
    "relu-seed2": lambda: setup("relu", seed=2),
    "worst-case-pairs": worst_case_pairs,
}


@pytest.mark.parametrize("activation", ["sigmoid", "relu"])
def test_fp32_graph_matches_torch(activation: str) -> None:
    spec, params, emb, dsh, ref, _ = setup(activation)
    model = onnx_mlp.build_fp32(spec, params)
    ops = [n.op_type for n in model.graph.node]
    assert set(ops) <= {"Gemm", "MatMul", "Add", "Relu", "Sigmoid"}
    out = OnnxMLP(model, threads=1)(emb, dsh)
    assert out.shape == (4000, 3) and out.dtype == np.float32
    assert float(np.abs(out - ref).max()) < 1e-5


@pytest.mark.parametrize("case", list(CASES))
def test_int8_graph_computes_the_exact_integer_result(case: str) -> None:
    """On a host whose integer GEMM saturates (AVX2 or AVX-512 without VNNI), full-range
    int8 weights put 77-80 % of the outputs off this reference, by up to 43 steps."""
    spec, params, emb, dsh, _, rng = CASES[case]()
    q = onnx_mlp.quantise(spec, params, rng)
    ref = onnx_mlp.int8_reference(q, emb, dsh)
    for threads in (1, 2):
        out = OnnxMLP(onnx_mlp.build_int8(spec, params, rng), threads=threads)(emb, dsh)
        diff = np.abs(out - ref)
        assert float(diff.max()) <= onnx_mlp.reference_tolerance(q) * (1 + 1e-6)
        assert float(np.mean(diff > q.out_step / 2)) <= 1e-3  # near-ties are rare


def test_the_worst_case_really_reaches_the_bound() -> None:
    spec, params, emb, _, _, rng = worst_case_pairs()
    q = onnx_mlp.quantise(spec, params, rng)
    raw = onnx_mlp.quantize_linear(emb, q.emb)  # what the integer kernel multiplies
    w = q.w0e.astype(np.int64)
    pairs = raw[:, 0:32:2, None] * w[None, 0:32:2] + raw[:, 1:32:2, None] * w[None, 1:32:2]
    assert int(np.abs(pairs).max()) == onnx_mlp.pair_sum_bound()


def test_the_scheme_cannot_saturate_a_16_bit_pairwise_kernel() -> None:
    """Fails on every machine, not only on those that saturate, if the scheme changes to
    one whose pairwise products could exceed int16 (e.g. full-range int8 weights)."""
    assert onnx_mlp.pair_sum_bound() <= onnx_mlp.INT16_MAX
    spec, params, _, _, _, rng = setup("relu")
    model = onnx_mlp.build_int8(spec, params, rng)
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    weights = {k: v for k, v in inits.items() if k.startswith("w") and k.endswith("_q")}
    assert sorted(weights) == ["w0d_q", "w0e_q", "w1_q", "w2_q"]
    for name, w in weights.items():
        assert w.dtype == np.int8
        w_max = int(np.abs(w.astype(np.int64)).max())
        assert w_max <= onnx_mlp.WEIGHT_QMAX, name
        assert 2 * 255 * w_max <= onnx_mlp.INT16_MAX, name
        if name in ("w1_q", "w2_q"):  # int32 accumulator with its bias
            bias = np.abs(inits[name.replace("w", "b", 1)].astype(np.int64)).max()
            assert w.shape[0] * 255 * w_max + bias < 2**31
    # every activation the integer kernels multiply is uint8 (raw 0..255)
    for node in model.graph.node:
        if node.op_type == "QuantizeLinear":
            assert inits[node.input[2]].dtype == np.uint8


def test_graph_and_reference_read_the_same_tensors() -> None:
    spec, params, _, _, _, rng = setup("relu")
    q = onnx_mlp.quantise(spec, params, rng)
    model = onnx_mlp.build_int8(spec, params, rng)
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    np.testing.assert_array_equal(inits["w0e_q"], q.w0e)
    np.testing.assert_array_equal(inits["w0d_q"], q.w0d)
    for i, layer in enumerate(q.layers, start=1):
        np.testing.assert_array_equal(inits[f"w{i}_q"], layer.w)
        np.testing.assert_array_equal(inits[f"b{i}_q"], layer.b)
        assert float(inits[f"a{i}_scale"]) == layer.x.scale
        assert int(inits[f"a{i}_zp"]) == layer.x.zero_point
    assert float(inits["embedding_scale"]) == q.emb.scale
    assert float(inits["out_scale"]) == q.out.scale


@pytest.mark.parametrize("activation", ["sigmoid", "relu"])
def test_int8_graph_is_close_to_fp32(activation: str) -> None:
    spec, params, emb, dsh, ref, rng = setup(activation, seed=1)
    model = onnx_mlp.build_int8(spec, params, rng)
    ops = {n.op_type for n in model.graph.node}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops
    out = OnnxMLP(model, threads=1)(emb, dsh)
    err = (out - ref).astype(np.float64)
    q = onnx_mlp.quantise(spec, params, rng)
    mean, sd = onnx_mlp.int8_error_model(q, params, emb, dsh)
    err -= mean  # clipping's systematic part (none here: the inputs are the calibration set)
    assert float(np.abs(err / sd).max()) <= onnx_mlp.INT8_MAX_SIGMAS
    rms, rms_sd = float(np.sqrt(np.mean(err**2))), float(np.sqrt(np.mean(sd**2)))
    assert 0.7 * rms_sd < rms <= onnx_mlp.INT8_RMS_FACTOR * rms_sd  # the model is not slack
    assert float(np.abs(err).max()) > 1e-4  # it really is quantised
    if activation == "sigmoid":  # outputs land on the uint8 grid of 1/255
        np.testing.assert_allclose(out * 255, np.round(out * 255), atol=1e-3)


def test_weights_are_stored_as_int8() -> None:
    spec, params, _, _, _, rng = setup()
    model = onnx_mlp.build_int8(spec, params, rng)
    kinds = {i.name: i.data_type for i in model.graph.initializer}
    assert kinds["w1_q"] == onnx.TensorProto.INT8 and kinds["b1_q"] == onnx.TensorProto.INT32
    assert kinds["w0e_q"] == onnx.TensorProto.INT8


def test_quantisation_parameters() -> None:
    qp = onnx_mlp.uint8_qparams(-1.0, 3.0)
    assert qp.scale == pytest.approx(4 / 255) and qp.zero_point == 64
    assert qp.scale == float(np.float32(qp.scale))  # what the graph stores
    assert onnx_mlp.uint8_qparams(0.5, 2.0) == QParams(pytest.approx(2 / 255), 0)  # widened to 0
    assert onnx_mlp.uint8_qparams(0.0, 0.0) == QParams(1.0, 0)
    w = np.array([[-0.4, 0.25], [1.0, 0.0]], np.float32)
    q, s = onnx_mlp.int8_weight(w)
    assert s == pytest.approx(1 / 63) and s == float(np.float32(s))
    assert q.dtype == np.int8 and q.tolist() == [[-25, 16], [63, 0]]  # 7 bits: |q| <= 63


def test_quantize_linear_rounds_half_to_even_and_saturates() -> None:
    x = np.array([0.5, 1.5, 2.5, -0.5, -1.5, 300.0, -20.0], np.float32)
    q = onnx_mlp.quantize_linear(x, QParams(1.0, 10))
    assert q.tolist() == [10, 12, 12, 10, 8, 255, 0]


def test_empty_batch() -> None:
    spec, params, *_ = setup()
    net = OnnxMLP(onnx_mlp.build_fp32(spec, params))
    out = net(np.zeros((0, 32), np.float32), np.zeros((0, 16), np.float32))
    assert out.shape == (0, 3)
