"""Recomputing never hurts a static object, and a new GOV never costs a key frame its quality.

A residual frame's tiny hash adds to the colours of the objects the frame stores only
(``vegasim.codec.decode.tiny_applies``): for an object the encoder found static (and whose
colours did not change), a fresh decode in any frame of a GOV is exactly its reused key-frame
result, under a fixed camera, in the player's decode path and in the encoder's. Every key
frame after the first trains as long as the first (from the previous key's tables), and the
summary's ``key_quality`` says why where one still falls short.
"""

from __future__ import annotations

import numpy as np
import pytest

from vegasim.codec import container as C
from vegasim.codec.decode import ColourDecoder, tiny_applies
from vegasim.codec.encoder import build_rig, encode_scenario
from vegasim.codec.framecoder import KEY_TOLERANCE_DB, key_report
from vegasim.codec.stream import FrameDecoder, unit_dirs
from vegasim.render.common import eval_sh
from vegasim.scenario import load_scenario
from vegasim.scene import build_scene
from vegasim.testing.overrides import TINY_CODEC

# Reduced quickstart (person, ball and flame move; the flame recolours; table, plant and room
# are static): two GOVs of three frames, a codec small enough to encode in seconds.
SMALL = {
    "scene.scale": 0.05,
    "scene.frames": 6,
    "render.width": 96,
    "render.height": 54,
    **TINY_CODEC,
    "encoder.key_iters": 40,  # twice the tests' usual training: the invariant is on quality
    "encoder.residual_iters": 8,
}


def _encoded(name: str, overrides: dict):
    sc = load_scenario(name, overrides)
    res = encode_scenario(sc, progress=False)
    scene = build_scene(sc)
    return sc, scene, res, C.StreamReader(res.path)


@pytest.fixture(scope="module")
def small():
    return _encoded("quickstart", SMALL)


def _sh_colours(sh: np.ndarray, means: np.ndarray, cam) -> np.ndarray:
    """Ground truth: the uncompressed SH colours along the camera's view directions."""
    return np.clip(np.maximum(eval_sh(sh, unit_dirs(means, cam.position)) + 0.5, 0.0), 0.0, 1.0)


def _mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((np.clip(a, 0, 1) - b) ** 2))


def _player(reader):
    """The player's decode path (vegasim.playback.quality) over the stream."""
    from vegasim.playback.content import layout_from_reader
    from vegasim.playback.quality import FrameQuality

    return FrameQuality(
        reader,
        layout_from_reader(reader),
        None,
        mlp="fp32",
        reuse="colour",
        order="exact",
        background=(0.0, 0.0, 0.0),
        fresh_every=0,
        threads=1,
    )


def _spans(m) -> dict[int, slice]:
    """Each object's Gaussians in a scene frame (objects ascending, as the encoder orders them)."""
    starts = np.cumsum([0] + [o.n_gaussians for o in m.objects])
    return {o.id: slice(int(a), int(b)) for o, a, b in zip(m.objects, starts[:-1], starts[1:])}


def check_invariant(sc, scene, reader) -> int:
    """Asserts, for every static object and residual frame of every GOV, that the player's
    fresh decode is at least as close to ground truth (per Gaussian, from a fixed camera) as
    the object's reused key-frame colours, and equal to them where its colours did not
    change; returns how many (frame, object) pairs were equal."""
    m = reader.manifest
    cam = build_rig(scene, sc).quality[0]
    fq = _player(reader)
    span = _spans(m)
    equal = 0
    for ge in m.govs:
        static = [o for o in m.object_ids if o not in ge.dynamic_objects]
        gov = reader.load_gov(ge.index)
        key = {o: fq._fresh_result(ge.key_frame, o, cam).colours for o in static}  # what is reused
        key_sh = scene.frame(ge.key_frame).sh
        for f in ge.residual_frames:
            truth = scene.frame(f)
            for o in static:
                fresh = fq._fresh_result(f, o, cam).colours
                gt = _sh_colours(truth.sh[span[o]], truth.means[span[o]], cam)
                assert _mse(fresh, gt) <= _mse(key[o], gt), (ge.index, f, o)
                if np.array_equal(truth.sh[span[o]], key_sh[span[o]]):
                    # Colours unchanged since the key frame: the fresh decode *is* the key result.
                    assert not tiny_applies(gov, f, o)
                    np.testing.assert_array_equal(fresh, key[o])
                    equal += 1
    return equal


def test_recomputing_a_static_object_never_makes_it_worse(small):
    sc, scene, _, reader = small
    m = reader.manifest
    assert any(f.parts.get("tiny_hash") for f in m.frames)  # the flame recolours: tables exist
    assert all(len(g.dynamic_objects) < len(m.objects) for g in m.govs)  # and static objects
    assert check_invariant(sc, scene, reader) >= 2 * len(m.govs)


def test_the_tiny_table_applied_everywhere_would_break_it(small):
    """The control: the same tables added to a static object's embedding (the old rule) move
    its colours away from the truth, which is what the rule above prevents."""
    sc, scene, _, reader = small
    cam = build_rig(scene, sc).quality[0]
    m = reader.manifest
    span = _spans(m)
    worse = 0
    for ge in m.govs:
        gov = reader.load_gov(ge.index)
        dec = ColourDecoder(gov.spec, gov.key_colour, threads=1)
        for f in ge.residual_frames:
            res, truth = gov.residual_colour(f), scene.frame(f)
            for o in (o for o in m.object_ids if o not in ge.dynamic_objects):
                kp = gov.key_positions(o)
                d = unit_dirs(kp, cam.position)
                gt = _sh_colours(truth.sh[span[o]], truth.means[span[o]], cam)
                worse += _mse(dec.colours(kp, d, res), gt) > _mse(dec.colours(kp, d, None), gt)
    assert worse > 0


def test_encoder_quality_decodes_static_objects_with_the_key_colour(small):
    """The encoder-only quality (vegasim.codec.stream) reads the stream by the same rule."""
    _, _, _, reader = small
    ge = reader.manifest.govs[0]
    fd = FrameDecoder(reader.load_gov(ge.index))
    key = fd.embedding(ge.key_frame)
    f = ge.residual_frames[-1]
    emb = fd.embedding(f)
    stored = set(reader.manifest.frames[f].stored_objects)
    for o, s in fd.slices.items():
        if o in stored:
            assert not np.array_equal(emb[s], key[s])  # the tiny table reaches them
        else:
            np.testing.assert_array_equal(emb[s], key[s])


def test_every_key_frame_trains_as_long_as_the_first_and_reports_its_quality(small):
    sc, _, res, _ = small
    kq = res.summary["key_quality"]
    assert [k["frame"] for k in kq] == res.summary["key_frames"] == [0, 3]
    assert [k["warm"] for k in kq] == [False, True]
    assert all(k["iters"] == sc.encoder.key_iters for k in kq)  # key_warm_iters = 0: as long
    first = kq[0]
    for k in kq[1:]:
        assert k["colour_psnr_db"] >= first["colour_psnr_db"] - KEY_TOLERANCE_DB
        assert k["image_psnr_db"] == pytest.approx(
            res.summary["encoder_psnr_db"][k["frame"]], abs=1e-3
        )
        assert k["short_db"] <= KEY_TOLERANCE_DB or "reason" in k
    from vegasim.cli.encode import format_summary  # what `vegasim encode` prints

    rows = format_summary(res.summary, res.manifest, path="s").splitlines()
    assert any(r.startswith("key frames") and f"{kq[1]['image_psnr_db']:.2f}" in r for r in rows)


def test_key_report_says_why_a_key_frame_falls_short():
    q = [
        {"frame": 0, "iters": 200, "warm": False, "colour_psnr_db": 38.7},
        {"frame": 30, "iters": 50, "warm": True, "colour_psnr_db": 28.6},
        {"frame": 60, "iters": 200, "warm": True, "colour_psnr_db": 36.0},
        {"frame": 90, "iters": 200, "warm": True, "colour_psnr_db": 38.9},
        {"frame": 120, "iters": 200, "warm": True, "colour_psnr_db": 38.5},
    ]
    img = np.full(150, 40.0)
    img[[0, 30, 60, 90, 120]] = [49.9, 37.2, 45.0, 48.1, 49.6]
    r = key_report(q, img, key_iters=200)
    assert [x["short_db"] for x in r] == [0.0, 12.7, 4.9, 1.8, 0.3]
    assert "reason" not in r[0] and "reason" not in r[4]  # within 0.5 dB
    assert "50 warm steps, fewer than key_iters = 200 (encoder.key_warm_iters)" in r[1]["reason"]
    assert "10.10 dB below" in r[1]["reason"]
    assert "trained as long as the first key frame (200 steps)" in r[2]["reason"]
    assert "within 0.5 dB" in r[3]["reason"] and "38.90 against 38.70" in r[3]["reason"]
    assert key_report([], img, 200) == []


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["quickstart", "kitchen", "court"])
def test_invariant_and_key_quality_over_the_presets(preset):
    """Every preset at its full settings (minutes each): the invariant over all its static
    objects and residual frames, and every key frame within 0.5 dB of the first or explained."""
    sc, scene, res, reader = _encoded(preset, {})
    assert check_invariant(sc, scene, reader) > 0
    for k in res.summary["key_quality"]:
        assert k["short_db"] <= KEY_TOLERANCE_DB or "reason" in k
        assert (
            k["colour_psnr_db"]
            >= res.summary["key_quality"][0]["colour_psnr_db"] - KEY_TOLERANCE_DB
        )


def test_a_new_gov_costs_a_static_scene_nothing(tmp_path):
    """Nothing moves or recolours: every key frame after the first (warm-started, trained as
    long) matches the first's image PSNR within 0.5 dB, with nothing to explain, and residual
    frames store nothing and decode to the key frame exactly."""
    import json as _json

    from test_encoder import SMALL_CODEC, blobs

    from vegasim.scene.ply import write_ply

    write_ply(tmp_path / "blobs.ply", blobs())
    enc = {
        **SMALL_CODEC,
        "key_iters": 120,
        "gov": "fixed",
        "gov_length": 2,
        "dynamicity": "displacement",
    }
    (tmp_path / "static.toml").write_text(
        '[scene]\nsource = "ply-motion"\npath = "blobs.ply"\nup = [0.0, 1.0, 0.0]\nfps = 10.0\n'
        "duration_s = 0.6\n\n[render]\nwidth = 96\nheight = 64\n\n[encoder]\n"
        + "\n".join(f"{k} = {_json.dumps(v)}" for k, v in enc.items())
        + "\n"
    )
    sc, scene, res, reader = _encoded(str(tmp_path / "static.toml"), {})
    s = res.summary
    assert s["key_frames"] == [0, 2, 4]
    psnr = s["encoder_psnr_db"]
    for k in s["key_quality"][1:]:
        assert k["warm"] and k["iters"] == 120 and "reason" not in k
        assert psnr[k["frame"]] >= psnr[0] - KEY_TOLERANCE_DB, (k, psnr)
    assert all(
        f.nbytes == 0 and f.stored_objects == ()
        for f in reader.manifest.frames
        if f.kind == "residual"
    )
    assert all(psnr[f] == psnr[f - 1] for f in (1, 3, 5))


def test_which_objects_a_tiny_table_applies_to():
    """Format 2: the residual frame's stored objects; format 1 streams were encoded with the
    table added everywhere and are read that way; never at a key frame."""
    from types import SimpleNamespace

    def gov(version: int):
        return SimpleNamespace(
            key_frame=0, manifest=SimpleNamespace(version=version), stored_objects=lambda f: (3, 5)
        )

    assert [tiny_applies(gov(2), 1, o) for o in (0, 3, 5)] == [False, True, True]
    assert [tiny_applies(gov(1), 1, o) for o in (0, 3, 5)] == [True, True, True]
    assert not tiny_applies(gov(2), 0, 3) and not tiny_applies(gov(1), 0, 0)
