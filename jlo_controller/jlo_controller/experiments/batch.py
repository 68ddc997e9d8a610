"""Scale-out of offline batches on Dask: :func:`map_tasks`.

``map_tasks(fn, tasks)`` returns ``[fn(t) for t in tasks]``, in task order, computed

* in-process (``workers=0``, or a batch of at most one task),
* on an embedded ``dask.distributed.LocalCluster`` (``scheduler=None``, the default): ``workers``
  worker processes (default: the machine's cores), one thread each, bound to the loopback
  interface, no dashboard, quiet logs (a task's exception is raised here, not logged there); it
  is started for the batch and closed after it, so there is nothing for the user to start,
* or on an existing Dask cluster (``scheduler="tcp://HOST:PORT"``); its workers must be able to
  import jlo_controller (the same installation and versions, for identical results).

The results do not depend on where a task runs: every task carries everything it needs
(scenario, draw, seed) and the cores are deterministic, so the three paths agree bit for bit
(tested). A task that raises makes ``map_tasks`` raise that exception.

Compiled (numba) kernels are loaded from the on-disk cache (``jlo_model._numba_cache``) once
per worker process, when the task's module is first imported there, and not per task: a worker
process lives for the whole batch (bench/bench_batch.py measures the cost per task).

A progress bar (tasks done / total, rate, time left) goes to stderr while the batch runs when
``progress`` is true: redrawn in place on a terminal, and as a plain line every 30 s when stderr
is a file or a pipe (a log of a 7-minute population shows how far it got).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TextIO, TypeVar

from jlo_msgs_py.termination import Interrupted

from jlo_msgs_py import termination

from .dask_endpoint import CONNECT_TIMEOUT_S, SchedulerError, check_scheduler_address, probe_scheduler

T = TypeVar("T")
R = TypeVar("R")

POLL_S = 0.1  # how often a batch on Dask looks for a signal while it waits for results


def _connect(address: str) -> Any:
    from dask.distributed import Client

    _quiet_dask()
    try:
        return Client(address, timeout=f"{CONNECT_TIMEOUT_S:g}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"--scheduler {address}: no Dask scheduler answers there ({_first_line(exc)})") from None


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class Progress:
    """``[batch] 12/64 tasks  3.1/s  ~17 s left`` on stderr: one line redrawn in place on a terminal
    (at most every ``min_interval_s``), a plain line every ``line_interval_s`` otherwise (log files,
    pipes), and a last line at the end once any plain line was written. ``clock``: seconds, monotonic."""

    def __init__(self, total: int, *, enabled: bool = True, label: str = "batch", stream: TextIO | None = None,
                 min_interval_s: float = 0.2, line_interval_s: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(callable(isatty) and isatty())
        self.enabled = bool(enabled and total > 0)
        self.total = total
        self.done = 0
        self.label = label
        self._clock = clock
        self._t0 = clock()
        self._last = self._t0 if not self.tty else -math.inf
        self._interval = min_interval_s if self.tty else line_interval_s
        self._lines = 0
        if self.tty:
            self._draw(force=True)

    def advance(self, n: int = 1) -> None:
        self.done += n
        self._draw(force=self.tty and self.done >= self.total)

    def text(self, now: float) -> str:
        el = now - self._t0
        rate = self.done / el if el > 0 and self.done else 0.0
        left = f"  ~{(self.total - self.done) / rate:.0f} s left" if rate > 0 and self.done < self.total else ""
        if not self.tty:
            return f"[{self.label}] {self.done}/{self.total} tasks  {rate:.2f}/s  {el:.0f} s{left}"
        width = 24
        fill = int(width * self.done / self.total)
        return f"[{self.label}] [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} tasks  {rate:.2f}/s{left}"

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = self._clock()
        if not force and now - self._last < self._interval:
            return
        self._last = now
        if self.tty:
            self.stream.write(f"\r{self.text(now)}   ")
        else:
            self.stream.write(self.text(now) + "\n")
            self._lines += 1
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            if self.tty or self._lines:
                self._draw(force=True)
            if self.tty:
                self.stream.write("\n")
            self.stream.flush()
            self.enabled = False


def map_tasks(fn: Callable[[T], R], tasks: Iterable[T], *, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, label: str = "batch") -> list[R]:
    """``[fn(t) for t in tasks]`` in task order, in-process or on Dask (see the module docstring).

    ``fn`` must be picklable (a module-level function; Dask's cloudpickle also takes closures) and
    each task picklable. ``workers``: processes of the embedded cluster (``None`` = cores; ``0`` =
    in-process); ignored with ``scheduler``. Raises :class:`SchedulerError` when the scheduler
    cannot be reached, and whatever a task raises.
    """
    items = list(tasks)
    if workers is not None and workers < 0:
        raise SchedulerError(f"--workers {workers}: must be >= 0 (0 = in-process)")
    if scheduler is not None:
        address = check_scheduler_address(scheduler)
        if not items:
            return []
        return _run_on(address, fn, items, progress=progress, label=label)
    n_workers = default_workers() if workers is None else workers
    if n_workers == 0 or len(items) <= 1:
        return _run_here(fn, items, progress=progress, label=label)
    from dask.distributed import LocalCluster

    _quiet_dask()
    # A signal while the cluster lives ends the batch at its next poll and closes the cluster (its
    # worker processes with it) before the process exits (jlo_msgs_py.termination).
    # dashboard_address=None still binds the default :8787 (and warns when a second cluster or
    # another user holds it): the scheduler always runs an HTTP server, so give it a free loopback
    # port and no dashboard routes.
    # The workers are started in the background (scale(), not n_workers: the constructor blocks
    # until all of them are up, 5-20 s on a loaded machine, and a signal meanwhile waited for it),
    # so the batch's poll sees a signal during their start-up too.
    options = dict(n_workers=0, threads_per_worker=1, processes=True, host="127.0.0.1",
                   silence_logs=logging.CRITICAL, scheduler_port=0, dashboard_address="127.0.0.1:0",
                   scheduler_kwargs={"dashboard": False})
    with termination.hold(), _stopped_is_interrupted(), LocalCluster(**options) as cluster:
        cluster.scale(min(n_workers, len(items)))
        try:
            return _run_on(cluster.scheduler_address, fn, items, progress=progress, label=label)
        except BaseException:
            _close_workers_now(cluster)
            raise


WORKER_KILL_S = 0.5  # an aborted batch gives a busy worker this long to close before its process is killed


def _close_workers_now(cluster: Any) -> None:
    """End the embedded cluster's workers at once (a signal or a task's error aborted the batch):
    a graceful close waits for the task a worker is running (up to the nanny's 5 s, then kills it;
    measured 4.8 s idle, 14.5 s at load 13 for two busy workers), this one gives them
    WORKER_KILL_S (0.6 s at load 13). Workers still starting are closed too."""
    import asyncio

    async def close_all() -> None:
        workers = {id(w): w for w in [*cluster.workers.values(), *getattr(cluster, "_created", ())]}
        await asyncio.gather(*(w.close(timeout=WORKER_KILL_S) for w in workers.values()), return_exceptions=True)

    try:
        cluster.sync(close_all)
    except Exception:  # noqa: BLE001 - the cluster's own close (leaving the with block) still runs
        pass


@contextlib.contextmanager
def _stopped_is_interrupted() -> Iterator[None]:
    """A failure once a signal asked for a stop is the signal's doing (a Ctrl-C in the terminal
    reaches the cluster's own processes too: "Nanny failed to start"): Interrupted, not that error."""
    try:
        yield
    except Exception:
        if termination.stopping():
            raise Interrupted() from None
        raise


def _run_here(fn: Callable[[T], R], items: Sequence[T], *, progress: bool, label: str) -> list[R]:
    bar = Progress(len(items), enabled=progress, label=label)
    out: list[R] = []
    try:
        for t in items:
            out.append(fn(t))
            bar.advance()
    finally:
        bar.close()
    return out


def _run_on(address: str, fn: Callable[[T], R], items: Sequence[T], *, progress: bool, label: str) -> list[R]:
    from dask.distributed import as_completed

    # the client is closed (and the futures cancelled) on a signal
    with termination.hold(), _stopped_is_interrupted():
        client = _connect(address)
        bar = Progress(len(items), enabled=progress, label=label)
        futures: list[Any] = []
        try:
            # pure=False: every task is computed, even two equal ones; results come back by index.
            futures = client.map(fn, items, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            results: list[Any] = [None] * len(items)
            finished = as_completed(futures, loop=client.loop)
            while not finished.is_empty():
                termination.check()  # a signal: cancel what is left, close the client (and the cluster)
                done = finished.next_batch(block=False)
                if not done:
                    termination.wait(POLL_S)
                    continue
                for fut in done:
                    if fut.status == "error":
                        # raise the task's own exception, as in-process would, and drop the rest
                        exc = fut.exception()
                        client.cancel(futures)
                        raise exc
                    results[index[fut.key]] = fut.result()
                    bar.advance()
            return results
        except Interrupted:
            client.cancel(futures)
            raise
        finally:
            bar.close()
            client.close()


def numba_compilations(prefix: str = "jlo") -> tuple[int, int]:
    """(signatures loaded from the on-disk cache, signatures compiled) so far in this process, over
    every numba dispatcher of the imported ``prefix*`` modules. A task that leaves the second number
    unchanged compiled nothing (bench/bench_batch.py and the tests use it on the workers)."""
    from numba.core.registry import CPUDispatcher

    hits = misses = 0
    seen: set[int] = set()
    for name, mod in list(sys.modules.items()):
        if not name.startswith(prefix) or mod is None:
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, CPUDispatcher) and id(obj) not in seen:
                seen.add(id(obj))
                hits += sum(obj.stats.cache_hits.values())
                misses += sum(obj.stats.cache_misses.values())
    return hits, misses


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _quiet_dask() -> None:
    """Dask's own loggers at ERROR (the cluster's start-up chatter would drown the experiment's lines)."""
    for name in ("distributed", "distributed.scheduler", "distributed.worker", "distributed.nanny",
                 "distributed.core", "distributed.comm", "distributed.client", "distributed.http.proxy",
                 "distributed.deploy", "distributed.utils_perf", "bokeh", "tornado"):
        logging.getLogger(name).setLevel(logging.ERROR)


__all__ = ["map_tasks", "check_scheduler_address", "probe_scheduler", "numba_compilations", "default_workers",
           "Progress", "SchedulerError", "CONNECT_TIMEOUT_S"]
