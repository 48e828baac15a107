"""The sweep's table: ``DIR/results.parquet`` and ``DIR/results.csv``, one row per cell.

Columns, in this order:

* every grid key, named by its dotted path (``player.policy``, ``device.name``, ...) and
  holding the value the scenario resolved it to (the key's own type; tables and arrays as
  JSON text), the run's ``seed`` last among them;
* ``cell`` (the run directory's name: the cell's name, or ``vegasim compare``'s), ``run_dir`` (relative to DIR), ``status`` (``ok`` or
  ``failed``) and ``error`` (the failure in one line, empty when ``ok``);
* every scalar of the run's summary.json, nested tables flattened with dots
  (``utilisation.cpu``, ``energy_j.gpu``, ``wall.wall_total_s``); arrays and ``object_names``
  (the stream's labels, not a result) are left out (they are in summary.json). A failed row
  leaves them empty.

Rows are in grid order (the product of the axes as given), whatever order the cells finished
in, so the same grid gives the same table on any number of workers: every column but the
``wall.*`` ones (host time) is identical. Both files are written under temporary names and
renamed into place.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .grid import Cell

FIXED = ("cell", "run_dir", "status", "error")
LEFT_OUT = ("object_names",)
WALL_PREFIX = "wall."


def flatten_summary(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every scalar of a summary, nested tables joined with dots; arrays and
    :data:`LEFT_OUT` left out."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        name = f"{prefix}{k}"
        if name in LEFT_OUT:
            continue
        if isinstance(v, Mapping):
            out.update(flatten_summary(v, f"{name}."))
        elif v is None or isinstance(v, (str, int, float, bool)):
            out[name] = v
    return out


def _cell_value(v: Any) -> Any:
    if isinstance(v, (dict, list, tuple)):
        return json.dumps(v, sort_keys=True)
    return v


def make_row(cell: Cell, out: Path, run_dir: Path, result: Mapping[str, Any]) -> dict[str, Any]:
    """One row of the table (module docstring)."""
    row: dict[str, Any] = {k: _cell_value(v) for k, v in cell.values}
    try:
        rel = run_dir.resolve().relative_to(out.resolve()).as_posix()
    except ValueError:
        rel = str(run_dir)
    row.update(
        {
            "cell": run_dir.name,
            "run_dir": rel,
            "status": result.get("status", "failed"),
            "error": result.get("error") or "",
        }
    )
    for k, v in flatten_summary(result.get("summary") or {}).items():
        row.setdefault(k, v)
    return row


def table(rows: Sequence[tuple[int, dict[str, Any]]], keys: Sequence[str]):  # -> pandas.DataFrame
    """The rows (``(grid index, row)``) as a DataFrame in grid order, columns as documented."""
    import pandas as pd

    ordered = [r for _, r in sorted(rows, key=lambda ir: ir[0])]
    cols: list[str] = list(keys) + list(FIXED)
    for r in ordered:
        cols += [c for c in r if c not in cols]
    return pd.DataFrame([{c: r.get(c) for c in cols} for r in ordered], columns=cols)


def write_results(df, out: Path) -> tuple[Path, Path]:  # df: pandas.DataFrame
    """``results.parquet`` and ``results.csv`` in ``out`` (temporary names, then renames)."""
    from ..outdir import write_file

    parquet, csv = out / "results.parquet", out / "results.csv"
    write_file(parquet, df.to_parquet(None, index=False, engine="pyarrow"), what="sweep table")
    write_file(csv, df.to_csv(index=False, lineterminator="\n"), what="sweep table")
    return parquet, csv


def comparable(df):  # -> pandas.DataFrame
    """The table without its host-time columns (what must agree across worker counts)."""
    return df[[c for c in df.columns if not c.startswith(WALL_PREFIX)]]
