"""Shared numba entry points for all of vegasim.

Import ``njit`` and ``prange`` from here, never from numba directly: this module points
numba's on-disk cache at a writable per-user directory *before* numba is imported, so that
``njit(cache=True)`` kernels compile once per machine instead of once per process (a cold
compile of the renderer takes tens of seconds; a cached load takes well under one).

The cache directory is, in order of preference:

1. ``$NUMBA_CACHE_DIR`` when the user set it (left alone);
2. ``$VEGASIM_CACHE/numba``;
3. ``~/.cache/vegasim/numba``.

If that directory cannot be created the variable is left unset and numba falls back to its
own rules (``__pycache__`` beside the source), which still works for an editable install.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Callable


def cache_dir() -> Path:
    """The numba cache directory vegasim asks for (whether or not it is in force)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    base = os.environ.get("VEGASIM_CACHE")
    root = Path(base) if base else Path.home() / ".cache" / "vegasim"
    return root / "numba"


def _configure_cache() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # read-only home: numba's own fallback applies
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    if "numba" in sys.modules:
        # numba read its configuration at import; make it read the variable again.
        from numba.core import config

        config.reload_config()


_configure_cache()

import numba  # noqa: E402  (must follow the cache configuration above)

prange = numba.prange


def njit(*args: Any, **kwargs: Any) -> Callable:
    """``numba.njit`` with ``cache=True`` by default (same call forms: ``@njit``,
    ``@njit(parallel=True)``, ``njit(signature, ...)``)."""
    kwargs.setdefault("cache", True)
    if len(args) == 1 and callable(args[0]):
        return numba.njit(**kwargs)(args[0])
    return numba.njit(*args, **kwargs)


def num_threads() -> int:
    """Threads numba's parallel loops use."""
    return int(numba.get_num_threads())
