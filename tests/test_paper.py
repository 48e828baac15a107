"""vegasim paper: the tables' structure, the paper's numbers in the paper column (from the
paper's own tables, typed here again), differences that are the arithmetic, notes where they
disagree; a tiny grid through the paper's code path; bad input is one line; the full --quick
run behind the slow marker."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from vegasim.paper import QUICK, Settings, run_paper
from vegasim.paper import tables as T
from vegasim.paper.page import markdown_table
from vegasim.paper.protocol import MAIN_POINTS, RUNGS

VALUES = ["metric", "vegasim", "ci95", "n", "paper", "difference", "note"]


def _main_table(psnr=lambda pol, dev, cfg, seed: 30.0) -> pd.DataFrame:
    """A main sweep's table as the sweep writes it (only the columns the tables read)."""
    rows = []
    for pol, cfg in MAIN_POINTS:
        for dev in ("galaxy-s24", "galaxy-s25"):
            for seed in (0, 1):
                rows.append(
                    {
                        "player.policy": pol,
                        "device.config": cfg,
                        "device.name": dev,
                        "seed": seed,
                        "status": "ok",
                        "psnr_mean": psnr(pol, dev, cfg, seed),
                        "ssim_mean": 0.95,
                        "delta_e2000_mean": 1.5,
                        "fps": 10.0 if pol == "all" else 31.0,
                        "stream_hash": "s",
                        "stream_bitrate_mbps": 8 * 30 * 0.01,  # 0.01 MB per frame
                        "gaussians": 1000,
                    }
                )
    return pd.DataFrame(rows)


def _check_arithmetic(rows):
    for r in rows:
        assert list(r)[-len(VALUES) :] == VALUES
        if r["vegasim"] is not None and r["paper"] is not None and r["difference"] is not None:
            assert r["difference"] == pytest.approx(r["vegasim"] - r["paper"])


def test_table1_paper_numbers_in_the_paper_column():
    rows = T.table1({"kitchen": _main_table()}, reduced=True)
    _check_arithmetic(rows)
    by = {(r["row"], r["metric"]): r for r in rows}
    assert (
        by["Vega (Base)", "psnr_db"]["paper"] == 30.19
        and by["Vega (S24)", "ssim"]["paper"] == 0.913
    )
    assert (
        by["Vega (Base)", "fps_s24"]["paper"] == 10.1
        and by["Vega (Base)", "fps_s25"]["paper"] == 17.3
    )
    assert by["Vega (S25)", "fps_s25"]["paper"] == 31.4 and ("Vega (S25)", "fps_s24") not in by
    assert by["Vega (Base)", "psnr_db"]["difference"] == pytest.approx(30.0 - 30.19)
    assert by["Vega (Base)", "fps_s24"]["difference"] == pytest.approx(10.0 - 10.1)
    # 0.01 MB per frame against 1000 Gaussians of 236 bytes.
    assert by["Vega (Base)", "compression_pct"]["vegasim"] == pytest.approx(100 * (1 - 1e4 / 236e3))
    de = by["Vega (S24)", "delta_e2000"]
    assert de["paper"] == 0.159 and de["difference"] is None and "not comparable" in de["note"]
    assert all(r["dataset"] == "flame_steak" for r in rows)
    assert "--quick" in by["Vega (S24)", "fps_s24"]["note"]


def test_table2_and_fig12_pair_seeds_and_flag_disagreement():
    def psnr(pol, dev, cfg, seed):
        return {"vega": 29.0, "random": 29.5, "all": 31.0}[pol] + seed + (cfg == "cpu") * -2

    main = {"court": _main_table(psnr)}
    t2 = T.table2(main, reduced=False)
    _check_arithmetic(t2)
    cpu = next(
        r
        for r in t2
        if r["config"] == "cpu" and r["device"] == "galaxy-s25" and r["metric"] == "psnr_db"
    )
    assert cpu["paper"] == 18.81 and cpu["vegasim"] == pytest.approx(27.5) and cpu["n"] == 2
    assert cpu["ci95"] == pytest.approx(12.706 * 0.5, rel=1e-3)  # t(0.975, 1) · s / √2
    low = next(r for r in t2 if r["metric"] == "fps_min")
    assert low["paper"] == 30.0 and low["vegasim"] == 31.0 and "disagrees" not in low["note"]
    f12 = T.fig12(main, reduced=False)
    _check_arithmetic(f12)
    gap = next(r for r in f12 if r["metric"] == "gap_db" and r["device"] == "galaxy-s24")
    # vega − random on each seed is −0.5 exactly: a zero-width interval, opposite to the paper.
    assert gap["vegasim"] == pytest.approx(-0.5) and gap["ci95"] == pytest.approx(0.0)
    assert gap["paper"] == 1.23 and gap["difference"] == pytest.approx(-0.5 - 1.23)
    assert "opposite sign" in gap["note"]


def test_fig11_changes_against_the_previous_rung():
    sizes = {"base": 0.4, "big": 0.2, "tiny": 0.05, "vega": 0.01}  # MB per frame
    psnr = {"base": 30.0, "big": 31.0, "tiny": 30.5, "vega": 31.2}
    df = pd.DataFrame(
        [
            {
                "player.stream": g,
                "status": "ok",
                "stream_bitrate_mbps": sizes[g] * 8 * 30,
                "psnr_mean": psnr[g],
                "stream_hash": g,
                "gaussians": 1000,
            }
            for g in RUNGS
        ]
    )
    rows = T.fig11({"kitchen": df}, reduced=True)
    _check_arithmetic(rows)
    by = {(r["rung"], r["metric"]): r for r in rows}
    assert by["big", "size_change_pct"]["vegasim"] == pytest.approx(-50.0)
    assert by["big", "size_change_pct"]["paper"] == -39.87
    assert by["tiny", "size_change_pct"]["vegasim"] == pytest.approx(-75.0)
    assert by["vega", "psnr_vs_base_db"]["vegasim"] == pytest.approx(1.2)
    assert (
        by["vega", "psnr_vs_base_db"]["paper"] == 1.00
        and by["vega", "compression_pct"]["paper"] == 98.1
    )
    assert by["tiny", "psnr_vs_base_db"]["paper"] == 0.49 and ("base", "size_change_pct") not in by
    assert (
        by["base", "mb_per_frame"]["vegasim"] == pytest.approx(0.4)
        and by["base", "mb_per_frame"]["paper"] is None
    )


def test_fig17_from_the_latency_models():
    from vegasim.soc import load_profile

    rows = T.fig17()
    _check_arithmetic(rows)
    s24 = load_profile("galaxy-s24")
    hash5k = next(
        r
        for r in rows
        if (r["device"], r["task"], r["gaussians"], r["metric"])
        == ("galaxy-s24", "hash", 5000, "latency_ms")
    )
    m = s24.model("hash", "gpu")
    assert hash5k["vegasim"] == pytest.approx(m.a_ms + m.coef["gaussians"] * 5000)
    ranks = [r for r in rows if r["metric"] == "rank"]
    assert {r["paper"] for r in ranks if r["task"] == "hash"} == {1.0}
    assert all(r["vegasim"] in (1, 2, 3, 4) for r in ranks)
    ratio = [r for r in rows if r["metric"] == "ratio_20k_5k"]
    assert len(ratio) == 8 and all(r["paper"] == 4.0 for r in ratio)


def test_markdown_puts_the_paper_beside_vegasim():
    rows = T.table1({"kitchen": _main_table()}, reduced=False)
    md = markdown_table(rows)
    head = md.splitlines()[0]
    assert head.split("|")[4:9] == [" metric ", " vegasim ", " paper ", " difference ", " note "]
    line = next(ln for ln in md.splitlines() if "Vega (Base) | psnr_db" in ln)
    cells = [c.strip() for c in line.split("|")]
    assert cells[5:8] == ["30.00 ± 0.00", "30.19", "-0.19"]


def test_bad_scene_and_folder_are_one_line(cli, tmp_path):
    code, _, err = cli("paper", "--quick", "--scenes", "kitchen,nope", "--out", tmp_path / "p")
    assert code == 2 and "--scenes: unknown scene 'nope' (scenes: kitchen, court)" in err
    (tmp_path / "mine.txt").write_text("x")
    code, _, err = cli("paper", "--quick", "--out", tmp_path)
    assert code == 2 and "holds mine.txt" in err and err.count("\n") == 1
    assert (tmp_path / "mine.txt").read_text() == "x"


def test_a_tiny_grid_through_the_paper_code_path(tmp_path):
    """The whole path (sweeps, tables, page, CSVs, figures) on a tiny quickstart standing in
    for the kitchen, in process."""
    from test_sweep import TINY

    over = {**TINY, "scene.frames": 3, "render.width": 64, "render.height": 36}
    over.update({"output.fresh_every": 0, "output.trace": False})  # less to compute and write
    tiny = Settings("tiny", seeds=2, overrides={"kitchen": over}, reduced=("tiny",))
    res = run_paper(
        tmp_path / "p",
        settings=tiny,
        scenes=("kitchen",),
        scenarios={"kitchen": "quickstart-testcam"},
        extra_overrides={"player.safety_margin": 0.1},
        in_process=True,
    )
    assert res.failed == 0 and res.runs == len(MAIN_POINTS) * 2 * 2 + len(RUNGS)
    for name, path in res.csvs.items():
        df = pd.read_csv(path)
        assert list(df.columns[-len(VALUES) :]) == VALUES, name
        both = df.dropna(subset=["vegasim", "paper", "difference"])
        assert ((both.vegasim - both.paper - both.difference).abs() < 1e-9).all(), name
    t1 = pd.read_csv(res.csvs["table1"])
    assert t1.vegasim.notna().all() and set(t1.row) == {"Vega (Base)", "Vega (S24)", "Vega (S25)"}
    md = res.markdown.read_text()
    assert "Table 1" in md and "Fig. 17" in md and "machine:" in md and "- tiny" in md
    assert "(--set): player.safety_margin=0.1" in md
    assert all(p.stat().st_size > 1000 for p in res.figures)
    again = run_paper(
        tmp_path / "p",
        settings=tiny,
        scenes=("kitchen",),
        scenarios={"kitchen": "quickstart-testcam"},
        extra_overrides={"player.safety_margin": 0.1},
        in_process=True,
    )
    assert again.runs == 0 and again.reused == res.runs
    assert all(
        math.isfinite(r["vegasim"]) for r in again.tables["fig12"] if r["vegasim"] is not None
    )


@pytest.mark.slow
def test_quick_runs_end_to_end(cli, tmp_path):
    code, out, err = cli("paper", "--quick", "--out", tmp_path, "--no-progress")
    assert code == 0, err
    assert "reduces:" in out and all(r[:20] in out for r in QUICK.reduced)
    for name in ("table1", "table2", "fig11", "fig12", "fig17"):
        assert (tmp_path / f"{name}.csv").is_file()
    md = (tmp_path / "paper.md").read_text()
    assert f"command: `vegasim paper --quick --out {tmp_path}`" in md
    assert len(list((tmp_path / "figures").glob("*.png"))) == 3
