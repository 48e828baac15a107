import tomllib

import pytest

from vegasim.errors import UserError


def test_show_prints_resolved_toml(tmp_path, cli):
    p = tmp_path / "a.toml"
    p.write_text("[player]\npolicy = 'random'\n")
    code, out, _ = cli("scenario", "show", p, "--set", "render.width=320")
    assert code == 0
    data = tomllib.loads(out)
    assert data["player"]["policy"] == "random" and data["render"]["width"] == 320
    assert data["encoder"]["levels"] == 16  # defaults filled in


def test_check_bad_file_exit_2_one_line(tmp_path, cli):
    p = tmp_path / "bad.toml"
    p.write_text("[render]\nwidht = 3\n")
    code, out, err = cli("scenario", "check", p)
    assert code == 2
    assert err.strip().endswith("render.widht: unknown key") and err.count("\n") == 1
    assert "Traceback" not in err


def test_keys_lists_defaults(cli):
    code, out, _ = cli("scenario", "keys")
    assert code == 0 and "player.safety_margin = 0.1" in out


def test_help_on_every_command_shows_defaults(cli, capsys):
    import pytest

    from vegasim.cli.main import COMMANDS, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in sub.choices:
        with pytest.raises(SystemExit) as e:
            parser.parse_args([name, "--help"])
        assert e.value.code == 0
        assert "usage: vegasim " + name in capsys.readouterr().out
    assert set(sub.choices) <= set(COMMANDS)


def test_unknown_command_exits_2(cli, capsys):
    import pytest

    with pytest.raises(SystemExit) as e:
        cli("frobnicate")
    assert e.value.code == 2


# -- scenario check: everything a run would trip on, before it starts --------------------------
def _qs(tmp_path, extra: str = "") -> str:
    p = tmp_path / "qs.toml"
    p.write_text(
        "[scene]\npreset = 'quickstart'\nframes = 10\nscale = 0.1\n[render]\nwidth = 160\nheight = 90\n"
        + extra
    )
    return str(p)


def test_check_prints_the_size_and_time_estimate(tmp_path, cli):
    code, out, err = cli("scenario", "check", _qs(tmp_path))
    assert code == 0, err
    line = out.splitlines()[1]
    assert (
        "qs: 10 frames x 5,000 Gaussians (6 objects): about" in line
        and "to encode (if not cached)" in line
    )
    assert "peak memory" in line and "stream up to" in line


def test_check_loads_and_validates_the_device_profile(tmp_path, cli):
    from vegasim.soc.profile import PROFILE_DIR

    bad = tmp_path / "phone.toml"
    bad.write_text(
        (PROFILE_DIR / "galaxy-s24.toml").read_text().replace("idle_w = 0.25", "idle_w = inf")
    )
    code, out, err = cli("scenario", "check", _qs(tmp_path, "[device]\nname = 'phone.toml'\n"))
    assert code == 2 and err.count("\n") == 1, err
    assert f"{bad}: processors.cpu.idle_w: Input should be a finite number (got inf)" in err
    (tmp_path / "dir.toml").mkdir()
    code, out, err = cli("scenario", "check", _qs(tmp_path), "--set", "device.name=dir.toml")
    assert code == 2 and "device.name: dir.toml is a folder, expected a file" in err


def test_check_reads_the_traces_it_names(tmp_path, cli):
    (tmp_path / "vp.csv").write_text("time_s,px,py,pz,qw,qx,qy,qz\n0,0,0,3,1e-300,0,0,0\n")
    code, out, err = cli("scenario", "check", _qs(tmp_path, "[viewpoint]\ntrace = 'vp.csv'\n"))
    assert code == 2 and "vp.csv: line 2, columns qw..qz: quaternion length 1e-300" in err
    (tmp_path / "bw.csv").write_text("time_s,mbps\n0,1e-9\n")
    code, out, err = cli("scenario", "check", _qs(tmp_path, "[network]\ntrace = 'bw.csv'\n"))
    assert code == 2 and "bw.csv:2: mbps 1e-09 is outside" in err


def test_check_reads_a_ply_folder_and_its_cameras(tmp_path, cli):
    import numpy as np

    from vegasim.gaussians import Gaussians
    from vegasim.scene.ply import write_ply

    folder = tmp_path / "seq"
    folder.mkdir()
    rng = np.random.default_rng(0)
    g = Gaussians(
        rng.normal(size=(50, 3)),
        np.tile([1.0, 0, 0, 0], (50, 1)),
        np.full((50, 3), 0.05),
        np.full(50, 0.8),
        rng.normal(size=(50, 1, 3)) * 0.2,
        np.repeat([0, 1], 25).astype(np.int32),
    )
    for i in range(2):
        write_ply(folder / f"frame_{i:05d}.ply", g)
    scen = tmp_path / "ply.toml"
    scen.write_text(
        "[scene]\nsource = 'ply-sequence'\npath = 'seq'\n[render]\nwidth = 64\nheight = 36\n"
    )
    code, out, err = cli("scenario", "check", scen)
    assert code == 0, err
    (folder / "cameras.json").write_text("[]")  # named no file before
    code, out, err = cli("scenario", "check", scen)
    assert code == 2 and f"{folder / 'cameras.json'}: no cameras" in err and err.count("\n") == 1, (
        err
    )


def test_set_without_a_key_names_it(tmp_path, cli):
    code, out, err = cli("scenario", "check", _qs(tmp_path), "--set", "=3")
    assert code == 2 and "--set: no key before '=' in '=3'" in err


def test_a_run_that_cannot_fit_is_refused_before_it_starts(tmp_path, cli, monkeypatch):
    """The issue's hang: `--set scene.frames=100000000` printed nothing for minutes. The schema
    bounds frames; within the bound, what needs more memory than the machine has is refused at
    once, by `scenario check` and by `run` alike (nothing written)."""
    import time

    from vegasim import limits

    monkeypatch.setattr(limits, "physical_memory_bytes", lambda: 8 * 10**9)
    t = time.perf_counter()
    code, out, err = cli(
        "run", _qs(tmp_path), "--set", "scene.frames=100000000", "--out", tmp_path / "r"
    )
    assert code == 2 and "scene.frames: Input should be less than or equal to 10000000" in err
    for cmd in (
        ["scenario", "check", _qs(tmp_path)],
        ["run", _qs(tmp_path), "--out", tmp_path / "r"],
    ):
        code, out, err = cli(*cmd, "--set", "scene.frames=5000000")
        assert code == 2 and err.count("\n") == 1, err
        assert (
            "5,000,000 frames x 5,000 Gaussians" in err
            and "of memory; this machine has 8.00 GB" in err
        )
    assert time.perf_counter() - t < 20 and not (tmp_path / "r").exists()


def test_a_long_run_says_so_first(tmp_path, caplog):
    import logging

    from vegasim.preflight import announce, preflight
    from vegasim.scenario import load_scenario

    sc = load_scenario(_qs(tmp_path), {"player.loops": 2000})
    est = preflight(sc)
    assert est.long and est.shown_frames > 2000 * 10
    with caplog.at_level(logging.WARNING, logger="vegasim.preflight"):
        announce(est)
    assert (
        "qs: 10 frames x 2000 loops x 5,000 Gaussians" in caplog.text
        and "to play up to" in caplog.text
    )
    caplog.clear()
    announce(preflight(load_scenario(_qs(tmp_path))))
    assert caplog.text == ""


def test_an_instrument_policy_is_sized_by_its_raster_and_its_probes():
    """The oracle may compute almost nothing per frame: its frames are bounded by the raster
    alone, and it renders a probe image per visible object and frame, so its estimate has
    several times the frames and the time of vega's on the same scenario; a timeline-only
    run has no probe (and the oracle refuses it)."""
    from vegasim.preflight import _frame_ms, estimate
    from vegasim.scenario import load_scenario

    over = {"scene.frames": 90, "scene.scale": 0.25, "render.width": 676, "render.height": 507}
    vega = estimate(load_scenario("kitchen", over))
    oracle = estimate(load_scenario("kitchen", {**over, "player.policy": "oracle"}))
    assert oracle.shown_frames > 5 * vega.shown_frames  # measured on the walk: ~750 against ~100
    assert oracle.play_s > 10 * vega.play_s  # measured: 19 minutes against 1-2
    sc = load_scenario("kitchen", {**over, "player.policy": "oracle"})
    assert _frame_ms(sc, 124_092, 49, least=True) < _frame_ms(sc, 124_092, 49)
    assert (
        estimate(sc, render=False).shown_frames
        == estimate(load_scenario("kitchen", over), render=False).shown_frames
    )


def test_simulated_time_beyond_what_the_des_holds_is_refused(tmp_path):
    import pytest

    from vegasim.errors import UserError
    from vegasim.preflight import preflight
    from vegasim.scenario import load_scenario

    sc = load_scenario(_qs(tmp_path), {"scene.frames": 10_000_000, "player.loops": 100_000})
    with pytest.raises(UserError, match="simulated time is exact only up to 104.2 days"):
        preflight(sc)


def test_the_preflight_knows_every_preset(tmp_path):
    from vegasim.preflight import PRESETS, scene_size
    from vegasim.scenario import load_scenario
    from vegasim.scene.synth import build_preset
    from vegasim.scene.synth.presets import PRESETS as REGISTRY

    assert set(PRESETS) == set(REGISTRY)
    built = build_preset("quickstart", scale=1.0)
    frames, n, k = scene_size(load_scenario("quickstart"))
    assert (frames, k) == (built.n_frames, len(built.objects)) and abs(
        n - built.n_gaussians
    ) < 0.02 * n
    with pytest.raises(UserError, match="unknown preset 'nope'"):
        scene_size(load_scenario(_qs(tmp_path), {"scene.preset": "nope"}))


def test_scene_and_encode_refuse_what_cannot_fit_before_building(tmp_path, cli, monkeypatch):
    import time

    from vegasim import limits

    monkeypatch.setattr(limits, "physical_memory_bytes", lambda: 8 * 10**9)
    big = tmp_path / "big.toml"
    big.write_text("[scene]\npreset = 'kitchen'\nscale = 100\n")
    t = time.perf_counter()
    code, out, err = cli("scene", big, "--out", tmp_path / "x")
    assert (
        code == 2 and "49,637,000 Gaussians per frame need about 37.08 GB of memory to build" in err
    ), err
    code, out, err = cli("encode", big)
    assert code == 2 and "of memory; this machine has 8.00 GB" in err and err.count("\n") == 1, err
    assert time.perf_counter() - t < 10 and not (tmp_path / "x").exists()
