"""The player's decoder (numba hash + onnxruntime MLP) against the torch path."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vegasim.codec import colour_kernels as ck
from vegasim.codec import hashgrid, onnx_mlp
from vegasim.codec.colour import ColourSpec, padded_aabb, predict, train_key, train_residual
from vegasim.codec.decode import ColourDecoder
from vegasim.codec.hashgrid import GridSpec
from vegasim.codec.mlp import MLPSpec
from vegasim.testing.colour import textured_sphere

GRID = dict(levels=6, base_resolution=4, finest_resolution=96)
SPEC = ColourSpec(
    GridSpec(log2_table=13, **GRID),
    GridSpec(log2_table=7, **GRID),
    MLPSpec(n_embedding=12, hidden=32),
)


@pytest.fixture(scope="module")
def trained():
    pos, sh = textured_sphere(3000, seed=5)
    kw = dict(lr=1e-2, batch=2048, seed=0, threads=1)
    key = train_key(SPEC, pos, sh, aabb=padded_aabb(pos), iters=60, **kw)
    changed = sh.copy()
    changed[:, 0, 1] += 0.5
    res = train_residual(SPEC, key, pos, changed, iters=30, **kw)
    d = np.random.default_rng(0).normal(size=(3000, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return pos, d, key, res


def test_numba_lookup_agrees_with_torch(trained) -> None:
    pos, _, key, res = trained
    dec = ColourDecoder(SPEC, key)
    x01 = hashgrid.normalise(torch.from_numpy(pos), torch.from_numpy(key.aabb))
    ref = hashgrid.encode(SPEC.big, key.torch_table, x01).numpy()
    np.testing.assert_allclose(dec.embed(pos), ref, atol=1e-5)
    ref_res = ref + hashgrid.encode(SPEC.tiny, res.torch_table, x01).numpy()
    np.testing.assert_allclose(dec.embed(pos, res), ref_res, atol=1e-5)


def test_lookup_on_fp16_storage_is_close_to_the_fp32_master() -> None:
    spec = GridSpec()
    gen = torch.Generator().manual_seed(0)
    master = (torch.rand(spec.n_entries, 2, generator=gen) - 0.5) * 4  # trained-like magnitudes
    stored = master.numpy().astype(np.float16)
    x = torch.rand(5000, 3, generator=gen)
    ref = hashgrid.encode(spec, master, x).numpy()
    from vegasim.codec import colour_kernels as ck

    meta = spec.level_arrays()
    out = np.empty_like(ref)
    lo, ext = np.zeros(3, np.float32), np.ones(3, np.float32)
    dummy = np.zeros((1, 1), np.float32)
    ck.embed(
        x.numpy(), lo, ext, meta["res"], meta["dense"], meta["offset"], np.int64(2**19 - 1),
        stored.astype(np.float32), meta["dense"], meta["offset"], np.int64(0), dummy, False, out,
    )  # fmt: skip
    assert float(np.abs(out - ref).max()) < 2e-3  # fp16 rounding of |v| <= 2: <= 1e-3 per entry


def test_fp32_colours_match_torch_and_int8_within_tolerance(trained) -> None:
    pos, d, key, res = trained
    for residual in (None, res):
        ref = predict(SPEC, key, pos, d, residual, backend="torch")
        fp32 = ColourDecoder(SPEC, key, mlp="fp32").colours(pos, d, residual)
        assert fp32.shape == (3000, 3) and fp32.dtype == np.float32
        assert float(np.abs(fp32 - ref).max()) < 1e-5
        dec = ColourDecoder(SPEC, key, mlp="int8")
        emb = dec.embed(pos, residual)
        int8 = dec.mlp(emb, d)
        # the exact integer result, on every host
        dsh = np.empty((len(d), 16), np.float32)
        ck.sh_basis(d, dsh)
        q = onnx_mlp.quantise(SPEC.mlp, key.mlp, key.act_range)
        exact = onnx_mlp.int8_reference(q, emb, dsh)
        assert float(np.abs(int8 - exact).max()) <= onnx_mlp.reference_tolerance(q) * (1 + 1e-6)
        # within the tolerance the scheme's step sizes give (the residual's embeddings leave
        # the key's calibrated range: the error model counts the clipping)
        err = (int8 - fp32).astype(np.float64)
        mean, sd = onnx_mlp.int8_error_model(q, key.mlp, emb, dsh)
        err -= mean
        assert float(np.abs(err / sd).max()) <= onnx_mlp.INT8_MAX_SIGMAS
        rms, rms_sd = float(np.sqrt(np.mean(err**2))), float(np.sqrt(np.mean(sd**2)))
        assert rms <= onnx_mlp.INT8_RMS_FACTOR * rms_sd


def test_tasks_run_apart_on_any_subset(trained) -> None:
    pos, d, key, res = trained
    dec = ColourDecoder(SPEC, key)
    full = dec.colours(pos, d, res)
    idx = np.array([5, 17, 2999, 0, 5])
    emb = dec.embed(pos[idx], res)
    assert emb.shape == (5, SPEC.big.embedding_dim)
    np.testing.assert_allclose(dec.mlp(emb, d[idx]), full[idx], atol=1e-6)
    assert dec.colours(pos[:0], d[:0]).shape == (0, 3)
    with pytest.raises(ValueError):
        dec.mlp(emb, d[:3])
    with pytest.raises(ValueError):
        ColourDecoder(SPEC, key, mlp="fp16")  # type: ignore[arg-type]


def test_positions_outside_the_box_clamp_to_its_faces(trained) -> None:
    _, _, key, _ = trained
    dec = ColourDecoder(SPEC, key)
    lo, hi = key.aabb
    inside = np.array([[lo[0], (lo[1] + hi[1]) / 2, hi[2]]], np.float32)
    outside = inside + np.array([[-3.0, 0.0, 5.0]], np.float32)
    np.testing.assert_array_equal(dec.embed(outside), dec.embed(inside))
