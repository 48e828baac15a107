"""3DGS PLY reading and writing: layout, activations, round trips, errors, the real scene."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim.errors import UserError
from vegasim.gaussians import Gaussians
from vegasim.scene.ply import read_ply, read_ply_file, write_ply
from vegasim.scene.ply_format import read_header, read_ply_raw, write_ply_raw


def _random_gaussians(n: int, degree: int = 3, seed: int = 0) -> Gaussians:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Gaussians(
        rng.normal(size=(n, 3)),
        q,
        np.exp(rng.normal(-4, 1, (n, 3))),
        rng.uniform(0.01, 0.99, n),
        rng.normal(size=(n, (degree + 1) ** 2, 3)) * 0.2,
        rng.integers(0, 5, n).astype(np.int32),
    )


def _standard_props(n: int, k1: int = 15, seed: int = 1) -> dict[str, np.ndarray]:
    """Raw 3DGS vertex properties as the original save_ply writes them (float32)."""
    rng = np.random.default_rng(seed)
    props: dict[str, np.ndarray] = {}
    for name in ("x", "y", "z"):
        props[name] = rng.normal(size=n).astype(np.float32)
    for name in ("nx", "ny", "nz"):
        props[name] = np.zeros(n, np.float32)
    for i in range(3):
        props[f"f_dc_{i}"] = rng.normal(size=n).astype(np.float32)
    for i in range(3 * k1):
        props[f"f_rest_{i}"] = rng.normal(size=n).astype(np.float32)
    props["opacity"] = rng.normal(size=n).astype(np.float32)
    for i in range(3):
        props[f"scale_{i}"] = rng.normal(-4, 1, size=n).astype(np.float32)
    for i in range(4):
        props[f"rot_{i}"] = rng.normal(size=n).astype(np.float32)
    return props


# -- layout and activations --------------------------------------------------------------
def test_reads_the_3dgs_layout_with_activations(tmp_path):
    n = 7
    props = _standard_props(n)
    write_ply_raw(tmp_path / "a.ply", props)
    pf = read_ply_file(tmp_path / "a.ply")
    g = pf.gaussians
    assert g.n == n and g.sh_degree == 3 and not pf.has_object_ids
    np.testing.assert_array_equal(g.means[:, 1], props["y"])
    # f_rest is channel-major: coefficient j of channel c is f_rest_{c*15 + j}.
    for c in range(3):
        np.testing.assert_array_equal(g.sh[:, 0, c], props[f"f_dc_{c}"])
        for j in range(15):
            np.testing.assert_array_equal(g.sh[:, 1 + j, c], props[f"f_rest_{c * 15 + j}"])
    np.testing.assert_allclose(
        g.opacities, 1 / (1 + np.exp(-props["opacity"].astype(float))), rtol=1e-6
    )
    np.testing.assert_allclose(g.scales[:, 2], np.exp(props["scale_2"].astype(float)), rtol=1e-6)
    q = np.stack([props[f"rot_{i}"] for i in range(4)], 1).astype(float)
    np.testing.assert_allclose(g.quats, q / np.linalg.norm(q, axis=1, keepdims=True), rtol=1e-6)
    np.testing.assert_array_equal(g.object_ids, 0)


@pytest.mark.parametrize("degree,rest", [(0, 0), (1, 9), (2, 24), (3, 45)])
def test_sh_degree_from_f_rest_count(tmp_path, degree, rest):
    props = _standard_props(4, k1=rest // 3)
    write_ply_raw(tmp_path / "a.ply", props)
    assert read_ply(tmp_path / "a.ply").sh_degree == degree


def test_object_id_int_or_float_and_extra_properties(tmp_path):
    props = _standard_props(5)
    props["transform"] = np.zeros(5, np.float32)
    props["object_id"] = np.array([3, 3, 0, 7, 1], np.float32)
    write_ply_raw(tmp_path / "a.ply", props)
    pf = read_ply_file(tmp_path / "a.ply")
    assert pf.has_object_ids
    np.testing.assert_array_equal(pf.gaussians.object_ids, [3, 3, 0, 7, 1])
    assert list(pf.extra) == ["transform"]
    props["object_id"] = np.array([3, 3, 0, 7, 1], np.uint8)
    write_ply_raw(tmp_path / "b.ply", props)
    np.testing.assert_array_equal(read_ply(tmp_path / "b.ply").object_ids, [3, 3, 0, 7, 1])


def test_mixed_types_take_the_slow_gather_path(tmp_path):
    props = _standard_props(6)
    props = {"flag": np.arange(6, dtype=np.uint8), **props}  # misaligns every float column
    props["x"] = props["x"].astype(np.float64)
    write_ply_raw(tmp_path / "a.ply", props)
    g = read_ply(tmp_path / "a.ply")
    np.testing.assert_array_equal(g.means[:, 0], props["x"].astype(np.float32))
    np.testing.assert_array_equal(g.sh[:, 3, 1], props["f_rest_17"])


# -- round trips -------------------------------------------------------------------------
@pytest.mark.parametrize("degree", [0, 3])
def test_write_then_read_round_trip(tmp_path, degree):
    g = _random_gaussians(500, degree)
    write_ply(tmp_path / "a.ply", g)
    h = read_ply(tmp_path / "a.ply")
    # Stored as is: exact.
    for name in ("means", "sh", "quats", "object_ids"):
        np.testing.assert_array_equal(getattr(h, name), getattr(g, name), err_msg=name)
    # Stored as logit / log of the activated values: float32 rounding.
    np.testing.assert_allclose(h.opacities, g.opacities, rtol=3e-7, atol=0)
    np.testing.assert_allclose(h.scales, g.scales, rtol=3e-7, atol=0)


def test_write_clips_opacity_zero_and_one_to_finite_logits(tmp_path):
    g = _random_gaussians(3).with_(opacities=np.array([0.0, 1.0, 0.5], np.float32))
    write_ply(tmp_path / "a.ply", g)
    raw, _ = read_ply_raw(tmp_path / "a.ply")
    assert np.isfinite(raw["opacity"]).all()
    np.testing.assert_allclose(read_ply(tmp_path / "a.ply").opacities, [0, 1, 0.5], atol=1e-7)


def test_raw_round_trip_is_bit_exact_and_header_matches_3dgs(tmp_path):
    g = _random_gaussians(50)
    write_ply(tmp_path / "a.ply", g, extra={"weight": np.arange(50, dtype=np.float32)})
    header = read_header(tmp_path / "a.ply")
    names = [p for p, _ in header.element("vertex").properties]
    assert names[:9] == ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
    assert names[9:54] == [f"f_rest_{i}" for i in range(45)]
    assert names[54:] == ["opacity", "scale_0", "scale_1", "scale_2",
                          "rot_0", "rot_1", "rot_2", "rot_3", "object_id", "weight"]  # fmt: skip
    raw, n = read_ply_raw(tmp_path / "a.ply")
    assert n == 50 and raw["object_id"].dtype == np.int32
    write_ply_raw(tmp_path / "b.ply", raw)
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()
    # 62 float32 + int32 + float32 per Gaussian after the header.
    body = (tmp_path / "a.ply").stat().st_size - header.header_bytes
    assert body == 50 * 64 * 4


def test_empty_ply(tmp_path):
    write_ply(tmp_path / "a.ply", Gaussians.empty(1))
    g = read_ply(tmp_path / "a.ply")
    assert g.n == 0 and g.sh_degree == 1


# -- errors ------------------------------------------------------------------------------
def _err(path) -> str:
    with pytest.raises(UserError) as e:
        read_ply(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg
    return msg


def test_not_a_ply(tmp_path):
    p = tmp_path / "a.ply"
    p.write_bytes(b"hello world\n")
    assert "not a PLY" in _err(p)
    assert "not found" in _err(tmp_path / "missing.ply")


def test_ascii_and_big_endian_are_refused(tmp_path):
    for fmt in ("ascii", "binary_big_endian"):
        p = tmp_path / f"{fmt}.ply"
        p.write_bytes(
            f"ply\nformat {fmt} 1.0\nelement vertex 0\nproperty float x\nend_header\n".encode()
        )
        msg = _err(p)
        assert fmt in msg and "binary_little_endian" in msg


def test_missing_required_property_is_named(tmp_path):
    props = _standard_props(3)
    del props["scale_1"]
    write_ply_raw(tmp_path / "a.ply", props)
    assert "'scale_1'" in _err(tmp_path / "a.ply")


def test_bad_f_rest_count(tmp_path):
    props = _standard_props(3, k1=15)
    del props["f_rest_44"]
    write_ply_raw(tmp_path / "a.ply", props)
    assert "44 f_rest" in _err(tmp_path / "a.ply")


def test_non_float_required_property(tmp_path):
    props = _standard_props(3)
    props["opacity"] = np.array([1, 2, 3], np.int32)
    write_ply_raw(tmp_path / "a.ply", props)
    msg = _err(tmp_path / "a.ply")
    assert "'opacity'" in msg and "int" in msg and "float" in msg


def test_list_property(tmp_path):
    p = tmp_path / "a.ply"
    p.write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
        b"property list uchar int vertex_indices\nend_header\n" + b"\0" * 16
    )
    msg = _err(p)
    assert "'vertex_indices'" in msg and "list" in msg


def test_nan_and_inf_name_property_and_row(tmp_path):
    props = _standard_props(10)
    props["f_rest_20"][6] = np.nan
    props["y"][8] = np.inf
    write_ply_raw(tmp_path / "a.ply", props)
    msg = _err(tmp_path / "a.ply")
    assert "'f_rest_20'" in msg and "row 6" in msg and "nan" in msg


def test_zero_quaternion_names_row(tmp_path):
    props = _standard_props(10)
    for i in range(4):
        props[f"rot_{i}"][4] = 0.0
    write_ply_raw(tmp_path / "a.ply", props)
    msg = _err(tmp_path / "a.ply")
    assert "zero rotation quaternion" in msg and "row 4" in msg


def test_truncated_body_says_expected_and_found(tmp_path):
    write_ply(tmp_path / "a.ply", _random_gaussians(10))
    data = (tmp_path / "a.ply").read_bytes()
    (tmp_path / "a.ply").write_bytes(data[:-100])
    msg = _err(tmp_path / "a.ply")
    body = 10 * 63 * 4
    assert "truncated" in msg and f"expected {body} bytes" in msg and f"found {body - 100}" in msg


def test_scale_overflow_is_a_user_error(tmp_path):
    props = _standard_props(3)
    props["scale_0"][2] = 200.0
    write_ply_raw(tmp_path / "a.ply", props)
    assert "row 2" in _err(tmp_path / "a.ply")


def test_other_elements_before_vertex_are_skipped(tmp_path):
    props = _standard_props(2, k1=0)
    names = list(props)
    head = "ply\nformat binary_little_endian 1.0\nelement meta 2\nproperty int a\n"
    head += "element vertex 2\n" + "".join(f"property float {k}\n" for k in names) + "end_header\n"
    body = struct.pack("<2i", 9, 9) + np.stack([props[k] for k in names], 1).astype("<f4").tobytes()
    (tmp_path / "a.ply").write_bytes(head.encode() + body)
    np.testing.assert_array_equal(read_ply(tmp_path / "a.ply").means[:, 0], props["x"])


# -- the real scene ----------------------------------------------------------------------
def test_real_scene_loads(real_scene):
    pf = read_ply_file(real_scene / "fruit_drops_minimal.ply")
    g = pf.gaussians
    assert g.n == 4721 and g.sh_degree == 3
    assert not pf.has_object_ids and list(pf.extra) == ["transform"]
    np.testing.assert_array_equal(pf.extra["transform"], 0)
    np.testing.assert_allclose(np.linalg.norm(g.quats, axis=1), 1, atol=1e-6)
    raw, _ = read_ply_raw(real_scene / "fruit_drops_minimal.ply")
    qn = np.linalg.norm(np.stack([raw[f"rot_{i}"] for i in range(4)], 1), axis=1)
    assert 0.5 < qn.min() < 0.8 and 1.2 < qn.max() < 2.0  # stored unnormalised (README)
    # The scene is a flat card of letters at z ~ -2.1 (see docs on the rig's up vector).
    lo, hi = g.means.min(0), g.means.max(0)
    np.testing.assert_allclose(lo, [0.486, -0.012, -2.249], atol=2e-3)
    np.testing.assert_allclose(hi, [1.002, 0.250, -2.020], atol=2e-3)


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(0, 40),
    degree=st.integers(0, 3),
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(tmp_path_factory, n, degree, seed):
    path = tmp_path_factory.mktemp("rt") / "a.ply"
    g = _random_gaussians(n, degree, seed)
    write_ply(path, g)
    h = read_ply(path)
    assert h.n == n and h.sh_degree == degree
    for name in ("means", "sh", "quats", "object_ids"):
        assert getattr(h, name).tobytes() == getattr(g, name).tobytes(), name
    np.testing.assert_allclose(h.opacities, g.opacities, rtol=3e-7)
    np.testing.assert_allclose(h.scales, g.scales, rtol=3e-7)


# -- values the code cannot represent -------------------------------------------------------
@pytest.mark.parametrize(
    "prop, value, needle",
    [
        (
            "scale_1",
            40.0,
            "a log-scale outside",
        ),  # the huge but finite log-scales: heap corruption
        ("scale_2", 80.0, "a log-scale outside"),
        ("scale_0", -100.0, "a log-scale outside"),
        ("x", 1e9, "a position beyond"),
        ("f_dc_1", 1e7, "an SH coefficient beyond"),
        ("f_rest_3", -1e7, "an SH coefficient beyond"),
    ],
)
def test_absurd_values_name_property_and_row(tmp_path, prop, value, needle):
    props = _standard_props(6, k1=3)
    props[prop][4] = value
    write_ply_raw(tmp_path / "a.ply", props)
    msg = _err(tmp_path / "a.ply")
    assert (
        f"'{prop}'" in msg and "row 4" in msg and needle in msg and str(tmp_path / "a.ply") in msg
    )


def test_representable_extremes_still_read(tmp_path):
    """A scale of 0 (written as log 1e-30) and one a kilometre wide are fine."""
    props = _standard_props(3, k1=0)
    props["scale_0"][0] = np.log(1e-30)
    props["scale_1"][1] = np.log(1e3)
    write_ply_raw(tmp_path / "a.ply", props)
    g = read_ply(tmp_path / "a.ply")
    assert np.isfinite(g.scales).all() and g.scales[1, 1] == pytest.approx(1e3, rel=1e-6)


def _flip_base(tmp_path_factory) -> bytes:
    path = tmp_path_factory.mktemp("flip") / "base.ply"
    write_ply(path, _random_gaussians(4, degree=1, seed=3))
    return path.read_bytes()


def _flip_case(
    tmp_path_factory, base: bytes, flips: list[tuple[int, int]], cut: int | None
) -> None:
    data = bytearray(base)
    for pos, byte in flips:
        data[pos % len(data)] = byte
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    path = tmp_path_factory.mktemp("flipped") / "a.ply"
    path.write_bytes(bytes(data))
    try:
        pf = read_ply_file(path)
    except UserError as e:
        assert "\n" not in str(e) and str(path) in str(e)
        return
    g = pf.gaussians  # what the reader accepts is finite and within the representable ranges
    for a in (g.means, g.scales, g.opacities, g.sh, g.quats):
        assert np.isfinite(a).all()
    assert np.abs(g.means).max(initial=0) <= 1e6 and g.scales.max(initial=0) <= 1e6 + 1


_FLIPS = st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), min_size=1, max_size=6)


@settings(max_examples=50, deadline=None)
@given(flips=_FLIPS, cut=st.one_of(st.none(), st.integers(0, 10_000)))
def test_byte_flips_give_a_valid_file_or_one_line(tmp_path_factory, flips, cut):
    _flip_case(tmp_path_factory, _flip_base(tmp_path_factory), flips, cut)


@pytest.mark.slow
@settings(max_examples=2000, deadline=None)
@given(flips=_FLIPS, cut=st.one_of(st.none(), st.integers(0, 10_000)))
def test_byte_flips_give_a_valid_file_or_one_line_long(tmp_path_factory, flips, cut):
    _flip_case(tmp_path_factory, _flip_base(tmp_path_factory), flips, cut)


def test_decode_gives_the_numpy_formulas_bits(tmp_path):
    """The one-pass decode kernel computes the activations as the float64 numpy formulas
    rounded to float32, bit for bit: sigmoid exp(-logaddexp(0, -x)), exp of the log-scales,
    and quaternions normalised in float64 unless already unit to 2^-22 (logits far beyond
    the float32 sigmoid's range included)."""
    rng = np.random.default_rng(3)
    n = 20_000
    props = _standard_props(n, k1=0)
    props["opacity"] = np.concatenate(
        [rng.normal(0, 4, n // 2), rng.uniform(-200, 200, n // 2 - 4), [-3e38, 3e38, -104.0, 17.0]]
    ).astype(np.float32)
    for i in range(3):
        props[f"scale_{i}"] = rng.uniform(-80.0, 13.8, n).astype(np.float32)
    props["rot_0"][:100] = 1.0
    for i in (1, 2, 3):
        props[f"rot_{i}"][:100] = 0.0  # unit: kept as stored
    write_ply_raw(tmp_path / "a.ply", props)
    g = read_ply(tmp_path / "a.ply")
    logit = props["opacity"].astype(np.float64)
    with np.errstate(over="ignore"):
        np.testing.assert_array_equal(
            g.opacities, np.exp(-np.logaddexp(0.0, -logit)).astype(np.float32)
        )
    ls = np.stack([props[f"scale_{i}"] for i in range(3)], 1).astype(np.float64)
    np.testing.assert_array_equal(g.scales, np.exp(ls).astype(np.float32))
    q = np.stack([props[f"rot_{i}"] for i in range(4)], 1).astype(np.float64)
    qn = np.linalg.norm(q, axis=1)
    want = np.where((np.abs(qn - 1.0) <= 2.0**-22)[:, None], q, q / qn[:, None]).astype(np.float32)
    np.testing.assert_array_equal(g.quats, want)
    np.testing.assert_array_equal(g.quats[:100], np.tile(np.float32([1, 0, 0, 0]), (100, 1)))


def test_properties_in_any_order_read_alike(tmp_path):
    """The decode kernel's fast path assumes f_dc_* and f_rest_* each in a run of columns (the
    3DGS layout); a file with its properties shuffled takes the general path, to the same
    Gaussians, and its bad values are still named."""
    props = _standard_props(300)
    write_ply_raw(tmp_path / "std.ply", props)
    names = list(props)
    order = [names[i] for i in np.random.default_rng(0).permutation(len(names))]
    write_ply_raw(tmp_path / "shuf.ply", {k: props[k] for k in order})
    a, b = read_ply(tmp_path / "std.ply"), read_ply(tmp_path / "shuf.ply")
    for name in ("means", "quats", "scales", "opacities", "sh"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    bad = {k: props[k].copy() for k in order}
    bad["f_rest_20"][17] = np.inf
    write_ply_raw(tmp_path / "bad.ply", bad)
    with pytest.raises(UserError, match=r"'f_rest_20' is inf at row 17"):
        read_ply(tmp_path / "bad.ply")
