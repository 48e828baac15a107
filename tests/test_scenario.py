import pytest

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
        ("[device]\nconfig = 'gpu'", "device.config: Input should be 'cpu', 'cpu+gpu' or 'cpu+gpu+npu' (got 'gpu')"),
        ("[scene]\nsource = 'ply-motion'", "scene: path is required when source = 'ply-motion'"),
        ("[render]\nbackground = [2, 0, 0]", "render.background: each background channel must lie in [0, 1]"),
        ("[network]\ntrace = 'traces/nope.csv'", "s.toml: network.trace: file not found: traces/nope.csv"),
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
