"""Hash encoding against a direct per-point reference (level resolutions, dense index,
spatial hash, trilinear weights), the paper's table sizes, and the numba fast path."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from vegasim.codec import hashgrid
from vegasim.codec.hashgrid import GridSpec

SMALL = GridSpec(levels=6, features=2, log2_table=10, base_resolution=3, finest_resolution=64)


# -- the reference: one point at a time, straight from the definitions ----------------------
def ref_resolutions(levels: int, n_min: int, n_max: int) -> list[int]:
    b = math.exp((math.log(n_max) - math.log(n_min)) / (levels - 1))
    return [int(math.floor(n_min * b**lvl + 1e-9)) for lvl in range(levels)]


def ref_corners(spec: GridSpec, x: np.ndarray) -> tuple[list[int], list[float]]:
    """Rows and weights of one point x in [0, 1]^3 (8 per level, level by level)."""
    t = 2**spec.log2_table
    rows, weights, offset = [], [], 0
    for r in ref_resolutions(spec.levels, spec.base_resolution, spec.finest_resolution):
        dense = (r + 1) ** 3 <= t
        p = [np.float32(x[k]) * np.float32(r) for k in range(3)]
        i0 = [min(int(math.floor(p[k])), r - 1) for k in range(3)]
        f = [float(p[k] - np.float32(i0[k])) for k in range(3)]
        for c in range(8):
            d = [(c >> k) & 1 for k in range(3)]
            v = [i0[k] + d[k] for k in range(3)]
            if dense:
                idx = v[0] + v[1] * (r + 1) + v[2] * (r + 1) ** 2
            else:  # tcnn: uint32 products XORed, then mod T
                h = (v[0] * 1) & 0xFFFFFFFF
                h ^= (v[1] * 2654435761) & 0xFFFFFFFF
                h ^= (v[2] * 805459861) & 0xFFFFFFFF
                idx = h % t
            w = 1.0
            for k in range(3):
                w *= f[k] if d[k] else 1.0 - f[k]
            rows.append(offset + idx)
            weights.append(w)
        offset += (r + 1) ** 3 if dense else t
    return rows, weights


def ref_embed(spec: GridSpec, table: np.ndarray, x: np.ndarray) -> np.ndarray:
    rows, weights = ref_corners(spec, x)
    out = np.zeros((spec.levels, spec.features))
    for j, (row, w) in enumerate(zip(rows, weights)):
        out[j // 8] += w * table[row].astype(np.float64)
    return out.reshape(-1)


def points(n: int, seed: int) -> np.ndarray:
    """Random points in [0, 1]^3 plus the box's corners, faces and edges."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3)).astype(np.float32)
    corners = np.array([[(c >> k) & 1 for k in range(3)] for c in range(8)], np.float32)
    faces = rng.random((12, 3)).astype(np.float32)
    faces[np.arange(12), np.arange(12) % 3] = np.arange(12) % 2
    return np.concatenate([x, corners, faces, [[0.5, 0.5, 0.5], [1.0, 0.25, 0.0]]])


# -- tests ----------------------------------------------------------------------------------
def test_default_resolutions_and_sizes_are_the_papers() -> None:
    big = GridSpec()
    assert big.resolutions == (
        16, 22, 30, 42, 58, 80, 111, 153, 212, 294, 406, 561, 776, 1072, 1482, 2048
    )  # fmt: skip
    assert big.resolutions == tuple(ref_resolutions(16, 16, 2048))
    assert big.growth == pytest.approx(128 ** (1 / 15))
    assert big.dense == (True,) * 5 + (False,) * 11  # 59^3 fits 2^19, 81^3 does not
    assert big.n_entries == 17**3 + 23**3 + 31**3 + 43**3 + 59**3 + 11 * 2**19 == 6_098_925
    assert big.nbytes == 24_395_700  # 24.4 MB (paper: 24 MB)
    tiny = GridSpec(log2_table=11)
    assert not any(tiny.dense)  # 17^3 > 2^11: every level hashed
    assert tiny.nbytes == 16 * 2**11 * 2 * 2 == 131_072  # 0.125 MiB
    assert big.same_levels(tiny)
    assert big.offsets[:3] == (0, 17**3, 17**3 + 23**3)


def test_small_spec_mixes_dense_and_hashed_levels() -> None:
    assert SMALL.resolutions == tuple(ref_resolutions(6, 3, 64)) == (3, 5, 10, 18, 34, 64)
    assert SMALL.dense == (True, True, False, False, False, False)  # 6^3 <= 1024 < 11^3


def test_single_level_grid() -> None:
    g = GridSpec(levels=1, base_resolution=8, finest_resolution=8, log2_table=12)
    assert g.resolutions == (8,) and g.dense == (True,) and g.n_entries == 729


def test_corners_match_reference() -> None:
    x = points(40, 1)
    rows, w = hashgrid.corners(SMALL, torch.from_numpy(x))
    for i in range(len(x)):
        r_ref, w_ref = ref_corners(SMALL, x[i])
        assert rows[i].reshape(-1).tolist() == r_ref
        np.testing.assert_allclose(w[i].reshape(-1).numpy(), w_ref, atol=3e-6)
    np.testing.assert_allclose(w.sum(-1).numpy(), 1.0, atol=1e-6)
    assert int(rows.max()) < SMALL.n_entries and int(rows.min()) >= 0


def test_default_grid_corners_match_reference_at_fine_levels() -> None:
    x = points(6, 2)
    rows, _ = hashgrid.corners(GridSpec(), torch.from_numpy(x))
    for i in range(len(x)):
        assert rows[i].reshape(-1).tolist() == ref_corners(GridSpec(), x[i])[0]


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_encode_matches_reference(backend: str) -> None:
    x = points(40, 3)
    table = torch.randn(SMALL.n_entries, SMALL.features, generator=torch.Generator().manual_seed(0))
    enc = hashgrid.encode if backend == "torch" else hashgrid.encode_fast
    got = enc(SMALL, table, torch.from_numpy(x)).numpy()
    ref = np.stack([ref_embed(SMALL, table.numpy(), xi) for xi in x])
    np.testing.assert_allclose(got, ref, atol=1e-5)


def test_embedding_at_a_vertex_is_the_table_entry() -> None:
    table = torch.arange(SMALL.n_entries * 2, dtype=torch.float32).view(-1, 2)
    r = SMALL.resolutions[0]
    x = torch.tensor([[1 / r, 2 / r, 0.0]])  # vertex (1, 2, 0) of level 0 (dense)
    emb = hashgrid.encode(SMALL, table, x)
    row = 1 + 2 * (r + 1)
    assert emb[0, :2].tolist() == pytest.approx(table[row].tolist(), abs=1e-3)


@pytest.mark.parametrize("backend", ["torch", "numba"])
def test_gradient_is_the_transposed_interpolation(backend: str) -> None:
    x = points(30, 4)
    table = torch.zeros(SMALL.n_entries, SMALL.features, requires_grad=True)
    enc = hashgrid.encode if backend == "torch" else hashgrid.encode_fast
    g = torch.randn(len(x), SMALL.embedding_dim, generator=torch.Generator().manual_seed(1))
    (enc(SMALL, table, torch.from_numpy(x)) * g).sum().backward()
    ref = np.zeros((SMALL.n_entries, SMALL.features))
    for i, xi in enumerate(x):
        rows, weights = ref_corners(SMALL, xi)
        for j, (row, w) in enumerate(zip(rows, weights)):
            lvl = j // 8
            ref[row] += w * g[i, lvl * 2 : lvl * 2 + 2].numpy()
    np.testing.assert_allclose(table.grad.numpy(), ref, atol=1e-5)


def test_fast_and_torch_agree_on_the_default_grid() -> None:
    gen = torch.Generator().manual_seed(2)
    spec = GridSpec()
    table = (torch.rand(spec.n_entries, 2, generator=gen) - 0.5).requires_grad_(True)
    x = torch.rand(3000, 3, generator=gen)
    a = hashgrid.encode(spec, table, x)
    b = hashgrid.encode_fast(spec, table, x)
    assert float((a - b).detach().abs().max()) < 1e-6
    g = torch.randn(a.shape, generator=gen)
    ga = torch.autograd.grad((a * g).sum(), table)[0]
    gb = torch.autograd.grad((b * g).sum(), table)[0]
    assert float((ga - gb).abs().max()) < 1e-5


def test_odd_feature_count_uses_the_plain_scatter() -> None:
    spec = GridSpec(levels=3, features=3, log2_table=9, base_resolution=4, finest_resolution=16)
    table = torch.randn(spec.n_entries, 3, requires_grad=True)
    x = torch.rand(50, 3, generator=torch.Generator().manual_seed(3))
    a = hashgrid.encode(spec, table, x)
    b = hashgrid.encode_fast(spec, table, x)
    assert float((a - b).detach().abs().max()) < 1e-5
    ga = torch.autograd.grad(a.sum(), table)[0]
    gb = torch.autograd.grad(b.sum(), table)[0]
    assert float((ga - gb).abs().max()) < 1e-5


def test_normalise_and_padded_box() -> None:
    pos = np.array([[0, 0, 0], [2, 1, 0.5]], np.float32)
    box = hashgrid.padded_aabb(pos, pad=0.0, cube=True)
    np.testing.assert_allclose(box, [[0, -0.5, -0.75], [2, 1.5, 1.25]])  # a cube
    flat = hashgrid.padded_aabb(pos, pad=0.1)
    np.testing.assert_allclose(flat[1] - flat[0], np.array([2, 1, 0.5]) * 1.2, rtol=1e-6)
    np.testing.assert_allclose(flat.mean(0), [1, 0.5, 0.25], atol=1e-6)
    x = hashgrid.normalise(torch.tensor([[1, 0.5, 0.25], [-5, 9, 1]]), torch.from_numpy(box))
    np.testing.assert_allclose(x.numpy(), [[0.5, 0.5, 0.5], [0, 1, 0.875]])
    with pytest.raises(ValueError):
        hashgrid.check_aabb([[0, 0, 0], [1, 0, 1]])


def test_init_table_is_seeded() -> None:
    a = hashgrid.init_table(SMALL, torch.Generator().manual_seed(5))
    b = hashgrid.init_table(SMALL, torch.Generator().manual_seed(5))
    assert torch.equal(a, b) and float(a.abs().max()) <= hashgrid.INIT_RANGE
    assert not hashgrid.init_table(SMALL, torch.Generator(), zero=True).any()
