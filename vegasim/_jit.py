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

Threading layer: unless ``$NUMBA_THREADING_LAYER`` says otherwise, numba's own ``workqueue``
layer is used rather than OpenMP. On a shared 2-core machine OpenMP's spinning workers made
every parallel launch wait for a free core (a 6-Gaussian render took ~90 ms instead of
0.3 ms under a load of 5, and a 250K one 216 ms instead of 147 ms), and they compete with
torch's own OpenMP pool when both run in one process. The workqueue layer does not support
parallel kernels launched concurrently from several Python threads; vegasim launches them
from one thread. :func:`threads_for` runs small jobs on the calling thread alone.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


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


_configure_cache()
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
if "numba" in sys.modules:
    # numba read its configuration at import; make it read the variables again.
    from numba.core import config as _config

    _config.reload_config()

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


def default_threads() -> int:
    """Threads for training and decoding: the cores this process may run on, or 1 when the machine is
    already oversubscribed (1-minute load average above cores + 0.5). Every torch op and
    numba kernel is a parallel region that waits for its slowest thread; with other
    processes competing for the cores a descheduled thread stalls each region, and on a busy
    2-core machine 2 threads measured 3.5x slower than 1. Results do not depend on the
    thread count (tested), so this choice changes speed only. ``OMP_NUM_THREADS``, when set,
    caps it: a sweep's workers set it to their share of the cores (workers × threads = cores)."""
    try:
        cores = max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover  (not Linux)
        cores = max(1, os.cpu_count() or 1)
    try:
        busy = os.getloadavg()[0] > cores + 0.5
    except OSError:  # pragma: no cover
        busy = False
    omp = os.environ.get("OMP_NUM_THREADS", "")
    if omp.isdigit() and int(omp) > 0:
        cores = min(cores, int(omp))
    return 1 if busy else cores


@contextmanager
def numba_threads(n: int) -> Iterator[None]:
    """Run the numba kernels inside on ``n`` threads (capped at numba's pool), restoring the
    caller's setting afterwards."""
    prev = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    try:
        yield
    finally:
        numba.set_num_threads(prev)


@contextmanager
def threads_for(work: int, *, min_work: int = 50_000) -> Iterator[None]:
    """Run the numba kernels inside on one thread when ``work`` (a rough count of inner
    iterations) is below ``min_work``: waking the pool costs more than it saves there."""
    if work >= min_work:
        yield
        return
    with numba_threads(1):
        yield
