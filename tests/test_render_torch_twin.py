"""The torch twin against the oracle, and its gradients against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_render_fast import assert_matches

from vegasim.camera import Camera
from vegasim.render.oracle import render_oracle
from vegasim.render.torch_twin import rasterize_torch, render_torch, render_torch_output
from vegasim.testing.scenes import edge_case_scene, surface_scene


def _cam(w: int, h: int) -> Camera:
    return Camera.look_at((0.3, 0.1, -1.0), (0.0, 0.0, 3.0), width=w, height=h, fov_x_deg=70)


def _tensors(g, dtype=torch.float32, grad=False):
    def t(a):
        return torch.tensor(np.array(a), dtype=dtype, requires_grad=grad)

    return t(g.means), t(g.quats), t(g.scales), t(g.opacities), t(g.sh)


@pytest.mark.parametrize("pairs", ["numba", "torch"])
@pytest.mark.parametrize("w,h,seed,deg", [(75, 53, 0, 3), (33, 17, 2, 1), (64, 40, 3, 0)])
def test_twin_matches_oracle(pairs, w, h, seed, deg):
    cam = _cam(w, h)
    g = edge_case_scene(600, cam, seed=seed, sh_degree=deg)
    bg = (0.1, 0.3, 0.9)
    ref = render_oracle(g, cam, background=bg, depth=True, alpha=True, object_map=True)
    out = rasterize_torch(*_tensors(g), cam, bg, object_ids=g.object_ids, aux=True, pairs=pairs)
    assert out["image"].shape == (h, w, 3) and out["image"].dtype == torch.float32
    assert_matches(out["image"].detach().numpy(), ref.image)
    np.testing.assert_allclose(out["alpha"].detach().numpy(), ref.alpha, atol=1e-4)
    np.testing.assert_allclose(
        out["depth"].detach().numpy(), ref.depth, atol=1e-4 * float(np.abs(ref.depth).max() + 1)
    )
    assert (out["object_map"].numpy() != ref.object_map).mean() <= 1e-3
    assert out["stats"]["n_drawn"] == ref.stats["n_drawn"]
    assert out["stats"]["tile_pairs"] == ref.stats["tile_pairs"]


@pytest.mark.parametrize("pairs", ["numba", "torch"])
def test_twin_colours_and_order(pairs):
    cam = _cam(50, 37)
    g = edge_case_scene(500, cam, seed=9)
    rng = np.random.default_rng(9)
    colors = rng.uniform(-0.2, 1.2, (g.n, 3)).astype(np.float32)
    order = rng.permutation(g.n)[:400]
    ref = render_oracle(g, cam, colors=colors, order=order)
    means, quats, scales, opac, _ = _tensors(g)
    img = rasterize_torch(
        means, quats, scales, opac, torch.from_numpy(colors), cam, order=order, pairs=pairs
    )
    assert_matches(img["image"].numpy(), ref.image)


def test_render_torch_output_record():
    cam = _cam(40, 24)
    g = surface_scene(2000, cam, seed=2)
    out = render_torch_output(g, cam, depth=True, alpha=True, object_map=True)
    ref = render_oracle(g, cam, depth=True, alpha=True, object_map=True)
    assert out.image.dtype == np.float32 and out.object_map.dtype == np.int32
    assert_matches(out.image, ref.image)
    assert (out.object_map == ref.object_map).mean() > 0.999


def _tiny_scene():
    """Six well-separated-in-depth, mid-opacity Gaussians on a 24x20 image (no clamp, no
    threshold near any pixel): the setting where finite differences are meaningful."""
    rng = np.random.default_rng(4)
    cam = Camera.look_at((0, 0, -3.0), (0, 0, 0), width=24, height=20, fov_x_deg=50)
    n = 6
    means = np.concatenate([rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-0.6, 0.6, (n, 1))], 1)
    quats = rng.normal(size=(n, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    scales = rng.uniform(0.12, 0.3, (n, 3))
    opac = rng.uniform(0.3, 0.8, n)
    sh = rng.normal(0, 0.4, (n, 4, 3))
    f64 = torch.float64
    params = [
        torch.tensor(x, dtype=f64, requires_grad=True) for x in (means, quats, scales, opac, sh)
    ]
    weights = torch.tensor(rng.normal(size=(20, 24, 3)), dtype=f64)
    return cam, params, weights


@pytest.mark.parametrize("pairs", ["numba", "torch"])
def test_gradients_match_finite_differences(pairs):
    cam, params, weights = _tiny_scene()

    def loss(*p):
        img = rasterize_torch(*p, cam, (0.2, 0.1, 0.4), pairs=pairs)["image"]
        return (img * weights).sum()

    assert torch.autograd.gradcheck(loss, params, eps=1e-6, atol=1e-6, rtol=1e-4)


def test_gradients_of_colours_and_both_listers_agree():
    cam, (means, quats, scales, opac, sh), weights = _tiny_scene()
    colors = torch.rand(means.shape[0], 3, dtype=torch.float64, requires_grad=True)

    def loss(c):
        return (render_torch(means, quats, scales, opac, c, cam) * weights).sum()

    assert torch.autograd.gradcheck(loss, (colors,), eps=1e-6, atol=1e-6, rtol=1e-4)
    grads = []
    for pairs in ("numba", "torch"):
        p = [x.detach().clone().requires_grad_(True) for x in (means, quats, scales, opac, sh)]
        (rasterize_torch(*p, cam, pairs=pairs)["image"] * weights).sum().backward()
        grads.append([x.grad for x in p])
    for ga, gb in zip(*grads):
        torch.testing.assert_close(ga, gb, rtol=1e-9, atol=1e-12)


def test_bad_arguments():
    cam, (means, quats, scales, opac, sh), _ = _tiny_scene()
    with pytest.raises(ValueError, match="order"):
        render_torch(means, quats, scales, opac, sh, cam, order=[0, 99])
    with pytest.raises(ValueError, match="colors_or_sh"):
        render_torch(means, quats, scales, opac, sh[:, :3], cam)
    with pytest.raises(ValueError, match="quats"):
        render_torch(means, quats[:, :3], scales, opac, sh, cam)
    with pytest.raises(ValueError, match="pairs"):
        rasterize_torch(means, quats, scales, opac, sh, cam, pairs="cuda")
