"""The comparison report of an existing sweep: ``vegasim report DIR``.

Reads ``DIR/results.parquet`` and hands the finished runs to
:func:`vegasim.report.compare.build_report`, which writes ``DIR/report.html``,
``DIR/report.md`` and ``DIR/figures/``. The report groups runs by (policy, device,
configuration) and treats seeds and viewpoint traces as replicates, so every other grid key
that varies (``player.target_fps``, ``encoder.dyn_threshold``, ...) joins the policy's label
(``vega target_fps=60``): no two different settings are ever averaged as if they were
replicates. Failed rows are left out and counted in the report's introduction.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import UserError

REPLICATE_KEYS = ("seed", "scene.seed", "encoder.seed", "viewpoint.trace", "viewpoint.generator")
CELL_KEYS = ("player.policy", "device.name", "device.config")


def grid_keys(df: Any) -> list[str]:
    """The grid's keys: the columns before ``cell``."""
    cols = list(df.columns)
    return cols[: cols.index("cell")] if "cell" in cols else []


def _label(key: str, value: Any) -> str:
    return f"{key.rsplit('.', 1)[-1]}={value}"


def labels_of(row: Any, keys: Sequence[str]) -> dict[str, Any]:
    """What the report calls one row's run (module docstring)."""
    extra = [_label(k, row[k]) for k in keys if k not in CELL_KEYS and k not in REPLICATE_KEYS]
    trace = " ".join(
        str(row[k]) for k in ("viewpoint.trace", "viewpoint.generator") if k in keys and row[k]
    )
    policy = (
        str(row["policy"])
        if "policy" in row and isinstance(row["policy"], str)
        else str(row["player.policy"])
    )
    return {
        "policy": " ".join([policy, *extra]),
        "device": Path(str(row["device"])).stem,
        "config": str(row["config"]),
        "seed": int(row["seed"]),
        "trace": Path(trace).stem if trace else "",
    }


def report_sweep(
    out: str | Path,
    *,
    policies: Sequence[str] = (),
    reference: str | None = None,
    gantt_frames: int = 4,
    show_frames: Sequence[int] | None = None,
):  # -> ReportResult
    """Write the report of the sweep in ``out`` (module docstring)."""
    import pandas as pd

    from ..report.compare import build_report

    out = Path(out)
    table = out / "results.parquet"
    if not table.is_file():
        raise UserError(
            "no results.parquet here (run vegasim sweep with --out here first)", where=str(out)
        )
    try:
        df = pd.read_parquet(table)
    except Exception as e:  # noqa: BLE001 - a damaged table is a user-facing problem
        raise UserError(
            f"results.parquet cannot be read ({type(e).__name__}: {e})", where=str(out)
        ) from None
    if "status" not in df.columns or "run_dir" not in df.columns:
        raise UserError(
            "results.parquet is not a sweep's table (no status or run_dir column)", where=str(table)
        )
    keys = grid_keys(df)
    ok = df[df.status == "ok"]
    if policies:
        known = sorted(set(ok.policy))
        bad = [p for p in policies if p not in known]
        if bad:
            raise UserError(
                f"policy {bad[0]!r} has no finished run here (policies: {', '.join(known)})",
                where="--policies",
            )
        ok = ok[ok.policy.isin(list(policies))]
    if ok.empty:
        raise UserError("no finished run to report on", where=str(table))
    labels = [labels_of(r, keys) for _, r in ok.iterrows()]
    if reference is not None and reference not in {lb["policy"] for lb in labels}:
        raise UserError(
            f"policy {reference!r} is not in the report (policies: "
            f"{', '.join(dict.fromkeys(lb['policy'] for lb in labels))})",
            where="--reference",
        )
    failed = int((df.status != "ok").sum())
    about = f"From the sweep in {out}: {len(ok)} finished run(s)" + (
        f"; {failed} failed run(s) left out (results.csv says why)." if failed else "."
    )
    return build_report(
        [out / d for d in ok.run_dir],
        out,
        labels=labels,
        about=about,
        gantt_frames=gantt_frames,
        show_frames=show_frames,
        reference=reference,
    )
