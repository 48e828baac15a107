"""A sweep's grid: its axes, its cells and each cell's validated scenario.

An axis is one scenario key and its values (``--grid player.policy=vega,random``), or several
keys that vary together (a grid file's ``[[zip]]``: ``player.policy`` with its
``player.policy_params``). The cells are the product of the axes in the order given, with the
seeds (``--seeds N``: the scenario's seed, +1, ...) as the last axis. The seeds are the run's
alone by default (``--vary-seeds run``: every replicate plays one stream), and the scene's and
the encoder's seeds are pinned to the scenario's unless an axis or ``--set`` varies them;
``--vary-seeds stream`` varies the encoder's seed with the run's, ``scene`` all three.

Every value is parsed as ``--set`` parses one (TOML when it parses, else a bare string) and
checked with the key's own type by the scenario loader, then every cell's names (policy and
its knobs, device, configuration, bandwidth trace, stream) are checked as a run checks them:
a bad value is one :class:`~vegasim.errors.UserError` naming the axis and the value before
anything runs.

A grid file (``--grid-file GRID.toml``)::

    seeds = 3                          # optional, as --seeds
    vary_seeds = "run"                 # optional, as --vary-seeds: run, stream or scene
    [set]                              # fixed overrides, as --set
    "scene.frames" = 60
    [axes]                             # one axis per key
    "device.name" = ["galaxy-s24", "galaxy-s25"]
    "device.config" = ["cpu", "cpu+gpu+npu"]
    [[zip]]                            # keys that vary together, one value of each per point
    "player.policy" = ["vega", "critical"]
    "player.policy_params" = [{}, {error_weight = 1.0}]

Keys may be quoted (``"player.policy"``) or dotted (``player.policy``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError
from ..scenario import Scenario, find_scenario, load_scenario, parse_override

SEED = "seed"
SEED_STAGES = {
    "run": (SEED,),
    "stream": (SEED, "encoder.seed"),
    "scene": (SEED, "encoder.seed", "scene.seed"),
}
"""What ``--seeds N`` varies: the run only (replicates on one stream, what a policy comparison
needs), the stream too (a new encode per seed), or the scene as well."""


@dataclass(frozen=True)
class Axis:
    """Keys that vary together and their values, one tuple (a value per key) per point."""

    keys: tuple[str, ...]
    points: tuple[tuple[Any, ...], ...]
    where: str
    """Where the axis was given (``--grid player.policy``, ``GRID.toml: [[zip]] 1``)."""


@dataclass(frozen=True)
class Cell:
    """One run of the sweep: the value of every grid key (seed last), in axis order."""

    index: int
    values: tuple[tuple[str, Any], ...]

    def overrides(self) -> dict[str, Any]:
        return dict(self.values)

    @property
    def seed(self) -> int:
        return int(dict(self.values)[SEED])

    @property
    def key(self) -> str:
        """A hash of the cell's values: the same cell in any grid that holds it."""
        blob = json.dumps(sorted(self.values, key=lambda kv: kv[0]), sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]

    @property
    def name(self) -> str:
        """The run directory's name: the values, readable, then the key (unique in any grid)."""
        parts = []
        for k, v in self.values:
            text = (
                f"s{v}"
                if k == SEED
                else (Path(v).stem if isinstance(v, str) and "/" in v else _label(v))
            )
            parts.append(re.sub(r"[^A-Za-z0-9+.=_-]+", "_", text).strip("_")[:40] or "x")
        return "-".join(parts + [self.key])


def _label(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v, sort_keys=True, separators=(",", "="))


@dataclass(frozen=True)
class Grid:
    """The validated grid: the base scenario, the axes, every cell and its scenario."""

    scenario_path: Path
    base: Scenario
    overrides: dict[str, Any]
    axes: tuple[Axis, ...]
    cells: tuple[Cell, ...]
    scenarios: tuple[Scenario, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        """Every grid key in axis order, the seed last."""
        return tuple(k for a in self.axes for k in a.keys)

    def describe(self) -> dict[str, Any]:
        """The grid as plain data (DIR/sweep.json)."""
        return {
            "scenario": str(self.scenario_path),
            "overrides": self.overrides,
            "axes": [
                {"keys": list(a.keys), "points": [list(p) for p in a.points]} for a in self.axes
            ],
            "cells": len(self.cells),
        }


# -- parsing -----------------------------------------------------------------------------
def split_values(text: str) -> list[str]:
    """``vega,random`` -> ``["vega", "random"]``; commas inside ``[]``, ``{}`` or quotes do
    not split (``player.policy_params={a = 1, b = 2},{}``)."""
    out: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def parse_axis(text: str) -> Axis:
    """``KEY=V1,V2,...`` from the command line (each value read as ``--set`` reads one; an
    empty one is the empty string, e.g. ``viewpoint.trace=,walk.csv``: the scenario's own
    trace, then a file)."""
    if "=" not in text:
        raise UserError(f"expected KEY=V1,V2,..., got {text!r}", where="--grid")
    key, raw = text.split("=", 1)
    key = key.strip()
    where = f"--grid {key}"
    if not key:
        raise UserError(f"expected KEY=V1,V2,..., got {text!r}", where="--grid")
    return Axis((key,), tuple((parse_override(f"{key}={p}")[1],) for p in split_values(raw)), where)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"player": {"policy": [...]}}`` -> ``{"player.policy": [...]}`` (lists are leaves)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def read_grid_file(path: str | Path) -> tuple[list[Axis], dict[str, Any], int | None, str | None]:
    """A grid file's axes, fixed overrides, seed count and seed stage (module docstring)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise UserError("file not found", where=str(p)) from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"not valid TOML ({e})", where=str(p)) from None
    except (UnicodeDecodeError, IsADirectoryError):
        raise UserError("not a TOML text file", where=str(p)) from None
    unknown = sorted(set(data) - {"seeds", "vary_seeds", "set", "axes", "zip"})
    if unknown:
        raise UserError(
            f"unknown key {unknown[0]!r} (expected seeds, vary_seeds, [set], [axes], [[zip]])",
            where=str(p),
        )
    vary = data.get("vary_seeds")
    if vary is not None and vary not in SEED_STAGES:
        raise UserError(
            f"expected one of {', '.join(SEED_STAGES)} (got {vary!r})", where=f"{p}: vary_seeds"
        )
    seeds = data.get("seeds")
    if seeds is not None and (not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1):
        raise UserError(f"seeds must be a positive integer (got {seeds!r})", where=f"{p}: seeds")
    fixed = _flatten(data.get("set", {})) if isinstance(data.get("set", {}), Mapping) else None
    if fixed is None:
        raise UserError("[set] must be a table of KEY = VALUE", where=f"{p}: set")
    axes: list[Axis] = []
    if not isinstance(data.get("axes", {}), Mapping):
        raise UserError("[axes] must be a table of KEY = [VALUES]", where=f"{p}: axes")
    for key, values in _flatten(data.get("axes", {})).items():
        if not isinstance(values, list) or not values:
            raise UserError(
                f"must be a non-empty array of values (got {values!r})", where=f"{p}: axes.{key}"
            )
        axes.append(Axis((key,), tuple((v,) for v in values), f"{p}: axes.{key}"))
    zips = data.get("zip", [])
    if not isinstance(zips, list) or not all(isinstance(z, Mapping) for z in zips):
        raise UserError("zip must be an array of tables ([[zip]])", where=f"{p}: zip")
    for j, z in enumerate(zips, 1):
        where = f"{p}: [[zip]] {j}"
        flat = _flatten(z)
        if not flat:
            raise UserError("is empty", where=where)
        lengths = {k: len(v) if isinstance(v, list) else -1 for k, v in flat.items()}
        bad = [k for k, n in lengths.items() if n < 1]
        if bad:
            raise UserError(f"{bad[0]} must be a non-empty array of values", where=where)
        if len(set(lengths.values())) > 1:
            desc = ", ".join(f"{k} has {n}" for k, n in lengths.items())
            raise UserError(f"zipped keys need as many values each ({desc})", where=where)
        keys = tuple(flat)
        axes.append(Axis(keys, tuple(zip(*(flat[k] for k in keys))), where))
    return axes, fixed, seeds, vary


# -- validation --------------------------------------------------------------------------
def _inner(e: UserError) -> str:
    text = str(e)
    return text[len(e.where) + 2 :] if e.where and text.startswith(f"{e.where}: ") else text


def _check_names(sc: Scenario) -> None:
    from ..player import check_names

    check_names(sc)


def build_grid(
    scenario: str | Path,
    *,
    axes: Sequence[Axis] = (),
    overrides: Mapping[str, Any] | None = None,
    seeds: int = 1,
    vary_seeds: str = "run",
) -> Grid:
    """Validate the axes' values and every cell (module docstring); the cells in axis order."""
    path = find_scenario(scenario).resolve()
    fixed = dict(overrides or {})
    base = load_scenario(path, fixed)
    axes = list(axes)
    seen: dict[str, str] = {}
    for a in axes:
        for k in a.keys:
            if k in seen:
                raise UserError(f"the key is in two axes ({seen[k]} and {a.where})", where=k)
            seen[k] = a.where
    if seeds < 1:
        raise UserError("must be at least 1", where="--seeds")
    if vary_seeds not in SEED_STAGES:
        raise UserError(
            f"expected one of {', '.join(SEED_STAGES)}, got {vary_seeds!r}", where="--vary-seeds"
        )
    if SEED in seen and seeds > 1:
        raise UserError("seed is a grid axis: leave --seeds at 1", where="--seeds")
    if SEED not in seen:
        keys = SEED_STAGES[vary_seeds]
        clash = [k for k in keys if k in seen]
        if clash:
            raise UserError(
                f"{clash[0]} is a grid axis: --vary-seeds {vary_seeds} would vary it too",
                where="--vary-seeds",
            )
        axes.append(
            Axis(keys, tuple((base.seed + i,) * len(keys) for i in range(seeds)), "--seeds")
        )
    # The scene's and the encoder's seeds stay what the base scenario says unless an axis or
    # --set varies them: replicates of the run then share one stream.
    varied = {k for a in axes for k in a.keys}
    pins = {"scene.seed": base.scene_seed, "encoder.seed": base.encoder_seed}
    fixed.update({k: v for k, v in pins.items() if k not in varied and k not in fixed})
    # Each value alone first, so that a bad one is named with its axis.
    checked: set[tuple] = set()
    for a in axes:
        for point in a.points:
            over = dict(zip(a.keys, point))
            try:
                sc = load_scenario(path, {**fixed, **over})
                ident = _names_ident(sc)
                if ident not in checked:
                    _check_names(sc)
                    checked.add(ident)
            except UserError as e:
                shown = point[0] if len(point) == 1 else point
                raise UserError(
                    f"value {shown!r} is not valid: {_inner(e)}", where=a.where
                ) from None
    cells, scenarios = [], []
    for i, combo in enumerate(itertools.product(*(a.points for a in axes))):
        values = tuple((k, v) for a, point in zip(axes, combo) for k, v in zip(a.keys, point))
        cell = Cell(i, values)
        try:
            sc = load_scenario(path, {**fixed, **cell.overrides()})
            ident = _names_ident(sc)
            if ident not in checked:
                _check_names(sc)
                checked.add(ident)
        except UserError as e:
            raise UserError(
                f"cell {_describe(values)} is not valid: {_inner(e)}", where="--grid"
            ) from None
        cells.append(Cell(i, tuple((k, _resolved(sc, k, v)) for k, v in values)))
        scenarios.append(sc)
    names = [c.name for c in cells]
    if len(set(names)) != len(names):
        raise UserError(
            "two cells have the same values (a value repeated in an axis?)", where="--grid"
        )
    return Grid(path, base, fixed, tuple(axes), tuple(cells), tuple(scenarios))


def _names_ident(sc: Scenario) -> tuple:
    p = sc.player
    return (
        p.policy,
        json.dumps(p.policy_params, sort_keys=True),
        sc.device.name,
        sc.device.config,
        sc.network.trace,
        p.stream,
    )


def _describe(values: Iterable[tuple[str, Any]]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values)


def _resolved(sc: Scenario, key: str, given: Any) -> Any:
    """The value the scenario holds for ``key`` (the key's own type: 30 -> 30.0 for a float)."""
    node: Any = sc.to_dict()
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return given
        node = node[part]
    return node
