"""``vegasim scene``: export a scene as per-frame PLYs + cameras.json + labels.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vegasim.camera import read_cameras_json
from vegasim.errors import UserError
from vegasim.gaussians import Gaussians
from vegasim.scene.ply import read_ply_file, write_ply
from vegasim.scene.sequence import PlyMotion, PlySequence

pytest.importorskip("vegasim.scene.rigs", reason="training rigs (vegasim.scene.rigs) not available")


@pytest.fixture
def scenario(tmp_path):
    """A small ply-motion scenario: 3 objects, one bouncing, 1 s at 10 fps."""
    rng = np.random.default_rng(0)
    n = 30
    ids = np.repeat([0, 1, 2], 10).astype(np.int32)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    g = Gaussians(rng.normal(size=(n, 3)) + ids[:, None], q, np.full((n, 3), 0.05),
                  rng.uniform(0.2, 0.9, n), rng.normal(size=(n, 16, 3)) * 0.1, ids)  # fmt: skip
    write_ply(tmp_path / "toy.ply", g)
    toml = tmp_path / "toy.toml"
    toml.write_text(
        '[scene]\nsource = "ply-motion"\npath = "toy.ply"\nfps = 10\nduration_s = 1.0\n'
        "[render]\nwidth = 64\nheight = 48\n"
        '[[scene.motions]]\nobject = 1\nkind = "bounce"\nparams = { height = 0.5, period_s = 1.0 }\n'
    )
    return toml


def test_export_writes_frames_cameras_labels_and_reads_back(cli, scenario, tmp_path):
    out = tmp_path / "export"
    code, stdout, err = cli("scene", scenario, "--out", out)
    assert code == 0, err
    # 10 frames x 30 Gaussians x (62 floats + 1 int) x 4 bytes, printed before any work.
    assert stdout.splitlines()[0] == "toy: 10 frames x 30 Gaussians x 252 bytes = 75.60 kB"
    names = sorted(p.name for p in out.iterdir())
    assert names == [".vegasim-output", "cameras.json"] + [
        f"frame_{i:05d}.ply" for i in range(10)
    ] + ["labels.json"]
    assert not list(tmp_path.glob(".export.*"))  # no temporary folder left beside it
    pf = read_ply_file(out / "frame_00005.ply")
    assert pf.has_object_ids and pf.n == 30
    src = PlyMotion(tmp_path / "toy.ply", None, _bounce(), fps=10, duration_s=1.0)
    np.testing.assert_array_equal(pf.gaussians.means, src.frame(5).means)
    np.testing.assert_array_equal(pf.gaussians.object_ids, src.frame(5).object_ids)
    cams = read_cameras_json(out / "cameras.json")
    assert len(cams) == 20 and (cams[0].width, cams[0].height) == (64, 48)
    labels = json.loads((out / "labels.json").read_text())
    assert [(o["id"], o["role"], o["n_gaussians"]) for o in labels["objects"]] == [
        (0, "static", 10), (1, "dynamic", 10), (2, "static", 10)]  # fmt: skip
    assert labels["object_ids"] == [0] * 10 + [1] * 10 + [2] * 10
    # The export is a ply-sequence: same frames, same objects and roles, the same rig.
    seq = PlySequence(out)
    assert seq.n_frames == 10 and seq.objects == src.objects
    np.testing.assert_array_equal(seq.frame(7).means, src.frame(7).means)
    np.testing.assert_allclose(seq.frame(7).opacities, src.frame(7).opacities, rtol=3e-7)
    np.testing.assert_allclose(seq.rig(64, 48)[3].position, cams[3].position)


def _bounce():
    from vegasim.scenario_tables import MotionSpec

    return (MotionSpec(object=1, kind="bounce", params={"height": 0.5, "period_s": 1.0}),)


def test_frames_range_and_refusals(cli, scenario, tmp_path):
    out = tmp_path / "part"
    code, _, err = cli("scene", scenario, "--out", out, "--frames=-3:")
    assert code == 0, err
    assert sorted(p.name for p in out.glob("*.ply")) == [
        "frame_00007.ply",
        "frame_00008.ply",
        "frame_00009.ply",
    ]
    # Not empty: refused without --force, replaced with it.
    code, _, err = cli("scene", scenario, "--out", out, "--frames", "2:4")
    assert code == 2 and "not empty" in err and err.count("\n") == 1
    code, _, err = cli("scene", scenario, "--out", out, "--frames", "2:4", "--force")
    assert code == 0, err
    assert sorted(p.name for p in out.glob("*.ply")) == ["frame_00002.ply", "frame_00003.ply"]
    # A folder with other files is never deleted.
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    code, _, err = cli("scene", scenario, "--out", tmp_path / "mine", "--force")
    assert code == 2 and "holds notes.txt, which is not part of a vegasim scene export" in err
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"


@pytest.mark.parametrize("spec,match", [("5", "expected A:B"), ("3:3", "selects no frames"),
                                        ("a:b", "expected A:B"), ("20:30", "selects no frames")])  # fmt: skip
def test_bad_frame_ranges(cli, scenario, tmp_path, spec, match):
    code, _, err = cli("scene", scenario, "--out", tmp_path / "o", "--frames", spec)
    assert code == 2 and "--frames" in err and match in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_size_limit_needs_force(cli, scenario, tmp_path, monkeypatch):
    from vegasim.cli import scene as scene_cli

    monkeypatch.setattr(scene_cli, "LIMIT_BYTES", 10_000)
    code, out, err = cli("scene", scenario, "--out", tmp_path / "big")
    assert code == 2 and "75.60 kB" in out and "pass --force" in err
    assert not (tmp_path / "big").exists()
    code, _, err = cli("scene", scenario, "--out", tmp_path / "big", "--force")
    assert code == 0, err


def test_interrupted_export_leaves_nothing_finished(cli, scenario, tmp_path, monkeypatch):
    from vegasim.scene import ply

    calls = {"n": 0}
    real = ply.write_ply

    def flaky(path, g, **kw):
        calls["n"] += 1
        if calls["n"] == 4:
            raise UserError("disk full (simulated)")
        real(path, g, **kw)

    monkeypatch.setattr(ply, "write_ply", flaky)
    code, _, err = cli("scene", scenario, "--out", tmp_path / "cut")
    assert code == 2 and "disk full" in err
    assert not (tmp_path / "cut").exists()
    assert not list(tmp_path.glob(".cut.*"))


def test_parse_frames_is_python_slicing():
    from vegasim.cli.scene import parse_frames

    assert parse_frames(":", 5) == range(5)
    assert parse_frames("1:-1", 5) == range(1, 4)
    assert parse_frames(":100", 5) == range(5)
    with pytest.raises(UserError):
        parse_frames("4:1", 5)


def test_real_scene_export(cli, real_scene, tmp_path):
    toml = tmp_path / "fruit.toml"
    toml.write_text(
        f'[scene]\nsource = "ply-motion"\npath = "{real_scene / "fruit_drops_minimal.ply"}"\n'
        f'labels = "{real_scene / "fruit_drops_minimal.labels.json"}"\nduration_s = 0.1\n'
        '[[scene.motions]]\nobject = 3\nkind = "spin"\nparams = { period_s = 2.0 }\n'
    )
    code, out, err = cli("scene", toml, "--out", tmp_path / "fruit")
    assert code == 0, err
    assert "3 frames x 4,721 Gaussians x 252 bytes" in out
    labels = json.loads((tmp_path / "fruit" / "labels.json").read_text())
    assert (
        labels["objects"][0]["name"] == "unlabelled" and labels["objects"][3]["role"] == "dynamic"
    )


def test_export_is_byte_identical_when_repeated(cli, scenario, tmp_path):
    for name in ("a", "b"):
        code, _, err = cli("scene", scenario, "--out", tmp_path / name, "--frames", "0:3")
        assert code == 0, err
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "b").iterdir())
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
