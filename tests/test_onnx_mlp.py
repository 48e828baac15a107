"""ONNX graphs of the colour MLP: fp32 against torch (1e-5), int8 within its stated
tolerance, and the quantisation parameters."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from vegasim.codec import mlp, onnx_mlp
from vegasim.codec.mlp import MLPSpec
from vegasim.codec.onnx_mlp import OnnxMLP

INT8_MAX_ABS = 0.05  # stated tolerance of the int8 MLP against fp32 (colours in [0, 1])
INT8_MIN_PSNR_DB = 35.0


def setup(activation: str = "sigmoid", seed: int = 0):
    spec = MLPSpec(activation=activation)  # type: ignore[arg-type]
    gen = torch.Generator().manual_seed(seed)
    params = mlp.init_mlp(spec, gen)
    # scale up to a trained network's magnitudes, so that the output is not flat 0.5
    params = {k: v * 2.0 for k, v in params.items()}
    emb = torch.randn(4000, 32, generator=gen) * 0.8
    d = torch.randn(4000, 3, generator=gen)
    dsh = mlp.sh_basis_torch(d / d.norm(dim=1, keepdim=True))
    ref = mlp.forward(spec, params, emb, dsh).numpy()
    outs = mlp.layer_outputs(spec, params, emb, dsh)
    rng = np.array([[float(t.min()), float(t.max())] for t in [emb, dsh, *outs]], np.float32)
    np_params = {k: v.numpy() for k, v in params.items()}
    return spec, np_params, emb.numpy(), dsh.numpy(), ref, rng


@pytest.mark.parametrize("activation", ["sigmoid", "relu"])
def test_fp32_graph_matches_torch(activation: str) -> None:
    spec, params, emb, dsh, ref, _ = setup(activation)
    model = onnx_mlp.build_fp32(spec, params)
    ops = [n.op_type for n in model.graph.node]
    assert set(ops) <= {"Gemm", "MatMul", "Add", "Relu", "Sigmoid"}
    out = OnnxMLP(model, threads=1)(emb, dsh)
    assert out.shape == (4000, 3) and out.dtype == np.float32
    assert float(np.abs(out - ref).max()) < 1e-5


@pytest.mark.parametrize("activation", ["sigmoid", "relu"])
def test_int8_graph_is_close_to_fp32(activation: str) -> None:
    spec, params, emb, dsh, ref, rng = setup(activation, seed=1)
    model = onnx_mlp.build_int8(spec, params, rng)
    ops = {n.op_type for n in model.graph.node}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops
    out = OnnxMLP(model, threads=1)(emb, dsh)
    err = out - ref
    assert float(np.abs(err).max()) < INT8_MAX_ABS
    psnr = -10 * np.log10(np.mean(err**2))
    assert psnr > INT8_MIN_PSNR_DB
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
    scale, zp = onnx_mlp.uint8_qparams(-1.0, 3.0)
    assert scale == pytest.approx(4 / 255) and zp == 64
    assert onnx_mlp.uint8_qparams(0.5, 2.0) == (pytest.approx(2 / 255), 0)  # widened to 0
    assert onnx_mlp.uint8_qparams(0.0, 0.0) == (1.0, 0)
    w = np.array([[-0.5, 0.25], [1.0, 0.0]], np.float32)
    q, s = onnx_mlp.int8_weight(w)
    assert s == pytest.approx(1 / 127) and q.tolist() == [[-64, 32], [127, 0]]


def test_empty_batch() -> None:
    spec, params, *_ = setup()
    net = OnnxMLP(onnx_mlp.build_fp32(spec, params))
    out = net(np.zeros((0, 32), np.float32), np.zeros((0, 16), np.float32))
    assert out.shape == (0, 3)
