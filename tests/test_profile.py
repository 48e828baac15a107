import tomllib

import pytest

from vegasim.errors import UserError
from vegasim.soc.profile import PROFILE_DIR, list_profiles, load_profile, parse_profile

KITCHEN_N, KITCHEN_OBJECTS = 496_370, 49


def test_shipped_profiles_load():
    assert {"galaxy-s24", "galaxy-s25"} <= set(list_profiles())
    for name in list_profiles():
        p = load_profile(name)
        assert p.summary().startswith(name)


@pytest.mark.parametrize("name", ["galaxy-s24", "galaxy-s25"])
def test_task_ranking_follows_fig17(name):
    """Per object on GPU/NPU: hash > MLP > sort > (per-object share of) raster, for 5K and 20K."""
    p = load_profile(name)
    for n in (5_000, 20_000):
        hash_ = p.model("hash", "gpu").predict_ms(gaussians=n)
        mlp = p.model("mlp", "npu").predict_ms(gaussians=n)
        sort = p.model("sort", "gpu").predict_ms(gaussians=n)
        r = p.model("raster", "gpu")
        raster_share = r.coef["gaussians"] * n + r.coef["tile_pairs"] * 3 * n
        assert hash_ > mlp > sort > raster_share


@pytest.mark.parametrize("name", ["galaxy-s24", "galaxy-s25"])
def test_cpu_versions_are_slower(name):
    p = load_profile(name)
    n = 10_000
    assert p.model("hash", "cpu").predict_ms(gaussians=n) > p.model("hash", "gpu").predict_ms(
        gaussians=n
    )
    assert p.model("mlp", "cpu").predict_ms(gaussians=n) > p.model("mlp", "npu").predict_ms(
        gaussians=n
    )
    assert p.model("sort", "cpu").predict_ms(gaussians_log2=n * 13.29) > p.model(
        "sort", "gpu"
    ).predict_ms(gaussians=n)


def _bad(tmp_path, mutate):
    data = tomllib.loads((PROFILE_DIR / "galaxy-s24.toml").read_text())
    mutate(data)
    return lambda: parse_profile(data, "bad.toml")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["processors"]["cpu"].update(watts=3), "processors.cpu.watts: unknown key"),
        (lambda d: d["tasks"].update(decode={"cpu": {"a_ms": 1}}), "tasks.decode: unknown task"),
        (lambda d: d["tasks"]["hash"]["gpu"].update(splats=1.0), "unknown feature"),
        (
            lambda d: d["tasks"]["hash"]["gpu"].update(a_ms=-0.1),
            "tasks.hash.gpu.a_ms: must be a finite number >= 0",
        ),
        (lambda d: d["tasks"]["hash"].update(dsp={"a_ms": 1.0}), "no processor 'dsp'"),
        (lambda d: d["tasks"]["hash"]["gpu"].pop("a_ms"), "a_ms: missing"),
        (lambda d: d["processors"]["gpu"].update(idle_w=-1), "processors.gpu.idle_w"),
    ],
)
def test_bad_profiles_name_the_key(tmp_path, mutate, message):
    with pytest.raises(UserError, match=message.replace(".", r"\.").replace("(", r"\(")) as e:
        _bad(tmp_path, mutate)()
    assert str(e.value).startswith("bad.toml: ") and "\n" not in str(e.value)


def test_unknown_device_lists_names():
    with pytest.raises(UserError, match="valid names: galaxy-s24, galaxy-s25"):
        load_profile("pixel-9")


def test_missing_model_is_named():
    p = load_profile("galaxy-s24")
    with pytest.raises(UserError, match="no latency model for task 'raster' on 'cpu'"):
        p.model("raster", "cpu")
