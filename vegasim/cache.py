"""Where vegasim keeps what it can rebuild: encoded streams, ground truth, decoded objects.

Everything lives under one root, ``$VEGASIM_CACHE`` or ``~/.cache/vegasim``, in a folder per
kind (``streams``, ``groundtruth``, ``numba``, ...). Entries are named by content hashes of
their inputs, so a changed input never reads a stale entry; deleting the root is always safe.

Several processes may share one cache, and any of them may be killed at any time, so:

- an entry is written under a hidden name unique to the process (``.NAME.tmp-PID-RANDOM``,
  :func:`temp_path`) and renamed into place when complete (:func:`write_atomic` for files),
  so no reader ever sees half an entry and two writers never write into one file;
- an entry is checked before it is trusted, and one that fails is deleted (:func:`discard`,
  with one warning line) and rebuilt, so a damaged entry costs one rebuild, never a wrong
  result or a failure on every later run;
- temporary names of processes that no longer exist are removed (:func:`remove_stale_temps`).
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

log = logging.getLogger(__name__)

_TEMP = re.compile(r"\.(?P<name>.+)\.(?:tmp|old)-(?P<pid>\d+)(?:-.*)?")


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


def temp_path(final: Path, what: str = "tmp") -> Path:
    """A hidden sibling of ``final`` unique to this process and call."""
    return final.parent / f".{final.name}.{what}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def write_atomic(
    final: Path, write: Callable[[BinaryIO], object], *, tmp: Path | None = None
) -> Path:
    """Write a file atomically: ``write(f)`` fills a unique temporary file (``tmp``, by
    default a fresh :func:`temp_path`), which then replaces ``final`` in one rename; on any
    failure the temporary is removed and ``final`` is as it was. Concurrent writers of the
    same file each write their own temporary and the last rename wins; a reader sees one
    complete file or none. The one owner of this rule: cache entries and every output file
    (:func:`vegasim.outdir.write_file`) are written through it."""
    tmp = temp_path(final) if tmp is None else tmp
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, final)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return final


def discard(entry: Path, reason: str) -> None:
    """Delete a damaged entry (file or folder) with one warning line, so it is rebuilt. The
    entry is first renamed to a unique name, so a concurrent writer can put a good one in
    place at once; a concurrent discard of the same entry is harmless."""
    log.warning("discarding a damaged cache entry, it will be rebuilt: %s", reason)
    trash = temp_path(entry, "old")
    try:
        os.rename(entry, trash)
    except FileNotFoundError:
        return
    if trash.is_dir() and not trash.is_symlink():
        shutil.rmtree(trash, ignore_errors=True)
    else:
        trash.unlink(missing_ok=True)


def alive(pid: int) -> bool:
    """Whether a process with this id exists (one we may not signal counts as alive)."""
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:
        return False
    return True


def remove_stale_temps(folder: Path, name: str | None = None) -> int:
    """Remove the temporary names (:func:`temp_path`) in ``folder`` whose process is gone,
    only those of entry ``name`` when given; returns how many went."""
    n = 0
    try:
        entries = list(folder.iterdir())
    except OSError:
        return 0
    for p in entries:
        m = _TEMP.fullmatch(p.name)
        if m is None or (name is not None and m.group("name") != name):
            continue
        pid = int(m.group("pid"))
        if pid == os.getpid() or alive(pid):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        n += 1
    return n
