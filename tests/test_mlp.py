"""The colour MLP's shape and parameter count, its grouped first layer, and the SH
direction encoding against the renderer's SH evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vegasim.codec import colour_kernels as ck
from vegasim.codec import mlp
from vegasim.codec.mlp import MLPSpec
from vegasim.render.common import eval_sh


def unit_dirs(n: int, seed: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3)).astype(np.float32)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_default_mlp_is_the_papers() -> None:
    spec = MLPSpec()
    assert spec.shapes == [(48, 64), (64, 64), (64, 3)]
    assert spec.activation == "relu"
    assert spec.n_params == 48 * 64 + 64 + 64 * 64 + 64 + 64 * 3 + 3 == 7491
    assert spec.nbytes == 29_964  # 0.03 MB
    params = mlp.init_mlp(spec, torch.Generator().manual_seed(0))
    assert sum(p.numel() for p in params.values()) == 7491
    assert list(params) == spec.names == ["w0", "b0", "w1", "b1", "w2", "b2"]


def test_sh_basis_reproduces_the_renderers_sh_colour() -> None:
    rng = np.random.default_rng(0)
    sh = rng.normal(size=(200, 16, 3)).astype(np.float32)
    d = unit_dirs(200, 1)
    ref = eval_sh(sh.astype(np.float64), d.astype(np.float64))
    basis = mlp.sh_basis_numpy(d)
    np.testing.assert_allclose(np.einsum("mk,mkc->mc", basis, sh), ref, atol=1e-5)
    t = mlp.sh_basis_torch(torch.from_numpy(d)).numpy()
    np.testing.assert_allclose(t, basis, atol=1e-7)
    out = np.empty_like(basis)
    ck.sh_basis(d, out)
    np.testing.assert_allclose(out, basis, atol=1e-6)
    colour = mlp.sh_colour_torch(torch.from_numpy(sh), torch.from_numpy(basis)).numpy()
    np.testing.assert_allclose(colour, np.maximum(ref + 0.5, 0), atol=1e-5)


def test_sh_colour_of_lower_degree_uses_the_leading_terms() -> None:
    sh = np.zeros((1, 4, 3), np.float32)
    sh[0, 0] = 1.0
    basis = mlp.sh_basis_torch(torch.tensor([[0.0, 0.0, 1.0]]))
    c = mlp.sh_colour_torch(torch.from_numpy(sh), basis)
    assert c[0].tolist() == pytest.approx([0.5 + 0.28209479] * 3)


def test_grouped_first_layer_equals_repeated_embeddings() -> None:
    spec = MLPSpec(activation="sigmoid")
    gen = torch.Generator().manual_seed(1)
    params = mlp.init_mlp(spec, gen)
    emb = torch.randn(10, 32, generator=gen)
    dsh = mlp.sh_basis_torch(torch.from_numpy(unit_dirs(30, 2)))
    grouped = mlp.forward(spec, params, emb, dsh)
    flat = mlp.forward(spec, params, emb.repeat_interleave(3, 0), dsh)
    assert grouped.shape == (30, 3)
    torch.testing.assert_close(grouped, flat, atol=1e-6, rtol=0)
    # against a plain nn.Linear stack on the concatenated 48-wide input
    x = torch.cat([emb.repeat_interleave(3, 0), dsh], 1)
    h = torch.relu(x @ params["w0"] + params["b0"])
    h = torch.relu(h @ params["w1"] + params["b1"])
    plain = torch.sigmoid(h @ params["w2"] + params["b2"])
    torch.testing.assert_close(grouped, plain, atol=1e-6, rtol=0)


def test_layer_outputs_and_relu_output_activation() -> None:
    spec = MLPSpec(activation="relu")
    params = mlp.init_mlp(spec, torch.Generator().manual_seed(3))
    emb = torch.zeros(4, 32)
    dsh = mlp.sh_basis_torch(torch.from_numpy(unit_dirs(4, 4)))
    outs = mlp.layer_outputs(spec, params, emb, dsh)
    assert [o.shape[1] for o in outs] == [64, 64, 3]
    assert all(float(o.min()) >= 0 for o in outs[:-1])  # hidden outputs are post-ReLU
    torch.testing.assert_close(mlp.forward(spec, params, emb, dsh), torch.relu(outs[-1]))
    # the 3DGS "+0.5" sits in the last bias: a fresh relu MLP outputs about 0.5 + noise
    assert float(params["b2"].mean()) > 0.3
    with pytest.raises(ValueError):
        MLPSpec(activation="tanh")  # type: ignore[arg-type]
