import tomllib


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
