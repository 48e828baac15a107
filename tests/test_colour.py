"""Colour codec training: sizes of the paper's spec, loss and PSNR on a textured sphere, the
residual frame's gain over its key, determinism, and the tensors round trip."""

from __future__ import annotations

import numpy as np
import pytest

from vegasim.codec.colour import (
    ColourSpec,
    KeyColour,
    ResidualColour,
    colour_psnr,
    padded_aabb,
    predict,
    train_key,
    train_residual,
)
from vegasim.codec.colour_train import DirSampler
from vegasim.codec.hashgrid import GridSpec
from vegasim.codec.mlp import MLPSpec
from vegasim.errors import UserError
from vegasim.scenario_tables import EncoderConfig
from vegasim.testing.colour import textured_sphere

GRID = dict(levels=8, base_resolution=4, finest_resolution=128)
SPEC = ColourSpec(
    GridSpec(log2_table=14, **GRID),
    GridSpec(log2_table=8, **GRID),
    MLPSpec(n_embedding=16, hidden=32),
)
KEY_PSNR_DB = 23.0  # measured 25.7 dB (200 steps of 4096 Gaussians, 5K-Gaussian sphere)
RESIDUAL_GAIN_DB = 3.0  # measured +5.6 dB (19.5 -> 25.1) on the half-recoloured sphere
TRAIN = dict(lr=1e-2, batch=4096, seed=0, threads=1)


@pytest.fixture(scope="module")
def sphere():
    pos, sh = textured_sphere(5000, seed=0)
    changed = sh.copy()
    changed[pos[:, 0] > 0.3, 0, 0] += 1.0  # half the sphere turns redder
    key = train_key(SPEC, pos, sh, aabb=padded_aabb(pos), iters=200, **TRAIN)
    return pos, sh, changed, key


def test_default_spec_sizes_are_the_papers() -> None:
    spec = ColourSpec.from_config(EncoderConfig())
    assert spec.big_nbytes == 24_395_700  # 24.4 MB
    assert spec.tiny_nbytes == 131_072  # 0.125 MiB
    assert spec.mlp.n_params == 7491 and spec.mlp_nbytes == 29_964  # 0.03 MB
    assert spec.mlp.n_in == 48
    assert ColourSpec.from_dict(spec.to_dict()) == spec
    with pytest.raises(UserError):
        ColourSpec.from_dict({"big": {}})


def test_config_knobs_reach_the_spec() -> None:
    cfg = EncoderConfig(
        levels=8, features=4, big_log2_table=12, tiny_log2_table=6, mlp_hidden=16, mlp_layers=1
    )
    spec = ColourSpec.from_config(cfg)
    assert spec.big.table_size == 4096 and spec.tiny.table_size == 64
    assert spec.mlp.shapes == [(32 + 16, 16), (16, 3)]


def test_key_training_reduces_loss_and_reaches_psnr(sphere) -> None:
    pos, sh, _, key = sphere
    st = key.stats
    assert st is not None and st.iters == 200 and st.gaussians_per_step == 4096
    assert st.loss_last < st.loss_first / 5
    assert st.psnr_db > KEY_PSNR_DB
    assert key.big_table.dtype == np.float16 and key.big_table.shape == (SPEC.big.n_entries, 2)
    # the stats' PSNR is colour_psnr on the stored tables
    assert colour_psnr(SPEC, key, pos, sh, seed=0) == pytest.approx(st.psnr_db)


def test_residual_improves_a_changed_frame_over_its_key(sphere) -> None:
    pos, _, changed, key = sphere
    before = colour_psnr(SPEC, key, pos, changed)
    res = train_residual(SPEC, key, pos, changed, iters=100, **TRAIN)
    assert res.tiny_table.shape == (SPEC.tiny.n_entries, 2) and res.tiny_table.dtype == np.float16
    assert res.stats.psnr_db > before + RESIDUAL_GAIN_DB
    # the key is untouched by residual training
    assert colour_psnr(SPEC, key, pos, changed) == before


def test_zero_iteration_residual_is_the_key(sphere) -> None:
    pos, sh, _, key = sphere
    res = train_residual(SPEC, key, pos, sh, iters=1, lr=1e-12, batch=64, seed=0)
    d = np.tile(np.array([[0.0, 0.0, 1.0]], np.float32), (50, 1))
    with_res = predict(SPEC, key, pos[:50], d, res)
    np.testing.assert_allclose(with_res, predict(SPEC, key, pos[:50], d), atol=1e-6)


def test_training_is_deterministic() -> None:
    pos, sh = textured_sphere(2000, seed=3)
    box = padded_aabb(pos)
    kw = dict(aabb=box, iters=15, lr=1e-2, batch=1024)
    a = train_key(SPEC, pos, sh, seed=7, **kw)
    b = train_key(SPEC, pos, sh, seed=7, **kw)
    c = train_key(SPEC, pos, sh, seed=8, **kw)
    assert a.big_table.tobytes() == b.big_table.tobytes()
    assert all(a.mlp[k].tobytes() == b.mlp[k].tobytes() for k in a.mlp)
    assert a.act_range.tobytes() == b.act_range.tobytes()
    assert a.big_table.tobytes() != c.big_table.tobytes()
    ra = train_residual(SPEC, a, pos, sh, iters=10, lr=1e-2, batch=1024, seed=1)
    rb = train_residual(SPEC, b, pos, sh, iters=10, lr=1e-2, batch=1024, seed=1)
    assert ra.tiny_table.tobytes() == rb.tiny_table.tobytes()


def test_tensors_round_trip_and_checks(sphere) -> None:
    pos, sh, _, key = sphere
    d = key.tensors()
    mlp_names = {f"mlp.{k}{i}" for i in range(3) for k in "wb"}
    assert set(d) == {"big_table", "aabb", "mlp_act_range"} | mlp_names
    assert d["big_table"].dtype == np.float16 and d["mlp.w0"].dtype == np.float32
    assert d["aabb"].shape == (2, 3)
    back = KeyColour.from_tensors(SPEC, d)
    dirs = np.tile(np.array([[0.6, 0.0, 0.8]], np.float32), (100, 1))
    got, want = predict(SPEC, back, pos[:100], dirs), predict(SPEC, key, pos[:100], dirs)
    np.testing.assert_array_equal(got, want)
    with pytest.raises(UserError, match="big_table"):
        KeyColour.from_tensors(SPEC, {**d, "big_table": d["big_table"][:-1]})
    with pytest.raises(UserError, match="mlp.b2"):
        KeyColour.from_tensors(SPEC, {k: v for k, v in d.items() if k != "mlp.b2"})
    res = ResidualColour(np.zeros((SPEC.tiny.n_entries, 2), np.float16))
    assert ResidualColour.from_tensors(SPEC, res.tensors()).tiny_table.shape == res.tiny_table.shape
    with pytest.raises(UserError, match="tiny_table"):
        ResidualColour.from_tensors(SPEC, {"tiny_table": np.zeros((3, 2), np.float16)})


def test_rig_biased_directions() -> None:
    import torch

    pos = torch.zeros(100, 3)
    gen = torch.Generator().manual_seed(0)
    origins = np.array([[0.0, 0.0, -5.0]], np.float32)  # one camera on -z looking at +z
    d = DirSampler(pos, None, origins).sample(torch.arange(100), 4, gen)
    assert d.shape == (400, 3)
    np.testing.assert_allclose(d.norm(dim=1).numpy(), 1.0, atol=1e-6)
    share = float((d[:, 2] > 0.7).float().mean())
    assert 0.6 < share < 0.9  # 75% from the rig (jittered), 25% uniform
    u = DirSampler(pos, None, None).sample(torch.arange(100), 4, gen)
    assert abs(float(u[:, 2].mean())) < 0.15
    v = DirSampler(pos, np.array([[1.0, 0, 0]]), None).sample(torch.arange(100), 2, gen)
    assert float((v[:, 0] > 0.7).float().mean()) > 0.6


def test_bad_inputs() -> None:
    pos, sh = textured_sphere(10)
    kw = dict(iters=1, lr=1e-2, batch=8, seed=0)
    with pytest.raises(ValueError, match="aabb"):
        train_key(SPEC, pos, sh, aabb=[[0, 0, 0], [0, 1, 1]], **kw)
    with pytest.raises(ValueError, match="sh"):
        train_key(SPEC, pos, sh[:5], aabb=padded_aabb(pos), **kw)
    with pytest.raises(ValueError, match="K in"):
        train_key(SPEC, pos, sh[:, :5], aabb=padded_aabb(pos), **kw)


def test_lower_sh_degree_and_weights_train() -> None:
    pos, sh = textured_sphere(1000, seed=2)
    w = np.linspace(0.1, 1.0, 1000).astype(np.float32)
    kw = dict(aabb=padded_aabb(pos), lr=1e-2, seed=0)
    key = train_key(SPEC, pos, sh[:, :4], iters=20, batch=512, weights=w, **kw)
    assert key.stats.loss_last < key.stats.loss_first
    empty = train_key(SPEC, pos[:0], sh[:0], iters=5, batch=8, **kw)
    assert empty.stats is None and empty.big_table.shape[0] == SPEC.big.n_entries


def test_tables_do_not_depend_on_the_thread_count() -> None:
    """The default thread count adapts to the machine's load; that must not change results."""
    pos, sh = textured_sphere(10000, seed=4)
    kw = dict(aabb=padded_aabb(pos), iters=4, lr=1e-2, batch=8192, seed=3)
    a = train_key(SPEC, pos, sh, threads=1, **kw)
    b = train_key(SPEC, pos, sh, threads=2, **kw)
    assert a.big_table.tobytes() == b.big_table.tobytes()
    assert all(a.mlp[k].tobytes() == b.mlp[k].tobytes() for k in a.mlp)
    ra = train_residual(SPEC, a, pos, sh, iters=3, lr=1e-2, batch=8192, seed=1, threads=1)
    rb = train_residual(SPEC, a, pos, sh, iters=3, lr=1e-2, batch=8192, seed=1, threads=2)
    assert ra.tiny_table.tobytes() == rb.tiny_table.tobytes()
