"""The encoder end to end on a tiny PLY-motion scene: 3 static blobs, 2 moving ones."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vegasim.codec import container as C
from vegasim.codec.encoder import encode_scenario, evenly
from vegasim.errors import UserError
from vegasim.gaussians import Gaussians, rgb_to_sh_dc

MOVERS = (3, 4)
SMALL_CODEC = {
    "levels": 4,
    "features": 2,
    "base_resolution": 4,
    "finest_resolution": 32,
    "big_log2_table": 10,
    "tiny_log2_table": 6,
    "mlp_hidden": 16,
    "key_iters": 40,
    "residual_iters": 4,
    "batch": 4096,
    "dyn_iters": 2,
    "dyn_width": 64,
    "rig_width": 64,
    "rd_views": 2,
    "quality_views": 1,
    "gov_length": 4,
}


def blobs(n_per: int = 120, seed: int = 0) -> Gaussians:
    """Five round blobs along x (object ids 0..4), each its own colour; blob 0 is large."""
    rng = np.random.default_rng(seed)
    parts = []
    for o in range(5):
        c = np.array([-1.6 + 0.8 * o, 0.0, 0.0])
        means = c + rng.normal(scale=0.1, size=(n_per, 3))
        q = rng.normal(size=(n_per, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        sh = np.zeros((n_per, 16, 3), np.float32)  # degree 3, as per-frame 3DGS counts
        sh[:, 0] = rgb_to_sh_dc(np.array([0.2 + 0.15 * o, 0.8 - 0.15 * o, 0.5]))
        sh[:, 1:] = rng.normal(scale=0.03, size=(n_per, 15, 3))
        parts.append(
            Gaussians(
                means,
                q,
                np.full((n_per, 3), 0.04),
                np.full(n_per, 0.8),
                sh,
                np.full(n_per, o, np.int32),
            )
        )
    return Gaussians.concat(parts)


def write_tiny_scenario(folder: Path, encoder: dict | None = None, frames: int = 6) -> Path:
    """A PLY of five blobs plus a scenario moving blobs 3 and 4 (paths) for ``frames`` frames
    at 10 fps, with a small codec so that encoding takes seconds."""
    from vegasim.scene.ply import write_ply

    folder.mkdir(parents=True, exist_ok=True)
    write_ply(folder / "blobs.ply", blobs())
    enc = {**SMALL_CODEC, **(encoder or {})}
    enc_toml = "\n".join(f"{k} = {json.dumps(v)}" for k, v in enc.items())
    text = f"""
name = "tiny"
[scene]
source = "ply-motion"
path = "blobs.ply"
up = [0.0, 1.0, 0.0]
fps = 10.0
duration_s = {frames / 10}

[[scene.motions]]
object = 3
kind = "path"
params = {{ waypoints = [[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]], times_s = [0.0, 0.6] }}

[[scene.motions]]
object = 4
kind = "path"
params = {{ waypoints = [[0.0, 0.0, 0.0], [0.3, -0.3, 0.2]], times_s = [0.0, 0.6] }}

[render]
width = 96
height = 64

[encoder]
{enc_toml}
"""
    p = folder / "tiny.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    return write_tiny_scenario(tmp_path_factory.mktemp("tiny"))


def load(path: Path, **overrides):
    from vegasim.scenario import load_scenario

    return load_scenario(path, {f"encoder.{k}": v for k, v in overrides.items()})


@pytest.fixture(scope="module")
def vega_none(tiny, tmp_path_factory):
    """A Vega stream without quantisation, displacement dynamicity (fast), fixed GOVs of 4."""
    out = tmp_path_factory.mktemp("out") / "s.vega"
    return encode_scenario(
        load(tiny, quantize="none", dynamicity="displacement", gov="fixed"), out=out, progress=False
    )


def test_round_trip_geometry_and_manifest(tiny, vega_none):
    from vegasim.scene import build_scene

    r = C.StreamReader(vega_none.path)
    m = r.manifest
    scene = build_scene(load(tiny))
    assert m.codec == "vega" and m.colour == "hash" and m.n_frames == scene.n_frames == 6
    assert [(o.id, o.n_gaussians) for o in m.objects] == [
        (o.id, o.n_gaussians) for o in scene.objects
    ]
    assert [g.frames for g in m.govs] == [(0, 1, 2, 3), (4, 5)]
    assert m.bboxes.shape == (6, 5, 2, 3)
    for g in m.govs:
        assert g.dynamic_objects == MOVERS
        gd = r.load_gov(g.index)
        key = scene.frame(g.key_frame)
        for f in g.frames:
            truth = scene.frame(f)
            kind = m.frames[f].kind
            assert kind == ("key" if f == g.key_frame else "residual")
            if kind == "residual":
                assert m.frames[f].stored_objects == MOVERS
                # only the movers' means change (rigid translation) and no colour: nothing
                # else is stored, not even a tiny table
                assert set(m.frames[f].parts) == {"means"}
            for o in m.object_ids:
                idx = truth.object_index[o]
                means, quats, scales, opac = gd.geometry(f, o)
                src = truth if o in MOVERS else key  # static objects reuse the key frame
                np.testing.assert_array_equal(means, src.means[idx])
                np.testing.assert_array_equal(quats, src.quats[idx])
                np.testing.assert_array_equal(opac, src.opacities[idx])
                box = m.bboxes[f, m.object_ids.index(o)]
                r3 = 3 * scales.max(axis=1, keepdims=True)
                np.testing.assert_allclose(box[0], (means - r3).min(0), rtol=1e-6)
                np.testing.assert_allclose(box[1], (means + r3).max(0), rtol=1e-6)
    s = m.summary
    total = sum(g.nbytes for g in m.govs)
    assert s["compression_rate"] == pytest.approx(1 - total / 6 / (scene.n_gaussians * 236))
    assert s["key_frames"] == [0, 4] and s["gov_lengths"] == [4, 2]
    assert s["dynamic_share"] == pytest.approx(0.4)
    assert len(s["encoder_psnr_db"]) == 6 and s["encoder_psnr_mean"] > 20
    assert r.verify() == []


def test_quality_recomputed_from_stream(tiny, vega_none):
    """The summary's PSNR is what reading the stream back gives."""
    from vegasim.codec.encoder import build_rig
    from vegasim.codec.stream import evaluate_quality
    from vegasim.scene import build_scene

    sc = load(tiny, quantize="none", dynamicity="displacement", gov="fixed")
    scene = build_scene(sc)
    q = evaluate_quality(C.StreamReader(vega_none.path), scene.frame, build_rig(scene, sc).quality)
    np.testing.assert_allclose(q.psnr_db, vega_none.summary["encoder_psnr_db"], atol=1e-3)


def test_cache_hit_encodes_nothing(tiny, vega_none, monkeypatch):
    from vegasim.codec import encoder

    def boom(*a, **k):
        raise AssertionError("encoded again")

    monkeypatch.setattr(encoder, "_encode", boom)
    sc = load(tiny, quantize="none", dynamicity="displacement", gov="fixed")
    again = encode_scenario(sc, out=vega_none.path, progress=False)
    assert again.cached and again.path == vega_none.path
    cached = encode_scenario(sc, progress=False)  # the cache copy
    assert cached.cached and cached.manifest.summary["cache_key"] == vega_none.summary["cache_key"]
    other = vega_none.path.parent / "other.vega"
    copy = encode_scenario(sc, out=other, progress=False)
    assert (
        copy.cached
        and (other / "gov_0000.safetensors").read_bytes()
        == (vega_none.path / "gov_0000.safetensors").read_bytes()
    )
    with pytest.raises(UserError, match="holds a different stream"):
        encode_scenario(load(tiny, quantize="fp16"), out=vega_none.path, progress=False)


def test_deterministic_and_gradient_finds_movers(tiny, tmp_path):
    sc = load(tiny, quantize="int16", gov="rd", rd_lambda=1e-3, dynamicity="gradient")
    a = encode_scenario(sc, out=tmp_path / "a", progress=False, force=True)
    b = encode_scenario(sc, out=tmp_path / "b", progress=False, force=True)
    assert not a.cached and not b.cached
    for f in sorted(p.name for p in a.path.iterdir() if p.name != "timings.json"):
        assert (a.path / f).read_bytes() == (b.path / f).read_bytes(), f
    m = a.manifest
    rep = m.summary["dynamicity_report"][0]
    assert rep["method"] == "gradient"
    assert tuple(rep["dynamic"]) == MOVERS and tuple(rep["displacement_dynamic"]) == MOVERS
    assert m.govs[0].dynamic_objects == MOVERS
    # int16 residual geometry: within half a quantisation step of the truth
    from vegasim.scene import build_scene

    truth = build_scene(sc).frame(1)
    gd = C.StreamReader(a.path).load_gov(0)
    for o in MOVERS:
        got = gd.geometry(1, o)[0]
        want = truth.means[truth.object_index[o]]
        step = np.ptp(want, axis=0) / C.INT16_LEVELS
        assert np.all(np.abs(got - want) <= step / 2 + 1e-6)


def test_3dgs_baseline_is_lossless(tiny):
    r = encode_scenario(load(tiny), codec="3dgs", progress=False)
    m = r.manifest
    assert m.codec == "3dgs" and m.colour == "sh"
    assert [g.frames for g in m.govs] == [(0, 1, 2, 3), (4, 5)]  # chunks of gov_length
    assert all(set(f.stored_objects) == set(m.object_ids) for f in m.frames)
    n = m.n_gaussians
    for f in m.frames:  # 11 float32 non-colour + 16x3 SH per Gaussian, every frame
        assert f.nbytes == n * 59 * 4
    assert r.summary["encoder_psnr_min"] == 100.0  # the metric's cap: identical images
    # chunk headers make it a little larger than 59 float32 per Gaussian
    assert -0.05 < r.summary["compression_rate"] < 0  # 600 Gaussians: headers weigh 1.4 %


def test_interrupted_encode_leaves_no_stream(tiny, monkeypatch):
    from vegasim.cache import cache_dir
    from vegasim.codec import framecoder

    real = framecoder.GovCoder.residual
    calls = []

    def interrupted(self, i, k):
        calls.append(i)
        if i == 2:
            raise KeyboardInterrupt
        return real(self, i, k)

    monkeypatch.setattr(framecoder.GovCoder, "residual", interrupted)
    sc = load(tiny, key_iters=3, dynamicity="displacement")
    before = set(cache_dir("streams").iterdir())
    with pytest.raises(KeyboardInterrupt):
        encode_scenario(sc, progress=False)
    assert calls == [1, 2]
    assert set(cache_dir("streams").iterdir()) == before  # neither a stream nor a temp folder


def test_evenly():
    assert evenly(31, 6) == [0, 5, 10, 15, 20, 25]
    assert evenly(12, 3, offset=0.5) == [2, 6, 10]
    assert evenly(4, 8) == [0, 1, 2, 3]


class FadingBlobs:
    """The five blobs, static, with blob 2's colour fading from green towards red: a scene
    whose only change is colour (what tiny hashes are for)."""

    name, fps, n_frames = "fading", 10.0, 4

    def __init__(self) -> None:
        from vegasim.scene.base import ObjectInfo

        self.g = blobs()
        self.objects = tuple(ObjectInfo(o, f"blob{o}", "static", 120) for o in range(5))

    def frame(self, i: int) -> Gaussians:
        sh = np.array(self.g.sh)
        m = self.g.object_ids == 2
        sh[m, 0] += rgb_to_sh_dc(np.array([0.5 + 0.12 * i, 0.5 - 0.12 * i, 0.5])) - rgb_to_sh_dc(
            np.full(3, 0.5)
        )
        return self.g.with_(sh=sh)

    def rig(self, width: int, height: int):
        from vegasim.camera import Camera

        eyes = [(0, 0.5, 3.5), (1.2, 0.8, 3.2), (-1.2, 0.8, 3.2)]
        return [
            Camera.look_at(e, (0, 0, 0), width=width, height=height, fov_x_deg=70) for e in eyes
        ]

    def bounds(self):
        return self.g.means.min(0), self.g.means.max(0)

    def content_hash(self) -> str:
        return "fading-blobs-1"

    @property
    def n_gaussians(self) -> int:
        return self.g.n


def test_tiny_hash_tracks_a_colour_change(tiny, monkeypatch, tmp_path):
    import vegasim.scene
    from vegasim.codec.stream import FrameDecoder, unit_dirs
    from vegasim.render.common import eval_sh

    scene = FadingBlobs()
    monkeypatch.setattr(vegasim.scene, "build_scene", lambda sc: scene)
    sc = load(tiny, dynamicity="displacement", gov="fixed", residual_iters=60, tiny_log2_table=8)
    r = encode_scenario(sc, out=tmp_path / "f.vega", progress=False)
    m = r.manifest
    assert [f.kind for f in m.frames] == ["key", "residual", "residual", "residual"]
    assert all(set(f.parts) == {"tiny_hash"} for f in m.frames[1:])  # colour only, no geometry
    # Every blob is static; the tiny table applies to the recoloured one alone, so the others
    # decode to exactly their key-frame colours in every residual frame.
    assert m.govs[0].dynamic_objects == () and all(f.stored_objects == (2,) for f in m.frames[1:])
    gd = C.StreamReader(r.path).load_gov(0)
    fd = FrameDecoder(gd)
    cam = scene.rig(64, 48)[0]
    idx = np.flatnonzero(scene.g.object_ids == 2)
    dirs = unit_dirs(scene.g.means, cam.position)
    f = 3
    truth = np.clip(eval_sh(scene.frame(f).sh, dirs) + 0.5, 0, 1)[idx]
    with_tiny = fd._decoder(f).mlp(fd.embedding(f), dirs)[idx]
    key_only = fd._decoder(f).mlp(fd.embedding(0), dirs)[idx]
    err_tiny = np.abs(np.clip(with_tiny, 0, 1) - truth).mean()
    err_key = np.abs(np.clip(key_only, 0, 1) - truth).mean()
    assert err_tiny < 0.5 * err_key, (err_tiny, err_key)
    rest = np.flatnonzero(scene.g.object_ids != 2)
    np.testing.assert_array_equal(fd.embedding(f)[rest], fd.embedding(0)[rest])


def test_a_tiny_table_that_does_not_help_a_static_object_is_not_applied_to_it(
    tiny, monkeypatch, tmp_path
):
    """The encoder measures whether the trained table brings a static, recoloured object
    closer to the frame's colours; a table that would not (here: noise) is not applied to it,
    and with nothing else to apply to, the frame stores none and decodes to the key frame."""
    import vegasim.codec.colour as colour
    import vegasim.scene

    scene = FadingBlobs()
    monkeypatch.setattr(vegasim.scene, "build_scene", lambda sc: scene)

    def noise(spec, key, positions, sh, **kw):
        rng = np.random.default_rng(0)
        return colour.ResidualColour(
            rng.normal(scale=2.0, size=(spec.tiny.n_entries, spec.tiny.features)).astype(np.float16)
        )

    monkeypatch.setattr(colour, "train_residual", noise)
    sc = load(tiny, dynamicity="displacement", gov="fixed", tiny_log2_table=8)
    m = encode_scenario(sc, out=tmp_path / "n.vega", progress=False).manifest
    assert [f.kind for f in m.frames] == ["key", "residual", "residual", "residual"]
    assert all(f.stored_objects == () and f.nbytes == 0 for f in m.frames[1:])
