"""Concealing a corrupt chunk (``network.on_corrupt = "conceal"``) shows the last good frame,
and the run's quality must say what that costs: concealed frames are scored against the
frame the viewer should have seen, counted in summary.json, and the CLI warns in one line.
(Scored against the stale frame's own ground truth, one flipped byte once raised a run's
PSNR from 42.26 to 45.45 dB.)"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vegasim.codec.container import StreamReader
from vegasim.run import run_scenario
from vegasim.scenario import load_scenario
from vegasim.testing.overrides import TINY_CODEC

# quickstart at 10 frames, scale 0.1, 160x90, with a small codec so that it encodes in seconds;
# fixed GOVs of 3 frames: gov_0001 holds frames 3..5 (a key frame and two residuals).
QS = {
    "scene.frames": 10,
    "scene.scale": 0.1,
    "render.width": 160,
    "render.height": 90,
    **TINY_CODEC,
    "player.max_fps": 30.0,
    "output.fresh_every": 0,
    "output.trace": False,
}


@pytest.fixture(scope="module")
def stream(tmp_path_factory):
    """The stream, encoded into a cache of this module's own."""
    from vegasim.player import open_stream

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VEGASIM_CACHE", str(tmp_path_factory.mktemp("conceal-cache")))
        yield open_stream(load_scenario("quickstart", QS))


def _pngs(run_dir: Path, kind: str) -> list[np.ndarray]:
    return [np.asarray(Image.open(f)) for f in sorted((run_dir / "frames").glob(f"*-{kind}.png"))]


def test_concealed_frames_are_scored_against_the_frames_they_replace(stream, tmp_path, caplog):
    clean = run_scenario(
        "quickstart", overrides=QS, out=tmp_path / "clean", stream=stream, save_frames=True
    )
    assert clean.summary["frames_concealed"] == 0 and clean.summary["concealed_govs"] == []
    assert list(clean.frames.video_frame) == list(range(10))  # paced at 30 fps: every frame shown
    # A copy of the stream with one flipped bit in a residual GOV's chunk (the cache would
    # rebuild a damaged entry of its own; a stream that arrives damaged is played as it is).
    shutil.copytree(stream.path, tmp_path / "bad")
    bad = StreamReader(tmp_path / "bad")
    chunk = bad.chunk_path(1)
    blob = bytearray(chunk.read_bytes())
    blob[len(blob) // 2] ^= 0x01
    chunk.write_bytes(bytes(blob))
    caplog.set_level(logging.WARNING)
    r = run_scenario(
        "quickstart",
        overrides={**QS, "network.on_corrupt": "conceal"},
        out=tmp_path / "c",
        stream=bad,
        save_frames=True,
    )
    s = r.summary
    assert s["concealed_govs"] == [1] and s["frames_concealed"] == 3
    assert list(r.frames.video_frame) == [0, 1, 2, 2, 2, 2, 6, 7, 8, 9]  # GOV 1 shows frame 2
    # Every frame, concealed ones included, is scored against the truth of the media frame
    # it stands for (once, frames 3..5 were scored against frame 2's).
    truth, clean_truth = _pngs(tmp_path / "c", "truth"), _pngs(tmp_path / "clean", "truth")
    assert len(truth) == len(clean_truth) == 10
    for k in range(10):
        assert np.array_equal(truth[k], clean_truth[k]), k
    assert not any(np.array_equal(truth[k], clean_truth[2]) for k in (3, 4, 5))  # the scene moves
    # Showing a stale frame cannot score better than decoding the right one.
    assert (
        s["psnr_mean"] < clean.summary["psnr_mean"] and s["ssim_mean"] < clean.summary["ssim_mean"]
    )
    warned = [
        rec
        for rec in caplog.records
        if rec.levelno >= logging.WARNING and "concealed" in rec.getMessage()
    ]
    assert len(warned) == 1
    msg = warned[0].getMessage()
    assert "\n" not in msg and msg.startswith(
        "3 of 10 shown frames concealed corrupt GOV 1 (gov_0001"
    )
