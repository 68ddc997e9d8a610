"""The offline half of an experiment in worker processes.

The offline half (the offline runs that the bags are checked against, the floors, reading each
finished bag) needs no ROS and gives the same bits in any process, so the runner
(:func:`.runner.run_all`) hands it to worker processes, on both cores while no ROS run goes on.
A job submitted with ``idle=True`` runs at the idle scheduling class (``SCHED_IDLE``: a core only
while no normal process wants it); the others at the normal one.
``Background(enabled=False)`` runs each job at once in this process (``--offline-only``, an
external plant, ``--serial``): the same calls, the same numbers.

The workers are forked when the first job is handed over (:func:`.runner.run_all` does that
before any ROS context or DDS thread exists, so nothing is copied half-way; a fork shares the
numba code already loaded and needs no resource-tracker process, unlike ``spawn``). They ignore
SIGINT (a Ctrl-C in the terminal is this process's to handle: it stops them), take SIGTERM's
default action, and get SIGKILL if this process dies (``prctl(PR_SET_PDEATHSIG)``).
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from .errors import RunError


def _worker_init() -> None:
    """The worker's initializer: no SIGINT, SIGTERM's default action, dies with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's signal layer (copied by the fork)
    if sys.platform.startswith("linux"):
        from jlo_msgs_py.child_guard import _set_parent_death_signal

        _set_parent_death_signal(signal.SIGKILL)


def _run_as(idle: bool, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` in the idle scheduling class (a job beside a ROS run) or the normal one."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE if idle else os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):  # not Linux, or not permitted: the job runs as it is
        pass
    return fn(*args)


class Background:
    """``submit(fn, *args) -> Future``; a context manager that stops the worker on the way out."""

    def __init__(self, enabled: bool = True, workers: int = 1) -> None:
        self.enabled = enabled
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> Background:
        if self.enabled:
            import multiprocessing

            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("fork"),
                                             initializer=_worker_init)
        return self

    def submit(self, fn: Callable[..., Any], *args: Any, idle: bool = False) -> Future:
        """``fn(*args)`` in a worker (``idle``: at the idle scheduling class, beside a ROS run)."""
        if self._pool is not None:
            return self._pool.submit(_run_as, idle, fn, *args)
        fut: Future = Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - handed to whoever asks for the result, as the pool does
            fut.set_exception(exc)
        return fut

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if exc_type is None:
            pool.shutdown(wait=True)
            return
        # Failed or interrupted: nothing left that anyone waits for; end the worker now.
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.kill()
            p.join(timeout=5.0)


def result(fut: Future, what: str) -> Any:
    """The job's result; a worker that died (killed, out of memory) is one clear error."""
    from concurrent.futures.process import BrokenProcessPool

    try:
        return fut.result()
    except BrokenProcessPool:
        raise RunError(f"the background worker died while {what}") from None
