"""Fit latency models from measurements: how a user with a real phone brings their numbers.

Input is a CSV with one row per measured task run::

    task,processor,gaussians,gaussians_log2,objects,tile_pairs,pixels,bytes,latency_ms
    hash,gpu,5000,,,,,,0.68

Feature columns are optional (any subset of :data:`vegasim.soc.latency.FEATURES`); a feature
enters a (task, processor) model when its column holds a non-zero value in that group's rows.
``gaussians_log2`` may be left empty and is then computed from ``gaussians`` for ``sort`` on
a CPU (a quicksort). Each model ``t = a + Σ b_k f_k`` is fitted by non-negative least squares
(latency cannot fall with more work, and the profile loader refuses negative coefficients);
a coefficient held at zero by that constraint is reported.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from .latency import FEATURES, LatencyModel, n_log2_n
from .profile import TASKS, DeviceProfile


@dataclass(frozen=True)
class Fit:
    """One fitted (task, processor) model and how well it fits."""

    model: LatencyModel
    n_rows: int
    r2: float
    rmse_ms: float
    max_abs_residual_ms: float
    clamped: tuple[str, ...]  # coefficients held at zero by the non-negativity constraint


def read_measurements(path: str | Path) -> list[dict[str, float | str]]:
    """Rows of a measurements CSV, validated (one-line UserError naming the file and row)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError("file not found", where=str(path)) from None
    except IsADirectoryError:
        raise UserError("is a folder, not a measurements CSV", where=str(path)) from None
    except UnicodeDecodeError:
        raise UserError("not a text file (expected a measurements CSV)", where=str(path)) from None
    if "\0" in text:
        raise UserError("not a text file (expected a measurements CSV)", where=str(path))
    reader = csv.DictReader(text.splitlines())
    cols = reader.fieldnames or []
    for need in ("task", "processor", "latency_ms"):
        if need not in cols:
            raise UserError(
                f"missing column {need!r} (have: {', '.join(cols) or 'none'})", where=str(path)
            )
    unknown = [
        c for c in cols if c not in FEATURES and c not in ("task", "processor", "latency_ms")
    ]
    if unknown:
        raise UserError(
            f"unknown column(s) {', '.join(unknown)}; features: {', '.join(FEATURES)}",
            where=str(path),
        )
    rows = []
    for i, r in enumerate(reader, start=2):
        where = f"{path}:{i}"
        if r["task"] not in TASKS:
            raise UserError(f"unknown task {r['task']!r}; known: {', '.join(TASKS)}", where=where)
        row: dict[str, float | str] = {"task": r["task"], "processor": r["processor"]}
        for c in cols:
            if c in ("task", "processor"):
                continue
            v = (r[c] or "").strip()
            if v == "" and c != "latency_ms":
                continue
            try:
                x = float(v)
            except ValueError:
                raise UserError(f"column {c}: {v!r} is not a number", where=where) from None
            if not math.isfinite(x) or x < 0:
                raise UserError(f"column {c}: {v!r} must be a finite number >= 0", where=where)
            row[c] = x
        if (
            r["task"] == "sort"
            and "gaussians_log2" not in row
            and "gaussians" in row
            and r["processor"].startswith("cpu")
        ):
            row["gaussians_log2"] = n_log2_n(float(row["gaussians"]))
        rows.append(row)
    if not rows:
        raise UserError("no measurement rows", where=str(path))
    return rows


def fit_models(
    rows: Iterable[Mapping[str, float | str]], where: str = "measurements"
) -> dict[tuple[str, str], Fit]:
    """Fit one model per (task, processor) group; too few rows or a singular design is a
    UserError naming the group."""
    from scipy.optimize import nnls

    groups: dict[tuple[str, str], list[Mapping[str, float | str]]] = {}
    for r in rows:
        groups.setdefault((str(r["task"]), str(r["processor"])), []).append(r)
    fits = {}
    for (task, proc), grp in sorted(groups.items()):
        feats = [f for f in FEATURES if any(float(r.get(f, 0.0)) != 0.0 for r in grp)]
        n_coef = 1 + len(feats)
        name = f"{task} on {proc}"
        if len(grp) < n_coef + 1:
            raise UserError(
                f"{name}: {len(grp)} row(s) for {n_coef} coefficients (a, {', '.join(feats) or 'no features'}); need at least {n_coef + 1}",
                where=where,
            )
        x = np.array([[1.0] + [float(r.get(f, 0.0)) for f in feats] for r in grp])
        y = np.array([float(r["latency_ms"]) for r in grp])
        if np.linalg.matrix_rank(x) < n_coef:
            raise UserError(
                f"{name}: singular fit: the columns a, {', '.join(feats)} are linearly dependent in these rows (vary each feature independently)",
                where=where,
            )
        # Scale columns so that nnls is well conditioned whatever the feature magnitudes.
        scale = np.abs(x).max(axis=0)
        coef, _ = nnls(x / scale, y)
        coef = coef / scale
        pred = x @ coef
        resid = y - pred
        ss_tot = float(((y - y.mean()) ** 2).sum())
        r2 = 1.0 - float((resid**2).sum()) / ss_tot if ss_tot > 0 else 1.0
        clamped = tuple(n for n, c in zip(["a_ms", *feats], coef) if c == 0.0)
        model = LatencyModel(
            float(coef[0]),
            {f: float(c) for f, c in zip(feats, coef[1:])},
            task=task,
            processor=proc,
        )
        fits[(task, proc)] = Fit(
            model,
            len(grp),
            r2,
            float(np.sqrt((resid**2).mean())),
            float(np.abs(resid).max()),
            clamped,
        )
    return fits


def profile_toml(
    name: str, base: DeviceProfile, fits: Mapping[tuple[str, str], Fit], source: str
) -> str:
    """A profile TOML: ``base``'s processors, thermal model and models, with the fitted
    models replacing (or adding to) its own. Each fitted number carries its provenance."""
    import tomli_w

    procs = {n: p.model_dump() for n, p in base.processors.items()}
    for _task, proc in fits:
        if proc not in procs:
            raise UserError(
                f"processor {proc!r} is not in the base profile {base.name!r} (it has: {', '.join(procs)})",
                where=source,
            )
    tasks: dict[str, dict[str, dict[str, float]]] = {}
    for (task, proc), m in base.models.items():
        tasks.setdefault(task, {})[proc] = {"a_ms": m.a_ms, **m.coef}
    for (task, proc), f in fits.items():
        tasks.setdefault(task, {})[proc] = {"a_ms": f.model.a_ms, **f.model.coef}
    body = tomli_w.dumps(
        {
            "name": name,
            "description": f"fitted from {Path(source).name}; other models from {base.name}",
            "processors": procs,
            "thermal": base.thermal.model_dump(),
            "tasks": tasks,
        }
    )
    lines = [
        f"# Device profile {name!r}, written by `vegasim calibrate {Path(source).name}`.",
        f"# Processors, thermal model and unfitted tasks come from {base.name!r} ({base.source}).",
        "# Fitted models (non-negative least squares):",
    ]
    for (task, proc), f in sorted(fits.items()):
        lines.append(
            f"#   {task}.{proc}: {f.n_rows} rows, R^2 = {f.r2:.4f}, RMSE = {f.rmse_ms:.4g} ms"
            + (f", held at 0: {', '.join(f.clamped)}" if f.clamped else "")
        )
    return "\n".join(lines) + "\n" + body
