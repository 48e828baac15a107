import numpy as np
import pytest

from vegasim.errors import UserError
from vegasim.soc.calibrate import fit_models, read_measurements
from vegasim.soc.profile import load_profile


def _write(tmp_path, rows, header="task,processor,gaussians,tile_pairs,latency_ms"):
    p = tmp_path / "m.csv"
    p.write_text(header + "\n" + "\n".join(rows) + "\n")
    return p


def test_fit_recovers_known_coefficients(tmp_path):
    rng = np.random.default_rng(0)
    rows = []
    for n in rng.integers(1_000, 50_000, 40):
        tp = int(n * rng.uniform(2, 5))
        rows.append(f"raster,gpu,{n},{tp},{0.5 + 1e-5 * n + 4e-6 * tp:.9f}")
    for n in (1000, 5000, 20000, 40000):
        rows.append(f"hash,gpu,{n},,{0.1 + 1.2e-4 * n:.9f}")
    fits = fit_models(read_measurements(_write(tmp_path, rows)))
    r = fits[("raster", "gpu")]
    assert r.model.a_ms == pytest.approx(0.5, abs=1e-6)
    assert r.model.coef["gaussians"] == pytest.approx(1e-5, rel=1e-4)
    assert r.model.coef["tile_pairs"] == pytest.approx(4e-6, rel=1e-4)
    assert r.r2 == pytest.approx(1.0) and r.rmse_ms < 1e-6
    assert set(fits[("hash", "gpu")].model.coef) == {"gaussians"}  # empty column: feature unused


def test_cpu_sort_gets_n_log_n(tmp_path):
    rows = [
        f"sort,cpu,{n},,{0.03 + 7.5e-6 * n * np.log2(n):.9f}" for n in (1000, 4000, 16000, 64000)
    ]
    f = fit_models(read_measurements(_write(tmp_path, rows)))[("sort", "cpu")]
    assert f.model.coef["gaussians_log2"] == pytest.approx(7.5e-6, rel=1e-3)


def test_too_few_rows_and_singular_fits_are_errors(tmp_path):
    with pytest.raises(UserError, match="hash on gpu: 2 row\\(s\\) for 2 coefficients"):
        fit_models(
            read_measurements(_write(tmp_path, ["hash,gpu,1000,,0.2", "hash,gpu,2000,,0.3"]))
        )
    rows = [f"raster,gpu,{n},{2 * n},{0.1 + n * 1e-5}" for n in (1000, 2000, 3000, 4000)]
    with pytest.raises(UserError, match="singular fit"):
        fit_models(read_measurements(_write(tmp_path, rows)))


@pytest.mark.parametrize(
    "header, row, message",
    [
        ("task,processor,gaussians", "hash,gpu,1", "missing column 'latency_ms'"),
        ("task,processor,splats,latency_ms", "hash,gpu,1,1", "unknown column"),
        ("task,processor,gaussians,latency_ms", "blend,gpu,1,1", "m.csv:2: unknown task 'blend'"),
        (
            "task,processor,gaussians,latency_ms",
            "hash,gpu,abc,1",
            "m.csv:2: column gaussians: 'abc' is not a number",
        ),
        ("task,processor,gaussians,latency_ms", "hash,gpu,-5,1", "must be a finite number >= 0"),
    ],
)
def test_bad_measurement_files(tmp_path, header, row, message):
    with pytest.raises(UserError, match=message):
        read_measurements(_write(tmp_path, [row], header))


def test_calibrate_cli_writes_a_loadable_profile(tmp_path, cli):
    rows = [f"hash,gpu,{n},,{0.2 + 2e-4 * n:.9f}" for n in (1000, 5000, 10000, 20000)]
    out = tmp_path / "phone.toml"
    code, stdout, _ = cli("calibrate", _write(tmp_path, rows), "--device", "my-phone", "--out", out)
    assert code == 0 and "hash.gpu" in stdout and "R^2" in stdout
    p = load_profile(out)
    assert p.name == "my-phone"
    assert p.model("hash", "gpu").predict_ms(gaussians=10_000) == pytest.approx(2.2)
    assert p.model("sort", "gpu") == load_profile("galaxy-s24").model("sort", "gpu")  # from --base


def test_calibrate_cli_bad_input_is_one_line(tmp_path, cli):
    code, _, err = cli(
        "calibrate", tmp_path / "missing.csv", "--device", "x", "--out", tmp_path / "x.toml"
    )
    assert code == 2 and err.count("\n") == 1 and "file not found" in err
    assert not (tmp_path / "x.toml").exists()
