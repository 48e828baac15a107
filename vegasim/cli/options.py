"""Options that several subcommands share, so each reads and behaves the same everywhere."""

from __future__ import annotations

import argparse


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
