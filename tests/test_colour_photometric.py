"""Photometric fine-tune of a key frame through the torch rasterizer: it must raise the image
PSNR of the views it trains on, and stay deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from vegasim.camera import Camera
from vegasim.codec.colour import ColourSpec, padded_aabb, train_key
from vegasim.codec.colour_photometric import finetune_key
from vegasim.codec.hashgrid import GridSpec
from vegasim.codec.mlp import MLPSpec
from vegasim.gaussians import Gaussians
from vegasim.testing.colour import textured_sphere

GRID = dict(levels=8, base_resolution=4, finest_resolution=128)
SPEC = ColourSpec(
    GridSpec(log2_table=14, **GRID),
    GridSpec(log2_table=8, **GRID),
    MLPSpec(n_embedding=16, hidden=32),
)
GAIN_DB = 3.0  # measured 23.2 -> 29.5 dB in 20 steps from a 40-step key


@pytest.fixture(scope="module")
def scene():
    n = 3000
    pos, sh = textured_sphere(n, seed=0)
    quats = np.tile(np.array([1.0, 0, 0, 0], np.float32), (n, 1))
    g = Gaussians(pos, quats, np.full((n, 3), 0.06), np.full(n, 0.8), sh, np.zeros(n, np.int32))
    cams = [
        Camera.look_at([3 * np.sin(a), 0.5, 3 * np.cos(a)], [0, 0, 0], width=64, height=48)
        for a in (0.0, 2.1, 4.2)
    ]
    key = train_key(SPEC, pos, sh, aabb=padded_aabb(pos), iters=40, lr=2e-2, batch=2048, seed=0)
    return g, cams, key


def test_finetune_raises_image_psnr(scene) -> None:
    g, cams, key = scene
    tuned, st = finetune_key(SPEC, key, g, cams, iters=20, lr=5e-3, seed=0, threads=1)
    assert st.iters == 20 and st.psnr_after_db > st.psnr_before_db + GAIN_DB
    assert tuned.big_table.dtype == np.float16 and tuned.big_table.shape == key.big_table.shape
    assert tuned.act_range.shape == key.act_range.shape
    again, _ = finetune_key(SPEC, key, g, cams, iters=20, lr=5e-3, seed=0, threads=1)
    assert again.big_table.tobytes() == tuned.big_table.tobytes()


def test_finetune_needs_cameras(scene) -> None:
    g, _, key = scene
    with pytest.raises(ValueError):
        finetune_key(SPEC, key, g, [], iters=1, lr=1e-3, seed=0)
