"""``vegasim encode`` and ``vegasim stream`` end to end on a tiny scene, in-process."""

from __future__ import annotations

import json

import pytest
from test_encoder import write_tiny_scenario

FAST = ["--no-progress", "--set", "encoder.dynamicity=displacement"]


@pytest.fixture(scope="module")
def scen(tmp_path_factory):
    return write_tiny_scenario(tmp_path_factory.mktemp("cli"))


def test_encode_info_verify(cli, scen, tmp_path):
    out = tmp_path / "s.vega"
    code, stdout, err = cli("encode", scen, "--out", out, *FAST)
    assert code == 0, err
    for word in (
        "compression",
        "per-frame 3DGS",
        "81.36 %",
        "key frames 0",
        "PSNR mean",
        "dynamic",
    ):
        assert word in stdout
    assert "cached" not in stdout
    code, stdout, _ = cli("encode", scen, "--out", out, *FAST)  # same inputs: nothing encoded
    assert code == 0 and "cached: nothing encoded" in stdout

    code, stdout, _ = cli("stream", "info", out, "--json")
    info = json.loads(stdout)
    assert code == 0 and info["codec"] == "vega" and info["format_version"] == 2
    assert 0 < info["compression_rate"] < 1 and 15 < info["encoder_psnr_mean"] < 100
    assert info["frames"] == 6 and info["key_frames"][0] == 0
    code, stdout, _ = cli("stream", "info", out)
    assert code == 0 and "compression" in stdout

    code, stdout, err = cli("stream", "verify", out)
    assert code == 0 and "ok" in stdout and err == ""
    chunk = out / "gov_0000.safetensors"
    blob = bytearray(chunk.read_bytes())
    blob[-3] ^= 0xFF
    chunk.write_bytes(bytes(blob))
    code, stdout, err = cli("stream", "verify", out)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err
    assert (
        "gov_0000.safetensors" in lines[0] and "expected sha256" in lines[0] and "found" in lines[0]
    )


def test_encode_without_out_prints_cache_path(cli, scen):
    code, stdout, _ = cli("encode", scen, *FAST, "--codec", "3dgs")
    assert code == 0
    path = stdout.splitlines()[0].split()[1]
    assert "streams" in path and "-3dgs-" in path
    code, stdout, _ = cli("stream", "info", path, "--json")
    assert json.loads(stdout)["encoder_psnr_mean"] == 100.0


def test_ablation_table(cli, scen, tmp_path):
    code, stdout, err = cli("encode", scen, "--ablation", "--out", tmp_path / "abl", *FAST)
    assert code == 0, err
    rows = json.loads((tmp_path / "abl" / "ablation.json").read_text())["rows"]
    assert [r["codec"] for r in rows] == ["3dgs", "base", "big", "tiny", "vega"]
    by = {r["codec"]: r for r in rows}
    # the ladder's sizes fall rung by rung; explicit SH is lossless against our ground truth
    assert (
        by["base"]["bytes_per_frame"] > by["big"]["bytes_per_frame"] > by["tiny"]["bytes_per_frame"]
    )
    # The scene has static objects: filtering drops their attributes, which tiny stores.
    assert by["tiny"]["bytes_per_frame"] > by["vega"]["bytes_per_frame"]
    assert by["base"]["psnr_mean_db"] == 100.0
    for c in ("base", "big", "tiny", "vega"):
        assert (tmp_path / "abl" / c / "manifest.json").exists()
    assert "| +tiny hash |" in (tmp_path / "abl" / "ablation.md").read_text()


def test_user_errors_are_one_line(cli, scen, tmp_path):
    code, _, err = cli("encode", scen, "--no-progress", "--set", "encoder.quantize=int4")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "quantize" in err
    code, _, err = cli("stream", "info", tmp_path)
    assert code == 2 and "manifest.json" in err and len(err.strip().splitlines()) == 1


def real_scenario(folder, real_dir, encoder: dict | None = None, frames: int = 6):
    """The real scene animated: object 3 spins, object 5 rises, the rest stay."""
    enc = {**__import__("test_encoder").SMALL_CODEC, **(encoder or {})}
    enc_toml = "\n".join(f"{k} = {json.dumps(v)}" for k, v in enc.items())
    p = folder / "real.toml"
    p.write_text(f"""
[scene]
source = "ply-motion"
path = "{real_dir / "fruit_drops_minimal.ply"}"
labels = "{real_dir / "fruit_drops_minimal.labels.json"}"
frames = {frames}

[[scene.motions]]
object = 3
kind = "spin"
params = {{ period_s = 1.0 }}

[[scene.motions]]
object = 5
kind = "path"
params = {{ waypoints = [[0.0, 0.0, 0.0], [0.0, -0.1, 0.0]], times_s = [0.0, 0.3] }}

[render]
width = 96
height = 64

[encoder]
{enc_toml}
""")
    return p


@pytest.mark.parametrize("method", ["displacement", "gradient-pixel", "gradient"])
def test_real_ply_motion_scene(cli, real_scene, tmp_path, method):
    """Encodes the real scene; displacement and gradient-pixel find the two movers. Eq. 3's
    plain gradient ranks the unlabelled background splats first here (docs/benchmarks/encode.md),
    so for it only the encode is checked."""
    p = real_scenario(tmp_path, real_scene)
    out = tmp_path / "real.vega"
    code, stdout, err = cli(
        "encode",
        p,
        "--out",
        out,
        "--no-progress",
        "--set",
        f"encoder.dynamicity={method}",
        "--set",
        "encoder.dyn_width=160",
        "--set",
        "encoder.dyn_iters=4",
        "--set",
        "encoder.dyn_threshold=0.2",
    )
    assert code == 0, err
    from vegasim.codec.container import StreamReader

    m = StreamReader(out).manifest
    assert len(m.objects) == 9 and m.n_gaussians == 4721
    if method == "gradient":
        return
    assert set(m.govs[0].dynamic_objects) >= {3, 5}
    # only the moved objects ever store geometry in residual frames
    assert all(
        set(f.stored_objects) - {3, 5} == set() or f.kind == "key"
        for f in m.frames
        if f.nbytes and f.parts.keys() - {"tiny_hash"}
    )


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["quickstart", "kitchen", "court"])
def test_presets_encode_with_default_codec(cli, preset, tmp_path):
    """Every preset encodes with the default codec settings (3 frames, to keep it in minutes)."""
    code, stdout, err = cli(
        "encode", preset, "--out", tmp_path / "s", "--no-progress", "--set", "scene.frames=3"
    )
    assert code == 0, err
    assert "compression" in stdout


@pytest.mark.slow
def test_real_scene_default_codec(cli, real_scene, tmp_path):
    p = real_scenario(tmp_path, real_scene, encoder={k: v for k, v in {}.items()}, frames=4)
    text = p.read_text().split("[encoder]")[0]  # default codec settings
    p.write_text(text)
    code, stdout, err = cli("encode", p, "--out", tmp_path / "s", "--no-progress")
    assert code == 0, err
