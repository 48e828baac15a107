"""``vegasim.render.render``: dispatch, validation and the output record."""

from __future__ import annotations

import numpy as np
import pytest
from test_render_fast import assert_matches

from vegasim.camera import Camera
from vegasim.render import RenderOutput, render
from vegasim.testing.scenes import edge_case_scene


def _cam(w=40, h=30) -> Camera:
    return Camera.look_at((0.3, 0.1, -1.0), (0.0, 0.0, 3.0), width=w, height=h, fov_x_deg=70)


def test_backends_agree_and_fill_the_record():
    cam = _cam()
    g = edge_case_scene(300, cam, seed=5)
    outs = {
        b: render(g, cam, backend=b, depth=True, alpha=True, object_map=True)
        for b in ("fast", "torch", "oracle")
    }
    for _name, o in outs.items():
        assert isinstance(o, RenderOutput)
        assert o.image.dtype == np.float32 and o.image.shape == (30, 40, 3)
        assert o.depth.dtype == np.float32 and o.alpha.shape == (30, 40)
        assert o.object_map.dtype == np.int32
        assert {"n_drawn", "tile_pairs", "blends", "timings_ms"} <= set(o.stats)
        assert o.stats["blends"] == outs["oracle"].stats["blends"]
        assert_matches(o.image, outs["oracle"].image)
    plain = render(g, cam)
    assert plain.depth is None and plain.alpha is None and plain.object_map is None


def test_bad_arguments():
    cam = _cam()
    g = edge_case_scene(20, cam, seed=1)
    with pytest.raises(ValueError, match="backend"):
        render(g, cam, backend="cuda")
    with pytest.raises(ValueError, match="colors"):
        render(g, cam, colors=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="colors"):
        render(g, cam, colors=np.full((g.n, 3), np.nan))
    with pytest.raises(ValueError, match="order"):
        render(g, cam, order=np.array([0, g.n]))
    with pytest.raises(ValueError, match="order"):
        render(g, cam, order=np.array([0.5]))
    with pytest.raises(ValueError, match="background"):
        render(g, cam, background=(0, 0, np.inf))
