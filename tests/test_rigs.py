"""Training rigs: every camera looks at the centre, at the radius, spread as asked."""

import math

import numpy as np
import pytest

from vegasim.scene.rigs import dome, front_arc


def _check_looks_at(cams, centre, w, h):
    for c in cams:
        u, v, z = c.project(np.asarray(centre, float)[None])[0]
        assert z > 0
        assert u == pytest.approx(w / 2, abs=1e-6) and v == pytest.approx(h / 2, abs=1e-6)


def test_front_arc():
    centre = np.array([0.5, 1.0, -1.0])
    cams = front_arc(centre, 3.0, n=20, width=640, height=480, arc_deg=120, height_offset=0.4)
    assert len(cams) == 20 and [c.name for c in cams[:2]] == ["cam_00", "cam_01"]
    _check_looks_at(cams, centre, 640, 480)
    rel = np.array([c.position for c in cams]) - centre
    np.testing.assert_allclose(rel[:, 1], 0.4)
    np.testing.assert_allclose(np.hypot(rel[:, 0], rel[:, 2]), 3.0)
    az = np.degrees(np.arctan2(rel[:, 0], rel[:, 2]))  # 0 on the +z (front) side
    np.testing.assert_allclose(az, np.linspace(-60, 60, 20), atol=1e-9)
    # Upright: world up projects to the image's up (-y in OpenCV camera axes).
    for c in cams:
        assert (c.rotation.T @ [0, 1, 0])[1] < 0
    assert cams[0].fov_x == pytest.approx(math.radians(60))


def test_front_arc_other_up_and_facing():
    cams = front_arc((0, 0, 0), 2.0, n=5, width=100, height=100, up=(0, -1, 0), facing=(1, 0, 0))
    _check_looks_at(cams, (0, 0, 0), 100, 100)
    pos = np.array([c.position for c in cams])
    assert (pos[:, 0] > 0).all()  # on the +x side
    for c in cams:
        assert (c.rotation.T @ [0, -1, 0])[1] < 0  # y-down world: its up is image up


def test_dome():
    centre = (0.0, 1.0, 0.0)
    cams = dome(centre, 4.0, n=31, width=640, height=360, min_elev_deg=10, max_elev_deg=60)
    assert len(cams) == 31 and cams[30].name == "cam_30"
    _check_looks_at(cams, centre, 640, 360)
    rel = np.array([c.position for c in cams]) - centre
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 4.0)
    elev = np.degrees(np.arcsin(rel[:, 1] / 4.0))
    assert elev.min() >= 10 and elev.max() <= 60
    az = np.arctan2(rel[:, 0], rel[:, 2])
    quadrant = np.floor((az + math.pi) / (math.pi / 2)).astype(int)
    assert np.bincount(quadrant, minlength=4).min() >= 5  # spread all round


def test_bad_rigs():
    with pytest.raises(ValueError):
        front_arc((0, 0, 0), 1.0, n=0, width=10, height=10)
    with pytest.raises(ValueError):
        dome((0, 0, 0), 1.0, width=10, height=10, min_elev_deg=50, max_elev_deg=40)
    with pytest.raises(ValueError):
        front_arc((0, 0, 0), 1.0, width=10, height=10, facing=(0, 1, 0))
