import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vegasim.errors import UserError
from vegasim.scenario import SCENARIO_DIR, Scenario, field_docs, load_scenario, parse_override


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_defaults_fill_everything(tmp_path):
    s = load_scenario(_write(tmp_path, ""))
    assert s.name == "s" and s.player.policy == "vega" and s.device.config == "cpu+gpu+npu"
    assert s.encoder.big_log2_table == 19 and s.encoder.tiny_log2_table == 11
    assert s.player.target_fps == 30.0


def test_every_key_is_documented():
    rows = field_docs()
    assert len(rows) > 40
    undocumented = [k for k, _, doc in rows if not doc]
    assert not undocumented


@pytest.mark.parametrize(
    "text, message",
    [
        ("[player]\npolcy = 'vega'", "s.toml: player.polcy: unknown key"),
        ("[render]\nwidth = -3", "s.toml: render.width: Input should be greater than 0 (got -3)"),
        ("[render]\nwidth = 'wide'", "render.width: Input should be a valid integer"),
        (
            "[device]\nconfig = 'gpu'",
            "device.config: Input should be 'cpu', 'cpu+gpu' or 'cpu+gpu+npu' (got 'gpu')",
        ),
        ("[scene]\nsource = 'ply-motion'", "scene: path is required when source = 'ply-motion'"),
        (
            "[render]\nbackground = [2, 0, 0]",
            "render.background: each background channel must lie in [0, 1]",
        ),
        (
            "[network]\ntrace = 'traces/nope.csv'",
            "s.toml: network.trace: file not found: traces/nope.csv",
        ),
        ("seed = -1", "seed: Input should be greater than or equal to 0"),
        ("[player\n", "s.toml: not valid TOML"),
    ],
)
def test_bad_scenarios_are_one_line_naming_file_and_key(tmp_path, text, message):
    with pytest.raises(UserError) as e:
        load_scenario(_write(tmp_path, text))
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_paths_resolve_against_the_file_then_the_project(tmp_path):
    (tmp_path / "bw.csv").write_text("time_s,mbps\n0,100\n")
    s = load_scenario(_write(tmp_path, "[network]\ntrace = 'bw.csv'"))
    assert s.resolve_path(s.network.trace, "network.trace") == tmp_path / "bw.csv"
    s = load_scenario(_write(tmp_path, "[network]\ntrace = 'traces/bw-constant-300.csv'"))
    assert s.resolve_path(s.network.trace, "network.trace").exists()


def test_overrides_are_validated_and_hash_changes():
    s = Scenario()
    t = s.with_overrides({"player.policy": "random", "render.width": 64})
    assert (t.player.policy, t.render.width) == ("random", 64)
    assert s.content_hash() != t.content_hash()
    assert s.content_hash() == Scenario().content_hash()
    with pytest.raises(UserError, match="render.width"):
        s.with_overrides({"render.width": 0})


def test_parse_override_reads_toml_values():
    assert parse_override("render.width=320") == ("render.width", 320)
    assert parse_override("device.jitter=false") == ("device.jitter", False)
    assert parse_override("player.policy=random") == ("player.policy", "random")
    assert parse_override("render.background=[1,1,1]") == ("render.background", [1, 1, 1])
    with pytest.raises(UserError, match="expected key=value"):
        parse_override("render.width")


def test_shipped_scenario_by_name():
    if not (SCENARIO_DIR / "quickstart.toml").exists():
        pytest.skip("quickstart scenario not shipped yet")
    assert load_scenario("quickstart").name == "quickstart"
    with pytest.raises(UserError, match="shipped scenarios: "):
        load_scenario("no-such-scenario")


@pytest.mark.parametrize("path", sorted(SCENARIO_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_checks(path, cli):
    code, out, err = cli("scenario", "check", path)
    assert code == 0, err
    assert "ok" in out


# -- the validation layer: finite numbers in representable ranges ----------------------------
@pytest.mark.parametrize(
    "key, value, message",
    [
        # The reproductions: each passed `scenario check` and then raised in `run`.
        (
            "network.rtt_ms",
            float("inf"),
            "network.rtt_ms: Input should be a finite number (got inf)",
        ),
        (
            "network.startup_s",
            "inf",
            "network.startup_s: Input should be a finite number (got 'inf')",
        ),
        (
            "network.stall_allowance_s",
            float("inf"),
            "network.stall_allowance_s: Input should be a finite number",
        ),
        (
            "network.stall_allowance_s",
            1e9,
            "network.stall_allowance_s: Input should be less than or equal to 86400",
        ),
        ("player.vsync_hz", float("inf"), "player.vsync_hz: Input should be a finite number"),
        ("player.vsync_hz", 0.001, "player.vsync_hz: must be 0 (off) or at least 1 Hz"),
        ("player.max_fps", float("nan"), "player.max_fps: Input should be a finite number"),
        ("encoder.lr", float("inf"), "encoder.lr: Input should be a finite number"),
        ("scene.duration_s", float("inf"), "scene.duration_s: Input should be a finite number"),
        ("scene.scale", 1e9, "scene.scale: Input should be less than or equal to 100"),
        ("player.loops", 100_000_000, "player.loops: Input should be less than or equal to 100000"),
        (
            "scene.frames",
            100_000_000,
            "scene.frames: Input should be less than or equal to 10000000",
        ),
        ("render.width", 100_000, "render.width: Input should be less than or equal to 16384"),
        (
            "player.target_fps",
            1e-300,
            "player.target_fps: Input should be greater than or equal to 1",
        ),
        ("scene.up", [1e-300, 0, 0], "scene.up: must be a finite, non-zero [x, y, z] vector"),
        (
            "encoder.base_resolution",
            4096,
            "encoder: base_resolution (4096) must not exceed finest_resolution (2048)",
        ),
        (
            "scene.fps",
            10,
            "scene.fps: presets are made at 30 fps and cannot be played at another rate",
        ),
        (
            "network.buffer_s",
            0.1,
            "network: startup_s (0.5 s) exceeds buffer_s (0.1 s): playback would wait",
        ),
        (
            "output.dir",
            "runs/{nosuch}",
            "output.dir: unknown placeholder {nosuch} (known: {name}, {policy}",
        ),
        (
            "output.dir",
            "runs/{name",
            "output.dir: not a valid pattern (expected '}' before end of string)",
        ),
        ("output.dir", "runs/{name:d}", "output.dir: cannot be expanded (Unknown format code 'd'"),
        ("output.dir", "", "output.dir: must not be empty"),
    ],
)
def test_values_run_would_trip_on_are_refused_by_the_loader(tmp_path, key, value, message):
    with pytest.raises(UserError) as e:
        load_scenario(_write(tmp_path, ""), {key: value})
    assert message in str(e.value) and "\n" not in str(e.value)
    assert str(e.value).startswith(str(tmp_path / "s.toml"))


def test_representable_values_pass(tmp_path):
    s = load_scenario(
        _write(tmp_path, ""),
        {
            "output.dir": "runs/{name}-{seed:03d}-{{x}}",
            "player.vsync_hz": 0,
            "player.max_fps": 1,
            "scene.source": "ply-motion",
            "scene.path": "s.toml",
            "scene.fps": 12.5,
        },
    )
    assert s.scene.fps == 12.5 and s.output.dir.endswith("{{x}}")


def test_ply_motion_length_is_bounded(tmp_path):
    with pytest.raises(UserError, match="duration_s x fps is 2e.07 frames"):
        load_scenario(
            _write(tmp_path, ""),
            {
                "scene.source": "ply-motion",
                "scene.path": "s.toml",
                "scene.fps": 1000,
                "scene.duration_s": 20_000,
            },
        )


def test_preset_fps_matches_the_presets():
    from vegasim.scenario_tables import PRESET_FPS
    from vegasim.scene.synth.presets import FPS

    assert PRESET_FPS == FPS


@pytest.mark.parametrize(
    "text, message",
    [
        ("=3", "--set: no key before '=' in '=3'"),
        ("  =x", "--set: no key before '='"),
        ("player..policy=x", "--set: 'player..policy' is not a key path"),
        ("player.=x", "--set: 'player.' is not a key path"),
    ],
)
def test_override_without_a_key_names_the_argument(text, message):
    with pytest.raises(UserError) as e:
        parse_override(text)
    assert message in str(e.value)


@pytest.mark.parametrize("key", ["device.name", "scene.labels", "network.trace", "viewpoint.trace"])
def test_a_folder_where_a_file_is_meant_is_named(tmp_path, key):
    (tmp_path / "dir.toml").mkdir()
    over = {key: "dir.toml"}
    if key == "scene.labels":
        (tmp_path / "s.ply").write_bytes(b"")
        over.update({"scene.source": "ply-motion", "scene.path": "s.ply"})
    with pytest.raises(UserError) as e:
        load_scenario(_write(tmp_path, ""), over)
    assert f"{key}: dir.toml is a folder, expected a file" in str(e.value)


def test_scenario_keys_document_their_ranges():
    docs = {k: d for k, _, d in field_docs()}
    assert docs["network.rtt_ms"].endswith("Range [0, 60,000].")
    assert docs["player.safety_margin"].endswith("Range [0, 1).")
    assert docs["scene.scale"].endswith("Range (0, 100].")
    assert "Range" not in docs["player.policy"]


# -- property: random values for every numeric key ---------------------------------------------
def _numeric_keys() -> list[str]:
    keys = []
    for key, default, _ in field_docs():
        v = json.loads(default)
        if (isinstance(v, (int, float)) and not isinstance(v, bool)) or (
            isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v)
        ):
            keys.append(key)
    return keys


NUMERIC_KEYS = _numeric_keys()
_NUMBER = (
    st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["inf", "-inf", "nan", "1e400", "3", "0x10", "", "1_000"])
    | st.booleans()
    | st.none()
)
_VALUE = _NUMBER | st.lists(_NUMBER, max_size=4)


def _random_values_case(tmp_path_factory, values: dict) -> None:
    from vegasim.preflight import preflight

    path = tmp_path_factory.mktemp("sc") / "s.toml"
    path.write_text("")
    try:
        sc = load_scenario(path, values)
    except UserError as e:
        assert "\n" not in str(e) and str(e).startswith(str(path))
        return
    for key, v in values.items():  # what validates is finite
        got = sc.to_dict()
        for k in key.split("."):
            got = got[k]
        for x in got if isinstance(got, list) else [got]:
            assert isinstance(x, (int, float)) and math.isfinite(x), (key, v, got)
    try:
        preflight(sc)  # and sizes without an overflow or a hang
    except UserError as e:
        assert "\n" not in str(e)


_VALUES = st.dictionaries(st.sampled_from(NUMERIC_KEYS), _VALUE, min_size=1, max_size=3)


def test_every_numeric_key_is_covered():
    assert {"network.rtt_ms", "player.loops", "scene.scale", "render.background", "seed"} <= set(
        NUMERIC_KEYS
    )
    assert len(NUMERIC_KEYS) > 40


@settings(max_examples=50, deadline=None)
@given(values=_VALUES)
def test_random_numbers_give_a_scenario_or_one_line(tmp_path_factory, values):
    _random_values_case(tmp_path_factory, values)


@pytest.mark.slow
@settings(max_examples=3000, deadline=None)
@given(values=_VALUES)
def test_random_numbers_give_a_scenario_or_one_line_long(tmp_path_factory, values):
    _random_values_case(tmp_path_factory, values)
