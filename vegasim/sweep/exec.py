"""Running a sweep's task graph: on dask.distributed, or in this process one task at a time.

**Dask.** By default a :class:`distributed.LocalCluster` of worker processes (one task slot
each) sized to the machine: as many workers as cores, or ``--workers N``. ``--scheduler
tcp://HOST:PORT`` connects to a cluster started elsewhere instead (``dask scheduler`` and
``dask worker``s by hand, dask-jobqueue, Kubernetes). Before anything runs, every worker's
view of the cache and the sweep folder is checked (:mod:`.storage`). Each task runs with
numba and torch threads set so that, on each host, workers × task slots × threads = cores
(``OMP_NUM_THREADS`` too, which the encoder's training threads respect).

Tasks are submitted with ``retries`` so that one whose worker died mid-run is run again
elsewhere (the scheduler reschedules the tasks of a lost worker; the tasks are idempotent).
A task that still fails (it killed its workers too often) becomes a failed row.

**In process** (``--in-process``): the same tasks, one after another, without Dask: for
debugging, and the benchmark's baseline.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from ..errors import UserError
from .graph import RunTask, StreamTask, SweepGraph, build_stream, run_cell

log = logging.getLogger(__name__)

RETRIES = 2
"""Reruns of a task whose worker died (the scheduler's own ``allowed-failures`` also bounds it)."""

OnDone = Callable[[RunTask, Mapping[str, Any]], None]


def machine_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover  (not Linux)
        return max(1, os.cpu_count() or 1)


@contextmanager
def task_threads(n: int) -> Iterator[None]:
    """Run a task's numba kernels and torch ops on ``n`` threads (and tell the encoder's
    training, which reads ``OMP_NUM_THREADS``), restoring the settings afterwards."""
    import sys

    from .._jit import numba_threads

    old_env = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = str(n)
    torch = sys.modules.get("torch")
    old_torch = torch.get_num_threads() if torch is not None else None
    if torch is not None:
        torch.set_num_threads(n)
    try:
        with numba_threads(n):
            yield
    finally:
        if old_env is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old_env
        if torch is not None and old_torch is not None:
            torch.set_num_threads(old_torch)


def _my_threads(plan: Mapping[str, int]) -> int:
    """The threads this worker's tasks get (its address in ``plan``; a worker that joined
    after the check shares its cores among its own task slots)."""
    try:
        from distributed import get_worker

        w = get_worker()
    except (ImportError, ValueError):
        return machine_cores()
    return plan.get(w.address) or max(1, machine_cores() // max(1, w.state.nthreads))


def stream_on_worker(
    task: StreamTask, plan: Mapping[str, int], needed: Mapping[str, Any] | None = None
) -> dict:
    with task_threads(_my_threads(plan)):
        return build_stream(task, needed)


def run_on_worker(task: RunTask, plan: Mapping[str, int], stream: Mapping[str, Any]) -> dict:
    with task_threads(_my_threads(plan)):
        return run_cell(task, stream)


@dataclass
class Progress:
    """Counts for the progress bar: finished (reused or run now), failed, running."""

    total: int
    done: int = 0
    failed: int = 0
    running: int = 0
    bar: Any = None

    def start(self, enabled: bool, reused: int) -> None:
        self.done = reused
        if enabled:
            import sys

            from tqdm import tqdm

            self.bar = tqdm(
                total=self.total,
                initial=reused,
                unit="run",
                desc="sweep",
                file=sys.stderr,
                dynamic_ncols=True,
                mininterval=0.5,
            )
            self._post()

    def finished(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        if self.bar is not None:
            self.bar.update(1)
            self._post()

    def set_running(self, n: int) -> None:
        if n != self.running:
            self.running = n
            if self.bar is not None:
                self._post()

    def _post(self) -> None:
        self.bar.set_postfix_str(f"failed {self.failed}, running {self.running}", refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_in_process(graph: SweepGraph, on_done: OnDone, progress: Progress) -> None:
    """Every task in this process, streams first, then the runs in grid order."""
    cores = machine_cores()
    built: dict[str, dict] = {}
    for s in graph.streams:
        progress.set_running(1)
        with task_threads(cores):
            built[s.key] = build_stream(s, built.get(s.needs) if s.needs else None)
    for r in graph.runs:
        progress.set_running(1)
        with task_threads(cores):
            res = run_cell(r, built[r.stream])
        on_done(r, res)
    progress.set_running(0)


@dataclass
class Cluster:
    """A connected client and, when we started it, the local cluster behind it."""

    client: Any
    local: Any = None
    scheduler: str = ""

    @property
    def dashboard(self) -> str | None:
        """The dashboard's address, or None when nothing answers there: a scheduler without
        bokeh serves none, and one started with ``--no-dashboard`` still names the default
        port in its services."""
        try:
            services = self.client.scheduler_info().get("services", {})
        except Exception:  # noqa: BLE001 - the dashboard is a convenience
            return None
        if "dashboard" not in services:
            return None
        link = str(self.client.dashboard_link)
        return link if answers(link) else None

    def close(self) -> None:
        try:
            self.client.close(timeout=10)
        except Exception:  # noqa: BLE001 - a lost scheduler cannot be said goodbye to
            log.info("the client did not close cleanly", exc_info=True)
        finally:
            if self.local is not None:
                self.local.close()


def quiet_dask() -> None:
    """Dask's own INFO lines (and the tracebacks it logs when comms close at shutdown) stay
    out of the sweep's output unless ``-v``."""
    if not log.isEnabledFor(logging.INFO):
        logging.getLogger("distributed").setLevel(logging.ERROR)


def answers(url: str, timeout_s: float = 0.5) -> bool:
    """Whether something accepts a TCP connection at the URL's host and port."""
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    if not parts.hostname or not parts.port:
        return False
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=timeout_s):
            return True
    except OSError:
        return False


def connect(
    scheduler: str | None = None, workers: int | None = None, *, wait_s: float = 30.0
) -> Cluster:
    """A client of the cluster at ``scheduler``, or of a new local one with ``workers``
    single-slot worker processes (default: one per core), each given its share of the cores."""
    from distributed import Client, LocalCluster

    quiet_dask()
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{int(wait_s)}s")
        except (OSError, TimeoutError) as e:
            raise UserError(
                f"cannot connect to the scheduler ({type(e).__name__}: {e})", where=scheduler
            ) from None
        try:
            client.wait_for_workers(1, timeout=wait_s)
        except TimeoutError:
            client.close()
            raise UserError(f"no worker joined within {wait_s:.0f} s", where=scheduler) from None
        return Cluster(client, None, scheduler)
    cores = machine_cores()
    n = cores if workers is None else workers
    if n < 1:
        raise UserError("must be at least 1", where="--workers")
    threads = max(1, cores // n)
    env = {
        "OMP_NUM_THREADS": str(threads),
        "MKL_NUM_THREADS": str(threads),
        "NUMBA_NUM_THREADS": str(threads),
    }
    local = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        env=env,
        silence_logs=logging.ERROR,
    )
    return Cluster(Client(local), local, local.scheduler_address)


def _lost(e: BaseException) -> bool:
    """Whether ``e`` says the scheduler went away: a closed comm, or the futures it held
    cancelled under the client (depending on where in the loop the loss is noticed)."""
    from asyncio import CancelledError

    from distributed.client import FuturesCancelledError
    from distributed.comm.core import CommClosedError

    return isinstance(e, (CommClosedError, OSError, CancelledError, FuturesCancelledError))


def _lost_scheduler(cluster: Cluster, e: BaseException | None) -> UserError:
    why = f" ({type(e).__name__})" if e is not None else ""
    return UserError(
        f"lost the scheduler{why}; the finished cells are kept: run the same command again (with a "
        "scheduler) to do the rest",
        where=cluster.scheduler,
    )


def run_on_dask(
    graph: SweepGraph,
    cluster: Cluster,
    plan: Mapping[str, int],
    on_done: OnDone,
    progress: Progress,
    poll_s: float = 0.5,
    lost_after_s: float = 30.0,
) -> None:
    """Submit the graph and collect the runs as they finish (failed ones as rows)."""
    from distributed import wait

    client = cluster.client
    futures: dict[str, Any] = {}
    for s in graph.streams:
        needed = futures.get(s.needs) if s.needs else None
        futures[s.key] = client.submit(
            stream_on_worker, s, plan, needed, key=s.key, retries=RETRIES, priority=10
        )
    by_future: dict[Any, RunTask] = {}
    for r in graph.runs:
        f = client.submit(run_on_worker, r, plan, futures[r.stream], key=r.key, retries=RETRIES)
        by_future[f] = r
    pending = set(by_future)
    run_keys = {r.key for r in graph.runs}
    lost_since: float | None = None
    try:
        while pending:
            try:
                done, pending = wait(pending, timeout=poll_s, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            except BaseException as e:  # noqa: BLE001  (asyncio's CancelledError is a BaseException)
                if _lost(e) or (
                    not isinstance(e, KeyboardInterrupt) and client.status != "running"
                ):
                    raise _lost_scheduler(cluster, e) from None
                raise
            # A scheduler that went away leaves the client reconnecting, and the futures pending.
            if client.status != "running":
                lost_since = lost_since or time.monotonic()
                if (
                    client.status in ("closed", "failed")
                    or time.monotonic() - lost_since > lost_after_s
                ):
                    raise _lost_scheduler(cluster, None)
            else:
                lost_since = None
            for f in sorted(done, key=lambda f: by_future[f].cell.index):
                task = by_future[f]
                if f.status == "finished":
                    try:
                        res = f.result()
                    except BaseException as e:  # noqa: BLE001
                        if _lost(e) or (
                            not isinstance(e, KeyboardInterrupt) and client.status != "running"
                        ):
                            raise _lost_scheduler(cluster, e) from None
                        raise
                elif f.status == "cancelled":
                    if client.status != "running":
                        raise _lost_scheduler(cluster, None)
                    res = {"status": "failed", "error": "cancelled (the scheduler forgot the task)"}
                else:
                    try:
                        err = f.exception()
                    except BaseException as e:  # noqa: BLE001
                        if _lost(e) or client.status != "running":
                            raise _lost_scheduler(cluster, e) from None
                        raise
                    res = {"status": "failed", "error": _task_error(err)}
                on_done(task, res)
                f.release()
            try:
                processing = client.processing()
                progress.set_running(
                    sum(1 for keys in processing.values() for k in keys if k in run_keys)
                )
            except Exception:  # noqa: BLE001 - the count is a convenience
                pass
    finally:
        if client.status == "running":
            client.cancel(list(futures.values()) + list(pending))
    progress.set_running(0)


def _task_error(err: BaseException | None) -> str:
    from .graph import one_line

    if err is None:
        return "cancelled"
    name = type(err).__name__
    if name == "KilledWorker":
        return "KilledWorker: every worker that ran this cell died (out of memory, or killed)"
    return one_line(err)
