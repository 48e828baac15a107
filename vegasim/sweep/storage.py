"""The shared-storage check a sweep makes before it runs anything.

Workers read and write streams and ground truth in the cache (``$VEGASIM_CACHE``) and runs in
the sweep's folder, so every worker must see the same cache root and the same folder as the
client: on a cluster, a filesystem every worker mounts. The client writes a token file with a
random name and content into each; every worker reads both back through its own view (its
own ``$VEGASIM_CACHE``) and writes and removes a file of its own in each. A worker that does
not see them, or cannot write there, or runs another vegasim, is one :class:`UserError`
naming it: without the check it would encode its streams again into a cache nobody else
reads, or write runs the client never finds.
"""

from __future__ import annotations

import os
import socket
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError


@dataclass(frozen=True)
class WorkerView:
    """What one worker reported."""

    address: str
    host: str
    cache_root: str
    cores: int
    nthreads: int


def probe(dir_token: str, cache_token_name: str, secret: str) -> dict[str, Any]:
    """Run on a worker: its view of the sweep folder's and the cache root's token files."""
    from .. import __version__
    from ..cache import cache_root

    out: dict[str, Any] = {"host": socket.gethostname(), "pid": os.getpid(), "version": __version__}
    try:
        root = cache_root()
    except OSError as e:
        return {**out, "cache_root": "", "problem": f"cannot create its cache root ({e})"}
    out["cache_root"] = str(root)
    try:
        out["cores"] = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover  (not Linux)
        out["cores"] = os.cpu_count() or 1
    for label, token in (
        ("the sweep folder", Path(dir_token)),
        ("the cache", root / cache_token_name),
    ):
        try:
            seen = token.read_text()
        except OSError:
            seen = None
        if seen != secret:
            where = token.parent if label == "the sweep folder" else root
            return {
                **out,
                "problem": f"does not see {label} the client wrote ({token.name} is missing under {where})",
            }
        mine = token.parent / f".{token.name}.{os.getpid()}-{uuid.uuid4().hex[:6]}"
        try:
            mine.write_text(secret)
            mine.unlink()
        except OSError as e:
            return {
                **out,
                "problem": f"cannot write into {label} at {token.parent} ({e.strerror or e})",
            }
    return out


def check_storage(client: Any, out: Path) -> list[WorkerView]:
    """Probe every worker of ``client`` (module docstring); raises :class:`UserError` naming
    the first worker that does not share the storage."""
    from .. import __version__
    from ..cache import cache_root

    secret = uuid.uuid4().hex
    name = f".sweep-check-{secret[:12]}"
    out.mkdir(parents=True, exist_ok=True)
    root = cache_root()
    dir_token, cache_token = out / name, root / name
    try:
        dir_token.write_text(secret)
        cache_token.write_text(secret)
        replies = client.run(probe, str(dir_token), name, secret, on_error="return")
    finally:
        dir_token.unlink(missing_ok=True)
        cache_token.unlink(missing_ok=True)
    info = client.scheduler_info(n_workers=-1)["workers"]
    views = []
    for addr in sorted(replies):
        r = replies[addr]
        if isinstance(r, BaseException):
            raise UserError(
                f"cannot run vegasim there ({type(r).__name__}: {r}); install the same vegasim "
                "on every worker",
                where=f"worker {addr}",
            )
        if r.get("problem"):
            hint = ""
            if "cache" in r["problem"]:
                hint = (
                    f" (its cache root is {r['cache_root']}, the client's {root}: set VEGASIM_CACHE to a folder "
                    "every worker mounts)"
                )
            raise UserError(
                r["problem"] + hint + "; a sweep needs a filesystem every worker mounts",
                where=f"worker {addr} on {r['host']}",
            )
        if r.get("version") != __version__:
            raise UserError(
                f"runs vegasim {r.get('version')}, the client {__version__}", where=f"worker {addr}"
            )
        nthreads = int(info.get(addr, {}).get("nthreads", 1))
        views.append(WorkerView(addr, r["host"], r["cache_root"], int(r["cores"]), nthreads))
    return views


def threads_per_worker(views: list[WorkerView]) -> dict[str, int]:
    """numba/torch threads for each worker's tasks: its host's cores shared out among the
    task slots of all the workers on that host (workers × threads = cores)."""
    slots: dict[str, int] = {}
    for v in views:
        slots[v.host] = slots.get(v.host, 0) + v.nthreads
    return {v.address: max(1, v.cores // max(1, slots[v.host])) for v in views}
