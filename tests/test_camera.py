"""cameras.json read at the edge: every value finite, sizes whole and within what fits in
memory, fields of view representable; each error one line naming the file, entry and key."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim import limits
from vegasim.camera import Camera, read_cameras_json, write_cameras_json
from vegasim.errors import UserError

GOOD = {
    "id": 0,
    "img_name": "00000",
    "width": 64,
    "height": 48,
    "position": [0.0, 0.0, -3.0],
    "rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    "fx": 55.4,
    "fy": 55.4,
}


def _write(tmp_path, cams) -> str:
    p = tmp_path / "cameras.json"
    p.write_text(json.dumps(cams) if not isinstance(cams, str) else cams)
    return str(p)


def _err(path: str) -> str:
    with pytest.raises(UserError) as e:
        read_cameras_json(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(path)
    return msg


def test_round_trip(tmp_path):
    cams = [
        Camera.look_at((0, 0, -3), (0, 0, 0), width=64, height=48),
        Camera.look_at((1, 0, -3), (0, 0, 0), width=32, height=16),
    ]
    write_cameras_json(tmp_path / "c.json", cams)
    back = read_cameras_json(tmp_path / "c.json")
    assert [(c.width, c.height) for c in back] == [(64, 48), (32, 16)]
    np.testing.assert_allclose(back[1].rotation, cams[1].rotation)


@pytest.mark.parametrize(
    "key, value, needle",
    [
        (
            "width",
            100_000,
            "[1]: width: expected a whole number of pixels 1..16384, got 100000",
        ),  # the MemoryError
        ("height", 1.5, "height: expected a whole number of pixels"),
        ("width", "640", "width: expected a finite number, got '640'"),
        ("width", True, "width: expected a finite number, got True"),
        ("fx", 0, "fx: 0 px gives a 180 degree field of view"),
        ("fy", -5.0, "fy: -5 px gives a 180 degree field of view"),
        ("fx", 1e-300, "fx: 1e-300 px gives a 180 degree field of view"),
        ("fx", 1e12, "field of view over 64 px (expected 0.01..179)"),
        ("position", [0, 1e9, 0], "position: beyond ±1e+06 m"),
        ("position", [0, 0], "position: expected 3 finite numbers"),
        ("rotation", [[1, 0, 0], [0, 1, 0]], "rotation: expected 3x3 finite numbers"),
        (
            "rotation",
            [[2, 0, 0], [0, 1, 0], [0, 0, 1]],
            "bad camera (camera rotation must be a proper rotation matrix)",
        ),
    ],
)
def test_bad_values_name_entry_and_key(tmp_path, key, value, needle):
    msg = _err(_write(tmp_path, [GOOD, {**GOOD, key: value}]))
    assert needle in msg, msg


def test_nan_and_infinity_in_json_are_refused(tmp_path):
    text = json.dumps([GOOD]).replace('"fx": 55.4', '"fx": NaN')
    assert "fx: expected a finite number, got nan" in _err(_write(tmp_path, text))
    text = json.dumps([GOOD]).replace("-3.0", "Infinity")
    assert "position: expected 3 finite numbers" in _err(_write(tmp_path, text))


def test_an_image_larger_than_memory_is_refused_with_its_bytes(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "physical_memory_bytes", lambda: 4 * 10**9)
    msg = _err(_write(tmp_path, [{**GOOD, "width": 16_000, "height": 16_000}]))
    assert "image 16000x16000 needs 6.14 GB to render; this machine has 4.00 GB" in msg


def test_empty_list_folder_and_not_json_name_the_file(tmp_path):
    assert "no cameras (an empty list" in _err(_write(tmp_path, []))
    d = tmp_path / "dir"
    (d / "cameras.json").mkdir(parents=True)
    assert "is a folder" in _err(str(d / "cameras.json"))
    assert "not JSON" in _err(_write(tmp_path, "[{"))
    assert "expected a list of camera objects" in _err(_write(tmp_path, {"cameras": []}))


_JSON_VALUE = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4),
    max_leaves=12,
)


def _camera_case(tmp_path_factory, changes: dict) -> None:
    cam = dict(GOOD)
    cam.update(changes)
    path = tmp_path_factory.mktemp("cams") / "cameras.json"
    path.write_text(json.dumps([cam]))
    try:
        (c,) = read_cameras_json(path)
    except UserError as e:
        assert "\n" not in str(e) and str(path) in str(e)
        return
    assert 1 <= c.width <= limits.MAX_IMAGE_SIDE and 1 <= c.height <= limits.MAX_IMAGE_SIDE
    assert math.isfinite(c.fx) and c.fx > 0 and math.isfinite(c.fy) and c.fy > 0
    assert np.isfinite(c.position).all() and np.isfinite(c.world_to_view).all()
    assert 0 < math.degrees(c.fov_x) <= 179 and np.isfinite(c.frustum_planes()).all()


_CHANGES = st.dictionaries(
    st.sampled_from(["width", "height", "fx", "fy", "position", "rotation"]),
    _JSON_VALUE | st.floats(1e-3, 1e5),
    max_size=3,
)


@settings(max_examples=50, deadline=None)
@given(changes=_CHANGES)
def test_random_camera_values_give_a_camera_or_one_line(tmp_path_factory, changes):
    _camera_case(tmp_path_factory, changes)


@pytest.mark.slow
@settings(max_examples=2000, deadline=None)
@given(changes=_CHANGES)
def test_random_camera_values_give_a_camera_or_one_line_long(tmp_path_factory, changes):
    _camera_case(tmp_path_factory, changes)
