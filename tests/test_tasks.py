"""Tasks: culling against hand-placed boxes (and never culling a box that holds a visible
point), proximity and Eq. 8, depth sort, the blending merge, the tile-pair estimate (by hand
and against the renderer's real count), SH colours and cost features."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim.camera import Camera
from vegasim.codec.stream import unit_dirs
from vegasim.gaussians import Gaussians, rgb_to_sh_dc
from vegasim.soc.latency import n_log2_n
from vegasim.tasks.colour import sh_colours
from vegasim.tasks.cull import cull_features, visible_boxes
from vegasim.tasks.priority import DELTA, box_distance, priority, proximity
from vegasim.tasks.raster import estimate_tile_pairs, merge_order, raster_features, screen_fraction
from vegasim.tasks.reconstruct import changed_objects, reconstruct_features
from vegasim.tasks.sort import depth_sort, sort_features

CAM = Camera.look_at((0, 0, 0), (0, 0, 1), width=100, height=100, fov_x_deg=90)  # x/z, y/z in ±1


def box(c, h=0.5):
    c = np.asarray(c, float)
    return np.stack([c - h, c + h])


def test_culling_hand_placed_boxes():
    boxes = np.stack(
        [
            box((0, 0, 5)),  # straight ahead
            box((0, 0, -5)),  # behind
            box((20, 0, 5)),  # far right: x/z = 4
            box((-5, 0, 5)),  # straddles the left plane (x/z from -1.1 to -0.9)
            box((0, 0, 200)),  # past the far plane (100)
            box((0, 0, 0), 2.0),  # holds the camera
            box((0, 8, 5)),  # below the bottom plane (y/z = 1.5..1.7)
            box((0, 0, 0.005), 0.001),  # in front of the near plane (0.01)
        ]
    )
    vis = visible_boxes(boxes, CAM.frustum_planes())
    assert vis.tolist() == [True, False, False, True, False, True, False, False]


@settings(max_examples=150, deadline=None)
@given(
    st.tuples(*[st.floats(-6, 6)] * 3),
    st.tuples(*[st.floats(0.05, 2)] * 3),
    st.floats(-3.1, 3.1),
    st.floats(-1.0, 1.0),
)
def test_culling_never_drops_a_box_with_a_visible_point(centre, half, yaw, pitch):
    fwd = (math.sin(yaw) * math.cos(pitch), math.sin(pitch), math.cos(yaw) * math.cos(pitch))
    cam = Camera.look_at(
        (0.3, -0.2, 0.1), np.add((0.3, -0.2, 0.1), fwd), width=64, height=48, fov_x_deg=70
    )
    c, h = np.asarray(centre), np.asarray(half)
    b = np.stack([c - h, c + h])[None]
    g = np.linspace(0, 1, 7)
    pts = c - h + np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) * 2 * h
    planes = cam.frustum_planes()
    inside = ((pts @ planes[:, :3].T + planes[:, 3]) >= 0).all(axis=1).any()
    if inside:
        assert visible_boxes(b, planes)[0]


def test_box_distance_proximity_and_priority():
    boxes = np.stack([box((0, 0, 0), 1), box((3, 0, 0), 1), box((0, 4, 3), 1)])
    d = box_distance(boxes, np.zeros(3))
    assert d.tolist() == pytest.approx([0.0, 2.0, math.hypot(3, 2)])
    assert proximity(np.array([1.0, 3.0, 5.0])).tolist() == [1.0, 0.5, 0.0]
    assert proximity(np.array([2.0, 2.0])).tolist() == [1.0, 1.0]
    assert proximity(np.zeros(0)).shape == (0,)
    assert priority([0.5, 0.0], [1.0, 0.25], [0, 10]).tolist() == pytest.approx(
        [1.5, 0.25 + 10 * DELTA]
    )
    assert DELTA == 0.05


def test_depth_sort_orders_front_to_back():
    means = np.array([[0, 0, 3.0], [1, 0, 1.0], [0, 2, 2.0], [0, 0, 1.0]])
    order, keys = depth_sort(means, CAM)
    assert order.tolist() == [1, 3, 2, 0]  # stable on the tie at depth 1
    assert keys.tolist() == [1.0, 1.0, 2.0, 3.0] and keys.dtype == np.float32


def test_merge_order_merges_sorted_runs_by_their_keys():
    # Object A (offset 0): local order [2, 0, 1] with keys 1, 4, 6; object B (offset 3): [1, 0] at 2, 5.
    order = merge_order(
        [0, 3],
        [np.array([2, 0, 1]), np.array([1, 0])],
        [np.array([1, 4, 6], np.float32), np.array([2, 5], np.float32)],
    )
    assert order.tolist() == [2, 4, 0, 3, 1]
    assert merge_order([], [], []).size == 0


def test_tile_pair_estimate_by_hand():
    b = box((0, 0, 5), 0.1)[None]  # small, on screen, 5 m away; fx = 50 px
    est = estimate_tile_pairs(np.array([1000]), np.array([0.01]), b, CAM)
    sigma = 50 * 0.01 / 5
    r = 3 * math.sqrt(sigma**2 + 0.3)
    assert est[0] == pytest.approx(1000 * ((2 * r + 15) / 16) ** 2)
    # Half the box off the right edge of the image: half the pairs.
    half = box((5, 0, 5), 0.1)[None]
    assert screen_fraction(half, CAM)[0] == pytest.approx(0.5, abs=0.02)
    # The camera inside a box: the frustum's share of the sphere.
    inside = screen_fraction(box((0, 0, 0), 3)[None], CAM)[0]
    assert inside == pytest.approx(4 * math.asin(math.sin(math.pi / 4) ** 2) / (4 * math.pi))


def test_tile_pair_estimate_is_near_the_renderers_count():
    from vegasim.render import render

    rng = np.random.default_rng(0)
    n = 3000
    means = rng.uniform(-0.5, 0.5, (n, 3)) + [0, 0, 4]
    scales = np.full((n, 3), 0.02)
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    g = Gaussians(means, q, scales, np.full(n, 0.5), np.zeros((n, 1, 3)), np.zeros(n, np.int32))
    cam = Camera.look_at((0, 0, 0), (0, 0, 1), width=256, height=256, fov_x_deg=60)
    real = render(g, cam).stats["tile_pairs"]
    est = estimate_tile_pairs(
        np.array([n]), np.array([0.02]), np.stack([means.min(0), means.max(0)])[None], cam
    )[0]
    assert 0.7 < est / real < 1.4


def test_view_dirs_and_sh_colours():
    means = np.array([[0, 0, 2.0], [3, 0, 4.0]])
    d = unit_dirs(means, CAM.position)
    np.testing.assert_allclose(d, [[0, 0, 1], [0.6, 0, 0.8]], atol=1e-7)
    sh = np.zeros((2, 1, 3), np.float32)
    sh[:, 0] = rgb_to_sh_dc(np.array([[0.2, 0.4, 0.6], [1.0, 0.0, 0.5]]))
    np.testing.assert_allclose(
        sh_colours(sh, means, CAM), [[0.2, 0.4, 0.6], [1.0, 0.0, 0.5]], atol=1e-6
    )


def test_view_dirs_are_unit_to_float32_rounding_and_zero_at_the_camera():
    rng = np.random.default_rng(1)
    means = (rng.standard_normal((20000, 3)) * rng.uniform(1e-3, 300, (20000, 1))).astype(
        np.float32
    )
    means[7] = CAM.position
    d = unit_dirs(means, CAM.position)
    assert d.dtype == np.float32
    # Against the same differences normalised in float64: a float32 rounding or two.
    diff = means - np.asarray(CAM.position, np.float32)
    n = np.linalg.norm(diff.astype(np.float64), axis=1)[:, None]
    ref = np.divide(diff, n, out=np.zeros_like(n * diff), where=n > 0)
    np.testing.assert_allclose(d, ref, rtol=0, atol=3e-7)
    assert not d[7].any()


def test_cost_features():
    assert cull_features(7) == {"objects": 7.0}
    assert sort_features(1024) == {"gaussians": 1024.0, "gaussians_log2": n_log2_n(1024)}
    assert reconstruct_features(10) == {"gaussians": 10.0, "objects": 1.0}
    assert raster_features(5, 6.5, 7, 8) == {
        "gaussians": 5.0,
        "tile_pairs": 6.5,
        "pixels": 7.0,
        "objects": 8.0,
    }
    assert changed_objects(True, np.array([False, True])).tolist() == [True, True]
    assert changed_objects(False, np.array([False, True])).tolist() == [False, True]


def test_host_measurements_fit_into_a_loadable_profile(tmp_path, monkeypatch):
    import tomllib

    from vegasim.errors import UserError
    from vegasim.soc.calibrate import fit_models, profile_toml
    from vegasim.soc.profile import host_profile_path, load_profile, parse_profile
    from vegasim.tasks.host import measure_host

    monkeypatch.setenv("VEGASIM_CACHE", str(tmp_path))
    with pytest.raises(UserError, match="run `vegasim calibrate --host`"):
        load_profile("host")
    rows = measure_host(sizes=(500, 1000, 2000), repeats=1, raster_sizes=(300, 1000, 3000))
    fits = fit_models(rows, where="host")
    assert {t for t, _ in fits} == {
        "hash",
        "mlp",
        "sort",
        "raster",
        "reconstruct",
        "cull",
        "gov_switch",
    }
    assert {p for t, p in fits if t == "mlp"} == {"cpu", "gpu", "npu"}
    text = profile_toml("host", load_profile("galaxy-s24"), fits, "host kernels")
    parse_profile(tomllib.loads(text), "host")
    host_profile_path().write_text(text)
    prof = load_profile("host")
    assert prof.name == "host" and prof.model("hash", "gpu").predict_ms(gaussians=1000) > 0


def test_embedding_cache_matches_the_codec_decoder():
    from vegasim.codec.colour import ColourSpec, ResidualColour
    from vegasim.codec.decode import ColourDecoder
    from vegasim.scenario_tables import EncoderConfig
    from vegasim.tasks.colour import EmbeddingCache, decode_colours
    from vegasim.tasks.host import _random_key_colour

    rng = np.random.default_rng(1)
    spec = ColourSpec.from_config(
        EncoderConfig(
            levels=8, finest_resolution=256, big_log2_table=12, tiny_log2_table=8, mlp_hidden=16
        )
    )
    dec = ColourDecoder(spec, _random_key_colour(spec, rng))
    tiny = ResidualColour(
        (rng.standard_normal((spec.tiny.n_entries, spec.tiny.features)) * 0.05).astype(np.float16)
    )
    pos = rng.uniform(-1, 1, (500, 3)).astype(np.float32)
    cache = EmbeddingCache(dec)
    np.testing.assert_allclose(cache.embed(3, pos, tiny), dec.embed(pos, tiny), atol=1e-6)
    np.testing.assert_array_equal(cache.embed(3, pos, None), dec.embed(pos, None))
    assert 3 in cache.big
    # A frame's sum is kept while its tiny table is the one given; another frame's is its own.
    kept = cache.embed(3, pos, tiny)
    assert cache.embed(3, pos, tiny) is kept
    other = ResidualColour((tiny.tiny_table * 2).astype(np.float16))
    np.testing.assert_allclose(cache.embed(3, pos, other), dec.embed(pos, other), atol=1e-6)
    assert not np.allclose(cache.embed(3, pos, other), kept, atol=1e-6)
    means = pos + 0.1
    np.testing.assert_allclose(
        dec.mlp(cache.embed(3, pos, tiny), unit_dirs(means, CAM.position)),
        decode_colours(dec, pos, tiny, means, CAM),
        atol=1e-5,
    )


@pytest.mark.parametrize("n", [0, 1, 2, 7, 8000, 70000])
def test_stable_argsort_is_numpys_stable_argsort(n):
    """The depth sort's argsort is ``np.argsort(kind="stable")`` to the element: ties in index
    order, -0.0 equal to +0.0, infinities at the ends and every NaN (any sign or payload)
    last, in index order."""
    from vegasim.tasks.sort import stable_argsort

    rng = np.random.default_rng(n)
    keys = rng.normal(3.0, 2.0, n).astype(np.float32)
    if n > 2:
        keys[rng.integers(0, n, n // 3)] = keys[0]  # many ties
        special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan], np.float32)
        keys[rng.integers(0, n, max(1, n // 10))] = rng.choice(special, max(1, n // 10))
        odd_nan = np.array([0x7FC00123, 0xFFC00001], np.uint32).view(np.float32)
        keys[: len(odd_nan)] = odd_nan[: min(n, 2)]
    got = stable_argsort(keys)
    assert got.dtype == np.int32
    np.testing.assert_array_equal(got, np.argsort(keys, kind="stable"))


def test_row_norms_are_numpys_norm_to_the_bit_and_exact_to_rounding():
    from vegasim.gaussians import row_norms

    rng = np.random.default_rng(2)
    # A few rows (one reduction) and many (whole columns): both paths.
    for dtype, d, n in itertools.product((np.float32, np.float64), (3, 4), (7, 50_000)):
        a = (rng.standard_normal((n, d)) * rng.uniform(1e-4, 1e3, (n, 1))).astype(dtype)
        a[3] = 0.0
        got = row_norms(a)
        assert got.dtype == dtype and got.shape == (n,)
        # What the callers relied on before (decoded quaternions, view directions, box
        # distances): the same bits, so no image or event time moved when they switched.
        assert np.array_equal(got, np.linalg.norm(a, axis=1))
        exact = np.sqrt(np.sum(a.astype(np.float64) ** 2, axis=1))
        np.testing.assert_allclose(got, exact, rtol=4 * np.finfo(dtype).eps, atol=0)


def test_gaussians_refuse_quaternions_off_unit_by_more_than_a_thousandth():
    from vegasim.gaussians import Gaussians

    def make(q):
        n = len(q)
        return Gaussians(
            np.zeros((n, 3)), np.asarray(q), np.ones((n, 3)), np.full(n, 0.5),
            np.zeros((n, 1, 3)), np.zeros(n, np.int32),
        )  # fmt: skip

    make([[1.0, 0, 0, 0], [0, 0.6, 0.8, 0], [1.0009, 0, 0, 0]])
    with pytest.raises(ValueError, match="unit quaternions"):
        make([[1.0, 0, 0, 0], [0, 0, 0, 1.0011]])
