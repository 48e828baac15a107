"""Dynamicity: both methods find the movers of a scene with 3 static and 2 moving objects."""

from __future__ import annotations

import numpy as np
import pytest

from vegasim.camera import Camera
from vegasim.codec import dynamicity as D
from vegasim.gaussians import Gaussians, rgb_to_sh_dc


def five_objects(n_per: int = 150, seed: int = 0) -> Gaussians:
    """Five round blobs along x at z = 0 (ids 0..4), each its own colour."""
    rng = np.random.default_rng(seed)
    parts = []
    for o in range(5):
        c = np.array([-2.0 + o, 0.0, 0.0])
        means = c + rng.normal(scale=0.12, size=(n_per, 3))
        q = rng.normal(size=(n_per, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        sh = np.zeros((n_per, 4, 3), np.float32)
        sh[:, 0] = rgb_to_sh_dc(np.array([0.2 + 0.15 * o, 0.8 - 0.15 * o, 0.5]))
        sh[:, 1:] = rng.normal(scale=0.05, size=(n_per, 3, 3))
        parts.append(
            Gaussians(
                means,
                q,
                np.full((n_per, 3), 0.05),
                np.full(n_per, 0.8),
                sh,
                np.full(n_per, o, np.int32),
            )
        )
    return Gaussians.concat(parts)


def moved(g: Gaussians, offsets: dict[int, tuple[float, float, float]]) -> Gaussians:
    means = np.array(g.means)
    for o, d in offsets.items():
        means[g.object_ids == o] += np.asarray(d, np.float32)
    return g.with_(means=means)


def cameras(w: int = 80, h: int = 48) -> list[Camera]:
    eyes = [(0, 0.5, 5), (1.5, 1.0, 4.5), (-1.5, 1.0, 4.5), (0, 2.5, 4)]
    return [Camera.look_at(e, (0, 0, 0), width=w, height=h, fov_x_deg=70) for e in eyes]


def targets(g: Gaussians, cams: list[Camera]) -> list[np.ndarray]:
    from vegasim.render import render

    return [render(g, c).image for c in cams]


IDS = (0, 1, 2, 3, 4)
MOVES = {3: (0.0, 0.12, 0.0), 4: (0.06, -0.05, 0.1)}


def test_displacement_finds_movers():
    key = five_objects()
    d = D.displacement_dynamicity(key, moved(key, MOVES), IDS)
    assert d.dynamic(0.5) == (3, 4)
    np.testing.assert_allclose(d.dyn[:3], 0.0)
    # only means changed: dyn is the means' normalised displacement; object 4 moved most
    np.testing.assert_allclose(d.per_attr["means"][4], 1.0)
    np.testing.assert_allclose(d.per_attr["means"][3], 0.12 / np.linalg.norm(MOVES[4]), rtol=1e-5)
    assert d.dyn[4] == 1.0 and d.per_attr["quats"].max() == 0.0


def test_displacement_translation_beside_rotation():
    """A translating object stays dynamic when another object rotates (max over attributes)."""
    key = five_objects()
    frame = moved(key, {4: (0.2, 0.0, 0.0)})
    q = np.array(frame.quats)
    m3 = frame.object_ids == 3
    q[m3] = -q[m3][:, [1, 0, 3, 2]] * np.array([1, -1, 1, -1])  # some other rotation
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    d = D.displacement_dynamicity(key, frame.with_(quats=q), IDS)
    assert d.dynamic(0.5) == (3, 4)
    assert d.dyn[4] == 1.0 and d.dyn[3] == 1.0


def test_displacement_quaternion_sign_and_all_static():
    key = five_objects()
    flipped = key.with_(quats=-np.array(key.quats))  # the same rotations
    d = D.displacement_dynamicity(key, flipped, IDS)
    assert d.dynamic(0.5) == () and np.all(d.dyn == 0)


@pytest.mark.parametrize("per_pixel", [False, True])
def test_gradient_finds_movers(per_pixel):
    key = five_objects()
    cams = cameras()
    d = D.gradient_dynamicity(
        key, targets(moved(key, MOVES), cams), cams, IDS, iters=4, extent=4.0, per_pixel=per_pixel
    )
    assert d.method == ("gradient-pixel" if per_pixel else "gradient")
    assert d.dynamic(0.5) == (3, 4), d.dyn
    assert d.dyn[:3].max() < 0.2
    for a in D.ATTRS:  # every attribute sees the motion
        assert d.raw[a][3] > 0 and d.raw[a][4] > 0
    # both methods rank movers above the static objects
    disp = D.displacement_dynamicity(key, moved(key, MOVES), IDS)
    assert set(np.argsort(d.dyn)[-2:]) == set(np.argsort(disp.dyn)[-2:]) == {3, 4}


def test_gradient_nothing_moves_is_all_static():
    key = five_objects()
    cams = cameras()
    d = D.gradient_dynamicity(key, targets(key, cams), cams, IDS, iters=2)
    assert d.dynamic(0.0) == () and np.all(d.dyn == 0)


def test_gradient_m_is_mean_gradient_norm():
    """With one step and one view, M_means(O) is the mean over the object's Gaussians of the
    norm of dL/dmeans computed directly with the twin."""
    import torch

    from vegasim.render.torch_twin import render_torch

    key = five_objects(n_per=40)
    cams = cameras()[:1]
    tgt = targets(moved(key, MOVES), cams)
    d = D.gradient_dynamicity(key, tgt, cams, IDS, iters=1)
    means = torch.tensor(key.means, requires_grad=True)
    img = render_torch(
        means,
        torch.tensor(key.quats),
        torch.tensor(key.scales),
        torch.tensor(key.opacities),
        torch.tensor(key.sh),
        cams[0],
    ).clamp(0, 1)
    loss = D.photometric_loss(img, torch.from_numpy(tgt[0]))
    loss.backward()
    gn = means.grad.norm(dim=1).numpy()
    want = [gn[key.object_ids == o].mean() for o in IDS]
    np.testing.assert_allclose(
        d.raw["means"], want, rtol=1e-4, atol=1e-7
    )  # noise-level objects differ in rounding


def test_ssim_torch_matches_metrics():
    import torch

    from vegasim.render.metrics import ssim

    rng = np.random.default_rng(3)
    a = rng.uniform(size=(40, 52, 3)).astype(np.float32)
    b = np.clip(a + rng.normal(scale=0.1, size=a.shape), 0, 1).astype(np.float32)
    got = float(D.ssim_torch(torch.from_numpy(a).double(), torch.from_numpy(b).double()))
    assert got == pytest.approx(ssim(a, b), abs=1e-6)
    assert float(D.ssim_torch(torch.from_numpy(a), torch.from_numpy(a))) == pytest.approx(
        1.0, abs=1e-6
    )


def test_normalise_rules():
    raw = {
        "means": np.array([0.0, 1.0, 4.0]),
        "quats": np.array([2.0, 0.0, 2.0]),
        "scales": np.zeros(3),
        "opacities": np.zeros(3),
    }
    d = D.normalise("x", (7, 8, 9), raw)
    # means -> [0, .25, 1]; quats -> [1, 0, 1]; scales and opacities unused (max 0)
    np.testing.assert_allclose(d.dyn, [0.5, 0.125, 1.0])
    assert d.dynamic(0.5) == (9,)
    np.testing.assert_allclose(
        D.normalise("x", (7, 8, 9), raw, combine="max").dyn, [1.0, 0.25, 1.0]
    )
    z = D.normalise("x", (1, 2), {a: np.zeros(2) for a in D.ATTRS})
    assert np.all(z.dyn == 0) and z.dynamic(0.0) == ()


def test_spearman():
    assert D.spearman(np.array([1, 2, 3, 4]), np.array([10, 20, 30, 40])) == pytest.approx(1.0)
    assert D.spearman(np.array([1, 2, 3, 4]), np.array([4, 3, 2, 1])) == pytest.approx(-1.0)
    # with ties: scipy.stats.spearmanr([1, 2, 2, 3], [1, 3, 2, 4]) = 0.9486832980505138
    assert D.spearman(np.array([1, 2, 2, 3]), np.array([1, 3, 2, 4])) == pytest.approx(
        0.9486832980505138
    )
    assert np.isnan(D.spearman(np.ones(3), np.arange(3)))
