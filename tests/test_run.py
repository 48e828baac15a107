"""Run outputs: the run directory's files and schema, byte-identical reruns, the Python API,
never half-overwriting an existing run, and bad input as one-line errors (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vegasim.camera import Camera
from vegasim.errors import UserError
from vegasim.playback.layout import synthetic_layout
from vegasim.playback.outputs import RunDir
from vegasim.playback.records import FRAME_COLUMNS, OBJECT_COLUMNS
from vegasim.player import play
from vegasim.run import RunResult, run_scenario
from vegasim.scenario import load_scenario

REQUIRED = [
    "fps", "deadline_met_ratio", "latency_p50_ms", "latency_p95_ms", "latency_p99_ms",
    "motion_to_photon_mean_ms", "psnr_mean", "ssim_mean", "delta_e2000_mean", "objects_computed_mean",
    "utilisation", "energy_j", "energy_per_frame_mj", "stall_ms", "startup_ms", "policy", "device", "config",
    "scenario", "scenario_hash", "stream_hash", "seed", "wall",
]


class Walk:
    def camera_at(self, t):
        return Camera.look_at((0.4 * t - 1, 0.1, 0), (0, 0, 4), width=96, height=54, fov_x_deg=70)


def timeline(tmp_path: Path, name: str, **over) -> dict:
    sc = load_scenario("quickstart", {"player.policy": "random", "seed": 5, **over})
    rd = RunDir(tmp_path / name)
    s = play(sc, rd, render=False, layout=synthetic_layout(n_objects=8, n_frames=45, gaussians=20000), cameras=Walk())
    rd.commit()
    return s


def test_run_directory_schema(tmp_path):
    s = timeline(tmp_path, "a")
    d = tmp_path / "a"
    assert sorted(p.name for p in d.iterdir()) == ["frames.csv", "objects.csv", "summary.json", "trace.json"]
    summary = json.loads((d / "summary.json").read_text())
    assert summary == json.loads(json.dumps(s))  # what play() returned is what it wrote
    for k in REQUIRED:
        assert k in summary, k
    assert set(summary["utilisation"]) == {"cpu", "gpu", "npu"} and summary["psnr_mean"] is None
    assert all("wall" in k for k in summary["wall"])
    import pandas as pd

    fr = pd.read_csv(d / "frames.csv")
    ob = pd.read_csv(d / "objects.csv")
    assert tuple(fr.columns) == FRAME_COLUMNS and tuple(ob.columns) == OBJECT_COLUMNS
    assert len(fr) == summary["frames_shown"] and len(ob) == 8 * len(fr)
    assert fr.deadline_met.dtype == bool and set(ob.state) <= {"cpu", "gpu", "reuse", "undrawn", "culled"}
    assert (fr.objects_computed == fr.objects_cpu + fr.objects_gpu).all()
    assert (fr.objects_visible == fr.objects_computed + fr.objects_reused + fr.objects_undrawn).all()
    assert summary["objects_computed_mean"] == pytest.approx(fr.objects_computed.mean())
    assert summary["latency_p95_ms"] == pytest.approx(fr.latency_ms.quantile(0.95))
    json.loads((d / "trace.json").read_text())


def test_reruns_are_byte_identical(tmp_path):
    a, b = timeline(tmp_path, "a"), timeline(tmp_path, "b")
    strip = lambda s: {k: v for k, v in s.items() if "wall" not in k}  # noqa: E731
    assert strip(a) == strip(b)
    for f in ("trace.json", "frames.csv", "objects.csv"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    c = timeline(tmp_path, "c", seed=6)
    assert strip(c) != strip(a)


def test_run_result_loads_tables(tmp_path):
    timeline(tmp_path, "a")
    r = RunResult.load(tmp_path / "a")
    assert r.summary["policy"] == "random"
    assert len(r.frames) == r.summary["frames_shown"] and "state" in r.objects


def test_failed_run_leaves_existing_directory_untouched(tmp_path):
    d = tmp_path / "run"
    timeline(tmp_path, "run")
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    with pytest.raises(UserError):
        run_scenario("quickstart", overrides={"player.policy": "no-such"}, out=d, render=False)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_cli_bad_names_are_one_line_errors(cli, tmp_path):
    out = tmp_path / "x"
    for args, msg in [
        (["--policy", "nope"], "unknown policy 'nope'; valid names: vega, random, all, optimal"),
        (["--device", "pixel-9"], "unknown device 'pixel-9'; valid names: galaxy-s24, galaxy-s25"),
        (["--config", "npu"], "device.config"),
        (["--set", "network.trace=traces/bw-nope.csv"], "file not found: traces/bw-nope.csv"),
        (["--set", "player.stream=jpeg"], "unknown stream 'jpeg'; valid names: vega, 3dgs"),
    ]:
        code, stdout, err = cli("run", "quickstart", "--out", out, "--no-render", *args)
        assert code == 2, (args, err)
        assert msg in err and err.count("\n") == 1 and "Traceback" not in err, err
        assert not out.exists()
