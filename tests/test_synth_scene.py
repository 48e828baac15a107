"""SynthScene: determinism, stable identity, shared read-only arrays, conservative bounds."""

import numpy as np
import pytest

from vegasim.camera import quat_to_rotmat
from vegasim.scene.synth import build_preset


@pytest.fixture(scope="module")
def quick():
    return build_preset("quickstart", scale=0.1)


def _arrays(g):
    return (g.means, g.quats, g.scales, g.opacities, g.sh, g.object_ids)


def test_same_seed_same_bytes_different_seed_differs(quick):
    again = build_preset("quickstart", scale=0.1)
    for a, b in zip(_arrays(quick.frame(17)), _arrays(again.frame(17))):
        assert a.tobytes() == b.tobytes()
    other = build_preset("quickstart", scale=0.1, seed=1)
    assert not np.array_equal(quick.frame(17).means, other.frame(17).means)
    assert quick.content_hash() == again.content_hash() != other.content_hash()
    assert build_preset("quickstart", scale=0.2).content_hash() != quick.content_hash()


def test_identity_is_stable_over_frames(quick):
    f0, f1 = quick.frame(0), quick.frame(60)
    assert f0.n == f1.n == quick.n_gaussians
    np.testing.assert_array_equal(f0.object_ids, f1.object_ids)
    assert (np.diff(f0.object_ids) >= 0).all()  # ordered by object id
    counts = np.bincount(f0.object_ids)
    assert counts.tolist() == [o.n_gaussians for o in quick.objects]
    for o in quick.objects:
        sl = f0.object_ids == o.id
        moved = np.abs(f1.means[sl] - f0.means[sl]).max()
        if o.role == "dynamic":
            assert moved > 1e-3, o.name
        else:
            assert moved == 0.0, o.name
    # The same Gaussian keeps its shape: scales (but the flame's) and opacities stay put.
    static = ~np.isin(f0.object_ids, [o.id for o in quick.objects if o.name == "flame"])
    np.testing.assert_array_equal(f0.scales[static], f1.scales[static])


def test_rigid_bodies_move_rigidly(quick):
    ball = next(o.id for o in quick.objects if o.name == "ball")
    sl = quick.frame(0).object_ids == ball
    a, b = quick.frame(0).means[sl], quick.frame(29).means[sl]
    da = np.linalg.norm(a[:, None] - a[None, :50], axis=2)
    db = np.linalg.norm(b[:, None] - b[None, :50], axis=2)
    np.testing.assert_allclose(da, db, atol=2e-5)  # pairwise distances are preserved
    # ... and rotations follow: the Gaussians' frames turn with the body.
    qa, qb = quick.frame(0).quats[sl][:20], quick.frame(29).quats[sl][:20]
    rel = [quat_to_rotmat(y) @ quat_to_rotmat(x).T for x, y in zip(qa, qb)]
    np.testing.assert_allclose(rel, np.repeat(rel[:1], 20, 0), atol=1e-5)


def test_frames_are_valid_records_sharing_constant_arrays(quick):
    g0, g1 = quick.frame(0), quick.frame(1)
    assert g0.sh.shape[1:] == (16, 3) and g0.sh_degree == 3
    assert g0.opacities is g1.opacities  # never copied per frame
    assert not g0.means.flags.writeable
    with pytest.raises(IndexError):
        quick.frame(quick.n_frames)


def test_bounds_hold_every_frame(quick):
    lo, hi = quick.bounds()
    for i in range(0, quick.n_frames, 11):
        m = quick.frame(i).means
        assert (m >= lo - 1e-5).all() and (m <= hi + 1e-5).all()
    lo[0] = 99.0  # a copy: the scene's bounds are not changed behind its back
    assert quick.bounds()[0][0] != 99.0


def test_floor_gaussians_lie_flat():
    scene = build_preset("kitchen", scale=0.02)
    g = scene.frame(0)
    floor = next(o.id for o in scene.objects if o.name == "floor")
    sl = g.object_ids == floor
    rot = np.stack([quat_to_rotmat(q) for q in g.quats[sl]])
    axis = rot[np.arange(len(rot)), :, np.argmin(g.scales[sl], axis=1)]
    assert (np.abs(axis[:, 1]) > 0.999).all()  # the smallest axis is the floor's normal
    np.testing.assert_allclose(g.means[sl, 1], 0.0, atol=1e-6)


def test_the_last_frame_is_reused_not_rebuilt(quick):
    a = quick.frame(5)
    assert quick.frame(5) is a
    b = quick.frame(6)
    assert b is not a and quick.frame(5) is not a  # only one frame is kept
    np.testing.assert_array_equal(quick.frame(5).means, a.means)
