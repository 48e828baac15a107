"""Baked lighting and SH: the basis is 3DGS's, lobes point along the reflected ray."""

import numpy as np

from vegasim.gaussians import rgb_to_sh_dc
from vegasim.render.common import eval_sh
from vegasim.scene.synth import shading as S
from vegasim.scene.synth.textures import Material, solid


def test_basis_matches_the_renderer_sh_evaluation():
    dirs = S.fibonacci_dirs(50)
    coef = np.random.default_rng(0).normal(size=(50, 16, 3))
    want = eval_sh(coef, dirs)
    got = np.einsum("mk,mkc->mc", S.sh_basis(dirs), coef)
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_projection_recovers_band_limited_functions():
    c = np.random.default_rng(1).normal(size=16)
    values = S._BASIS @ c
    np.testing.assert_allclose(S._PROJ @ values, c, atol=1e-9)


def _colour(sh, d):
    return eval_sh(sh, np.repeat(d[None], len(sh), 0)) + 0.5


def test_matte_dc_is_albedo_times_shading():
    light = S.Lighting()
    n = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    albedo = np.full((3, 3), 0.5)
    sh = S.object_sh(
        albedo, n, Material(solid((0.5,) * 3), gloss=0.0), light, np.random.default_rng(0)
    )
    want = np.clip(albedo * light.shade(n)[:, None], 0, 1)
    np.testing.assert_allclose(sh[:, 0], rgb_to_sh_dc(want), atol=1e-6)
    assert np.abs(sh[:, 1:]).max() < 0.05  # only the small noise


def test_gloss_puts_a_highlight_on_the_mirror_ray():
    light = S.Lighting()
    k = np.asarray(light.key_dir) / np.linalg.norm(light.key_dir)
    n = np.array([[0.0, 1.0, 0.0]])
    refl = 2 * (n[0] @ k) * n[0] - k
    sh = S.object_sh(
        np.full((1, 3), 0.4),
        n,
        Material(solid((0.4,) * 3), gloss=0.4, shininess=6),
        light,
        np.random.default_rng(0),
    )
    # SH is evaluated along camera -> Gaussian: the viewer on the reflected ray looks along -refl.
    on = _colour(sh, -refl)
    off = _colour(sh, refl * np.array([-1, 1, -1]))  # the same elevation, opposite side
    assert (on - off).min() > 0.08


def test_emissive_ignores_light():
    sh = S.object_sh(
        np.array([[1.0, 0.5, 0.1]]),
        np.array([[0.0, -1.0, 0.0]]),
        Material(solid((1, 0.5, 0.1)), gloss=0.0, emissive=True),
        S.Lighting(),
        np.random.default_rng(0),
    )
    np.testing.assert_allclose(sh[0, 0] * S.C0 + 0.5, [1.0, 0.5, 0.1], atol=1e-6)
    assert not sh[:, 1:].any()
