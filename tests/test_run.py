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
from vegasim.testing.overrides import TINY_CODEC

REQUIRED = [
    "fps",
    "deadline_met_ratio",
    "latency_p50_ms",
    "latency_p95_ms",
    "latency_p99_ms",
    "motion_to_photon_mean_ms",
    "psnr_mean",
    "ssim_mean",
    "delta_e2000_mean",
    "objects_computed_mean",
    "utilisation",
    "energy_j",
    "energy_per_frame_mj",
    "stall_ms",
    "startup_ms",
    "policy",
    "device",
    "config",
    "scenario",
    "scenario_hash",
    "stream_hash",
    "seed",
    "wall",
]


class Walk:
    def camera_at(self, t):
        return Camera.look_at((0.4 * t - 1, 0.1, 0), (0, 0, 4), width=96, height=54, fov_x_deg=70)


def timeline(tmp_path: Path, name: str, **over) -> dict:
    sc = load_scenario("quickstart", {"player.policy": "random", "seed": 5, **over})
    rd = RunDir(tmp_path / name)
    s = play(
        sc,
        rd,
        render=False,
        layout=synthetic_layout(n_objects=8, n_frames=45, gaussians=20000),
        cameras=Walk(),
    )
    rd.commit()
    return s


def test_run_directory_schema(tmp_path):
    s = timeline(tmp_path, "a")
    d = tmp_path / "a"
    assert sorted(p.name for p in d.iterdir()) == [
        ".vegasim-output",
        "frames.csv",
        "objects.csv",
        "scenario.json",
        "summary.json",
        "trace.json",
    ]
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
    assert fr.deadline_met.dtype == bool and set(ob.state) <= {
        "cpu",
        "gpu",
        "reuse",
        "undrawn",
        "culled",
    }
    assert (fr.objects_computed == fr.objects_cpu + fr.objects_gpu).all()
    assert (
        fr.objects_visible == fr.objects_computed + fr.objects_reused + fr.objects_undrawn
    ).all()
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


# -- real streams: a tiny encode of the quickstart scene, once per session ------------------
TINY = {
    "scene.scale": 0.05,
    "scene.frames": 6,
    "render.width": 96,
    "render.height": 54,
    **TINY_CODEC,
    "player.max_fps": 30.0,
    "output.fresh_every": 2,
}


def _sets(over: dict) -> list[str]:
    out = []
    for k, v in over.items():
        out += [
            "--set",
            f"{k}={json.dumps(v) if isinstance(v, str) else str(v).lower() if isinstance(v, bool) else v}",
        ]
    return out


@pytest.fixture(scope="module")
def tiny_stream():
    from vegasim.player import open_stream

    return open_stream(load_scenario("quickstart", TINY))


def test_full_run_with_quality(tiny_stream, tmp_path):
    r = run_scenario(
        "quickstart",
        overrides={**TINY, "player.policy": "vega"},
        out=tmp_path / "r",
        save_frames=True,
    )
    s = r.summary
    assert s["rendered"] and s["frames_shown"] == 6 and s["stream_hash"]
    from vegasim.scene import build_scene  # the run names the scene it played, by content

    assert s["scene_hash"] == build_scene(load_scenario("quickstart", TINY)).content_hash()
    assert {"person", "ball", "flame"} <= set(s["object_names"].values())  # from the stream
    assert 5 < s["psnr_mean"] < 60 and 0 < s["ssim_mean"] <= 1 and s["delta_e2000_mean"] > 0
    assert s["psnr_fresh_mean"] is not None and s["scheduling_loss_psnr_db"] is not None
    fr, ob = r.frames, r.objects
    assert fr.psnr_db.notna().all() and fr.tile_pairs_real.gt(0).all()
    assert fr.psnr_fresh_db.notna().sum() == 3  # every 2nd shown frame
    assert ob.loc[ob.state.isin(["cpu", "gpu", "reuse"]), "mse"].notna().any()
    pngs = sorted(p.name for p in (r.run_dir / "frames").iterdir())
    assert "00000-render.png" in pngs and "00000-truth.png" in pngs and "00000-fresh.png" in pngs


def test_no_render_gives_the_same_timeline(tiny_stream, tmp_path):
    over = {**TINY, "player.policy": "vega", "seed": 2}
    a = run_scenario("quickstart", overrides=over, out=tmp_path / "a")
    b = run_scenario("quickstart", overrides=over, out=tmp_path / "b", render=False)
    c = run_scenario("quickstart", overrides=over, out=tmp_path / "c")
    timeline_cols = [
        col
        for col in a.frames.columns
        if "psnr" not in col
        and "ssim" not in col
        and "delta_e" not in col
        and col != "tile_pairs_real"
    ]
    assert a.frames[timeline_cols].equals(b.frames[timeline_cols])
    assert (tmp_path / "a" / "trace.json").read_bytes() == (
        tmp_path / "b" / "trace.json"
    ).read_bytes()
    strip = lambda s: {k: v for k, v in s.items() if "wall" not in k}  # noqa: E731
    assert strip(a.summary) == strip(c.summary)
    for f in ("trace.json", "frames.csv", "objects.csv", "summary.json"):
        if f != "summary.json":
            assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "c" / f).read_bytes()


def test_zero_bandwidth_ends_within_its_bound(tiny_stream, cli, tmp_path):
    over = {**TINY, "network.trace": "traces/bw-zero.csv", "network.stall_allowance_s": 1.0}
    code, out, err = cli("run", "quickstart", "--out", tmp_path / "z", "--no-render", *_sets(over))
    assert code == 2 and "gave up" in err and err.count("\n") == 1
    s = json.loads((tmp_path / "z" / "summary.json").read_text())
    assert s["gave_up"] and s["frames_shown"] == 0 and s["simulated_ms"] == pytest.approx(1200.0)


def test_corrupt_chunk_stops_or_is_concealed(tiny_stream, tmp_path):
    # A corrupt chunk of a stream the run is given (a cache entry would be rebuilt instead:
    # tests/test_cache.py), same size, so only its checksum tells.
    import shutil

    from vegasim.codec.container import StreamReader

    copy = tmp_path / "stream"
    shutil.copytree(tiny_stream.path, copy)
    chunk = copy / "gov_0001.safetensors"
    chunk.write_bytes(chunk.read_bytes()[:-10] + b"0123456789")
    bad = StreamReader(copy)
    existing = tmp_path / "keep"  # a previous run, which the failed one must leave as it was
    run_scenario("quickstart", overrides=TINY, out=existing, render=False, stream=tiny_stream)
    before = {p.name: p.read_bytes() for p in existing.iterdir()}
    with pytest.raises(UserError) as e:
        run_scenario("quickstart", overrides=TINY, out=existing, render=False, stream=bad)
    msg = str(e.value)
    assert "gov_0001.safetensors" in msg and "checksum" in msg and "\n" not in msg
    assert {p.name: p.read_bytes() for p in existing.iterdir()} == before
    r = run_scenario(
        "quickstart",
        overrides={**TINY, "network.on_corrupt": "conceal"},
        out=tmp_path / "c",
        render=False,
        stream=bad,
    )
    assert r.summary["concealed_govs"] == [1] and r.summary["frames_concealed"] == 3


def test_cli_run_prints_a_summary(tiny_stream, cli, tmp_path):
    code, out, err = cli(
        "run",
        "quickstart",
        "--policy",
        "random",
        "--seed",
        "4",
        "--out",
        tmp_path / "r",
        *_sets(TINY),
    )
    assert code == 0, err
    assert "random on galaxy-s24 (cpu+gpu+npu), seed 4" in out and "PSNR" in out and "wrote" in out


def test_policies_see_measured_reuse_errors(tiny_stream, tmp_path, monkeypatch):
    from vegasim.policies.critical import CriticalPathPolicy

    seen = []
    orig = CriticalPathPolicy.decide

    def spy(self, view, state):
        seen.extend(o.reuse_error for o in view.objects)
        return orig(self, view, state)

    monkeypatch.setattr(CriticalPathPolicy, "decide", spy)
    # A 2.5 ms frame budget on the CPU alone: most objects are reused most frames.
    over = {
        **TINY,
        "player.policy": "critical",
        "player.policy_params": {"error_weight": 1.0},
        "device.config": "cpu",
        "player.target_fps": 400.0,
        "output.fresh_every": 0,
    }
    r = run_scenario("quickstart", overrides=over, out=tmp_path / "r")
    assert (r.objects.state == "reuse").any()
    assert any(e is not None and e >= 0 for e in seen)
    seen.clear()
    run_scenario("quickstart", overrides=over, out=tmp_path / "b", render=False)
    assert seen and all(e is None for e in seen)  # nothing is measured without rendering


def test_a_stream_of_another_length_is_a_user_error(tiny_stream, tmp_path):
    # The 6-frame stream against a 5-frame scene: named, before anything is written.
    with pytest.raises(UserError, match="stream has 6 frames and the scene 5"):
        run_scenario(
            "quickstart",
            overrides={**TINY, "scene.frames": 5},
            out=tmp_path / "r",
            stream=tiny_stream,
        )
    assert not (tmp_path / "r").exists()
