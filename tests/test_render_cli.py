"""``vegasim render``: files written, and one-line errors."""

from __future__ import annotations

import numpy as np
from PIL import Image

from vegasim.camera import Camera, write_cameras_json
from vegasim.cli.main import main
from vegasim.render import render
from vegasim.scene.ply import read_ply, write_ply
from vegasim.testing.scenes import surface_scene


def _files(tmp_path):
    cams = [
        Camera.look_at((0, 0, 0), (0, 0, 1), width=w, height=h) for w, h in ((48, 32), (40, 24))
    ]
    g = surface_scene(2000, cams[1], seed=3)
    write_ply(tmp_path / "s.ply", g)
    write_cameras_json(tmp_path / "cameras.json", cams)
    return tmp_path / "s.ply", tmp_path / "cameras.json"


def test_render_command_writes_npy_and_png(tmp_path):
    ply, cams = _files(tmp_path)
    out = tmp_path / "out" / "view"
    rc = main(
        [
            "render",
            str(ply),
            "--cameras",
            str(cams),
            "--index",
            "1",
            "--out",
            str(out),
            "--background",
            "1,1,1",
        ]
    )
    assert rc == 0
    img = np.load(out.with_suffix(".npy"))
    assert img.dtype == np.float32 and img.shape == (24, 40, 3)
    from vegasim.camera import read_cameras_json

    want = render(read_ply(ply), read_cameras_json(cams)[1], background=(1, 1, 1)).image
    assert np.array_equal(img, want)
    png = np.asarray(Image.open(out.with_suffix(".png")))
    assert png.dtype == np.uint8 and png.shape == (24, 40, 3)
    np.testing.assert_array_equal(png, (np.clip(want, 0, 1) * 255 + 0.5).astype(np.uint8))


def test_render_command_errors(tmp_path, capsys):
    ply, cams = _files(tmp_path)
    base = ["render", str(ply), "--cameras", str(cams), "--out", str(tmp_path / "v")]
    assert main(base + ["--index", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "index 2 out of range 0..1" in err and "\n" not in err
    assert main(base + ["--background", "1,x,0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--background" in err and "\n" not in err
    assert main(base + ["--background", "1,1"]) == 2
    (tmp_path / "bad.ply").write_text("not a ply")
    assert (
        main(
            [
                "render",
                str(tmp_path / "bad.ply"),
                "--cameras",
                str(cams),
                "--out",
                str(tmp_path / "v"),
            ]
        )
        == 2
    )
    assert "bad.ply" in capsys.readouterr().err
