"""Where vegasim keeps what it can rebuild: encoded streams, ground truth, decoded objects.

Everything lives under one root, ``$VEGASIM_CACHE`` or ``~/.cache/vegasim``, in a folder per
kind (``streams``, ``groundtruth``, ``numba``, ...). Entries are named by content hashes of
their inputs, so a changed input never reads a stale entry; deleting the root is always safe.
Writers build an entry under a temporary name and rename it when complete.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """The cache root (created on first use)."""
    root = Path(os.environ.get("VEGASIM_CACHE") or Path.home() / ".cache" / "vegasim")
    root.mkdir(parents=True, exist_ok=True)
    return root


def cache_dir(kind: str) -> Path:
    """The folder for one kind of cached entry (created on first use)."""
    d = cache_root() / kind
    d.mkdir(parents=True, exist_ok=True)
    return d
