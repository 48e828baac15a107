"""The paper's tables from sweep tables: vegasim's number, the paper's in the next column, the
difference, and a note where they disagree or measure different things.

Every table is long: its key columns (dataset, row, device, ...), then :data:`VALUE_COLUMNS`:
``metric``, ``vegasim`` (a mean over run seeds), ``ci95`` (the half-width of its 95% Student-t
interval, empty with one seed), ``n`` (the values it is the mean of), ``paper`` (empty where
the paper prints none), ``difference`` (``vegasim - paper``, only where both are numbers of the
same quantity) and ``note``. The notes are the rules of :func:`note_for`, fixed here and never
fitted to the numbers: an absolute PSNR is against a different reference than the paper's, a
frame rate more than 10% away disagrees, a gap of the opposite sign disagrees, and so on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..report.stats import estimate
from ..report.tables import BYTES_3DGS_PER_GAUSSIAN
from . import numbers as P

VALUE_COLUMNS = ("metric", "vegasim", "ci95", "n", "paper", "difference", "note")
VIDEO_FPS = 30.0
"""The presets are made at 30 frames per second (the stream's bitrate over this is bytes per
frame)."""

REFERENCE_NOTE = "vs the uncompressed Gaussians, not photographs (expect higher than the paper)"
LPIPS_NOTE = "vegasim: ΔE2000; paper: LPIPS (needs network weights): not comparable"
REDUCED_NOTE = "reduced scale (--quick): less work per frame than the paper's video"


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def note_for(metric: str, vegasim: float | None, paper: float | None, reduced: bool) -> str:
    """The note beside a number (module docstring); ``reduced``: a ``--quick`` run."""
    notes: list[str] = []
    if metric in ("psnr_db", "ssim"):
        notes.append(REFERENCE_NOTE)
    elif metric == "delta_e2000":
        notes.append(LPIPS_NOTE)
    if vegasim is None or paper is None:
        return "; ".join(notes + ([] if vegasim is not None else ["no finished run"]))
    d = vegasim - paper
    if metric.startswith("fps"):
        if abs(d) > 0.1 * abs(paper):
            notes.append(f"disagrees: {vegasim / paper:.2f}x the paper's")
        if reduced:
            notes.append(REDUCED_NOTE)
    elif metric == "compression_pct" and abs(d) > 0.5:
        notes.append(f"disagrees by {d:+.1f} points")
    elif metric in ("gap_db", "psnr_vs_base_db", "size_change_pct") and paper != 0:
        if vegasim * paper < 0:
            notes.append("disagrees: the opposite sign to the paper's")
        elif abs(d) > 0.5 * abs(paper):
            notes.append("disagrees: same sign, more than half the paper's size away")
    elif metric == "rank" and d != 0:
        notes.append("disagrees: another order")
    elif metric == "ratio_20k_5k" and abs(d) > 0.1 * paper:
        notes.append("disagrees: not proportional (a fixed cost per object or frame)")
    elif metric == "fps_min" and vegasim < paper:
        notes.append("disagrees: below the paper's 30 FPS")
    return "; ".join(notes)


def value_row(
    keys: Mapping[str, Any],
    metric: str,
    values: Sequence[Any],
    paper: float | None,
    reduced: bool,
    *,
    comparable: bool = True,
) -> dict[str, Any]:
    """One row: the mean and interval of ``values`` beside ``paper`` and their difference."""
    est = estimate([_num(v) for v in values])
    v = est.mean
    d = v - paper if comparable and v is not None and paper is not None else None
    return {
        **keys,
        "metric": metric,
        "vegasim": v,
        "ci95": est.half,
        "n": est.n,
        "paper": paper,
        "difference": d,
        "note": note_for(metric, v, paper if comparable else None, reduced),
    }


def _ok(df: Any) -> Any:
    return df[df["status"] == "ok"]


def _sel(df: Any, **kv: Any) -> Any:
    m = df["status"] == "ok"
    for k, v in kv.items():
        m &= df[k] == v
    return df[m]


def compression_pct(rows: Any) -> list[float]:
    """Compression against per-frame 3DGS (59 float32 per Gaussian) of each distinct stream."""
    out = []
    for _, r in rows.drop_duplicates("stream_hash").iterrows():
        rate, n = _num(r.get("stream_bitrate_mbps")), _num(r.get("gaussians"))
        if rate and n:
            out.append(100.0 * (1.0 - rate * 1e6 / 8 / VIDEO_FPS / (n * BYTES_3DGS_PER_GAUSSIAN)))
    return out


def table1(main: Mapping[str, Any], reduced: bool) -> list[dict[str, Any]]:
    """Table 1's Vega rows per dataset: Base (``all``) and Vega on each phone, CPU+GPU+NPU."""
    from .protocol import DEVICES, TARGET

    out: list[dict[str, Any]] = []
    for scene, df in main.items():
        ds = P.SCENES[scene]
        paper = P.TABLE1[ds]
        for label, policy, devices in (
            ("Vega (Base)", "all", DEVICES),
            ("Vega (S24)", "vega", DEVICES[:1]),
            ("Vega (S25)", "vega", DEVICES[1:]),
        ):
            p = paper[label]
            keys = {"dataset": ds, "scene": scene, "row": label}
            rows = _sel(df, **{"player.policy": policy, "device.config": TARGET})
            rows = rows[rows["device.name"].isin(devices)]
            if label == "Vega (Base)":
                out.append(
                    value_row(
                        keys,
                        "compression_pct",
                        compression_pct(rows),
                        p["compression_pct"],
                        reduced,
                    )
                )
            out.append(value_row(keys, "psnr_db", list(rows.psnr_mean), p["psnr_db"], reduced))
            out.append(value_row(keys, "ssim", list(rows.ssim_mean), p["ssim"], reduced))
            out.append(
                value_row(
                    keys,
                    "delta_e2000",
                    list(rows.delta_e2000_mean),
                    p["lpips"],
                    reduced,
                    comparable=False,
                )
            )
            for dev in devices:
                col = "fps_s24" if dev == DEVICES[0] else "fps_s25"
                fps = rows[rows["device.name"] == dev].fps
                out.append(value_row(keys, col, list(fps), p.get(col), reduced))
    return out


def table2(main: Mapping[str, Any], reduced: bool) -> list[dict[str, Any]]:
    """Table 2: Vega's PSNR (and its lowest frame rate) per phone and configuration."""
    from .protocol import CONFIGS, DEVICES

    out: list[dict[str, Any]] = []
    for scene, df in main.items():
        ds = P.SCENES[scene]
        for dev in DEVICES:
            for cfg in CONFIGS:
                rows = _sel(
                    df, **{"player.policy": "vega", "device.name": dev, "device.config": cfg}
                )
                keys = {"dataset": ds, "scene": scene, "device": dev, "config": cfg}
                out.append(
                    value_row(
                        keys, "psnr_db", list(rows.psnr_mean), P.TABLE2[ds][(dev, cfg)], reduced
                    )
                )
                fps = [_num(v) for v in rows.fps]
                low = (
                    [min(x for x in fps if x is not None)]
                    if any(x is not None for x in fps)
                    else []
                )
                # The paper: over 30 FPS in every configuration.
                out.append(value_row(keys, "fps_min", low, 30.0, reduced))
    return out


def fig11(ablation: Mapping[str, Any], reduced: bool) -> list[dict[str, Any]]:
    """Fig. 11: each rung's size per frame and test-camera PSNR; the change of size against
    the previous rung, PSNR against Base, Vega's compression (the numbers the text gives)."""
    from .protocol import RUNGS

    out: list[dict[str, Any]] = []
    for scene, df in ablation.items():
        ds = P.SCENES[scene]
        paper = P.FIG11[ds]
        size: dict[str, float | None] = {}
        psnr: dict[str, float | None] = {}
        for rung in RUNGS:
            rows = _sel(df, **{"player.stream": rung})
            rate = [_num(v) for v in rows.stream_bitrate_mbps]
            mb = [r / 8 / VIDEO_FPS for r in rate if r is not None]
            size[rung] = estimate(mb).mean
            psnr[rung] = estimate([_num(v) for v in rows.psnr_mean]).mean
            keys = {"dataset": ds, "scene": scene, "rung": rung}
            out.append(value_row(keys, "mb_per_frame", mb, None, reduced))
            out.append(value_row(keys, "psnr_db", list(rows.psnr_mean), None, reduced))
            if rung == "base":
                continue
            prev = RUNGS[RUNGS.index(rung) - 1]
            now, before = size[rung], size[prev]
            ch = [100.0 * (now / before - 1.0)] if now is not None and before else []
            out.append(
                value_row(keys, "size_change_pct", ch, paper[rung]["size_change_pct"], reduced)
            )
            q, q0 = psnr[rung], psnr["base"]
            gain = [q - q0] if q is not None and q0 is not None else []
            out.append(
                value_row(keys, "psnr_vs_base_db", gain, paper[rung]["psnr_vs_base_db"], reduced)
            )
            if rung == "vega":
                out.append(
                    value_row(
                        keys,
                        "compression_pct",
                        compression_pct(rows),
                        paper[rung]["compression_pct"],
                        reduced,
                    )
                )
    return out


def fig12(main: Mapping[str, Any], reduced: bool) -> list[dict[str, Any]]:
    """Fig. 12: Vega's and Random's PSNR at 30 FPS on each phone and their gap, the gap on
    pairs of runs with the same seed (one stream, the same jitter draws)."""
    from .protocol import DEVICES, TARGET

    out: list[dict[str, Any]] = []
    for scene, df in main.items():
        ds = P.SCENES[scene]
        for dev in DEVICES:
            keys = {"dataset": ds, "scene": scene, "device": dev}
            by: dict[str, dict[int, float | None]] = {}
            for pol in ("vega", "random"):
                rows = _sel(
                    df, **{"player.policy": pol, "device.name": dev, "device.config": TARGET}
                )
                by[pol] = {int(s): _num(v) for s, v in zip(rows.seed, rows.psnr_mean)}
                out.append(value_row(keys, f"psnr_{pol}_db", list(by[pol].values()), None, reduced))
            pairs = sorted(set(by["vega"]) & set(by["random"]))
            gaps = [
                by["vega"][s] - by["random"][s]  # type: ignore[operator]
                for s in pairs
                if by["vega"][s] is not None and by["random"][s] is not None
            ]
            out.append(value_row(keys, "gap_db", gaps, P.FIG12[ds][dev], reduced))
    return out


TILE_PAIRS_PER_GAUSSIAN = ((2 * 3 * math.sqrt(1.0 + 0.3) + 15) / 16) ** 2
"""Tiles a Gaussian of one pixel's screen standard deviation touches (:mod:`vegasim.tasks.
raster`'s estimate at σ = 1 px), for the render task of one object in Fig. 17."""


def task_ms(profile: Any, task: str, processor: str, n: int) -> float:
    """One object's latency of ``task`` for ``n`` Gaussians from the profile's model. The
    render task is the object's share of the frame's raster (its Gaussians and their tile
    pairs); the raster's per-frame setup and per-pixel terms are charged once per frame."""
    from ..soc.latency import n_log2_n

    m = profile.model(task, processor)
    if task == "raster":
        return m.coef.get("gaussians", 0.0) * n + m.coef.get("tile_pairs", 0.0) * (
            n * TILE_PAIRS_PER_GAUSSIAN
        )
    return m.predict_ms(gaussians=n, gaussians_log2=n_log2_n(n), objects=1)


def fig17(reduced: bool = False) -> list[dict[str, Any]]:
    """Fig. 17: each task's latency for one object of 5K and 20K Gaussians on each phone
    (MLP on the NPU, the others on the GPU), its rank (1: the slowest) and 20K over 5K."""
    from ..soc import load_profile
    from .protocol import DEVICES

    out: list[dict[str, Any]] = []
    for dev in DEVICES:
        prof = load_profile(dev)
        for n in P.FIG17_SIZES:
            ms = {t: task_ms(prof, t, p, n) for t, p in P.FIG17_PROCESSORS.items()}
            order = sorted(ms, key=lambda t: -ms[t])
            for t, p in P.FIG17_PROCESSORS.items():
                keys = {"device": dev, "task": t, "processor": p, "gaussians": n}
                out.append(value_row(keys, "latency_ms", [ms[t]], None, False))
                out.append(
                    value_row(keys, "rank", [order.index(t) + 1], float(P.FIG17_RANK[t]), False)
                )
        lo, hi = P.FIG17_SIZES
        for t, p in P.FIG17_PROCESSORS.items():
            r = task_ms(prof, t, p, hi) / task_ms(prof, t, p, lo)
            keys = {"device": dev, "task": t, "processor": p, "gaussians": f"{hi}/{lo}"}
            out.append(value_row(keys, "ratio_20k_5k", [r], P.FIG17_RATIO_20K_5K, False))
    return out
