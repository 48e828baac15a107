"""Options that several subcommands share, so each reads and behaves the same everywhere."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any


def add_cluster_options(p: argparse.ArgumentParser, unit: str = "task") -> None:
    """``--scheduler``, ``--workers`` and ``--in-process``: where a grid's ``unit``s run (the
    sweep engine's choices, :func:`vegasim.sweep.sweep`)."""
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="an existing Dask scheduler (none given: a local cluster)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="worker processes of the local cluster (none given: one per core)",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help=f"run every {unit} in this process, one after another, without Dask",
    )


def add_scenario_options(
    p: argparse.ArgumentParser,
    *,
    frames_help: str = "use the first N video frames",
    set_help: str = "override a scenario key for every run (repeatable)",
) -> None:
    """``--frames N`` and ``--set KEY=VALUE``: the scenario as the command plays it, read
    back by :func:`scenario_overrides`."""
    p.add_argument("--frames", type=int, metavar="N", help=frames_help)
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=set_help
    )


def scenario_overrides(
    args: argparse.Namespace, base: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """``base``, then every ``--set`` in order, then ``--frames`` (``scene.frames``): the
    overrides the command's scenario is loaded with. A bad ``--set`` or a ``--frames`` that is
    not positive is a one-line :class:`~vegasim.errors.UserError` naming the option."""
    from ..errors import UserError
    from ..scenario import parse_override

    overrides = dict(base or {})
    overrides.update(parse_override(s) for s in args.overrides)
    if args.frames is not None:
        if args.frames <= 0:
            raise UserError("must be a positive number of frames", where="--frames")
        overrides["scene.frames"] = args.frames
    return overrides
