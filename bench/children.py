"""What every bench shares about its child processes and its DDS domain.

* :func:`start` starts a child (a plant, a controller, a recorder, a CPU hog) so that it never
  outlives the bench: through :func:`jlo_msgs_py.child_guard.guarded` (Linux sends it SIGTERM when
  the bench dies, even by SIGKILL: ``PR_SET_PDEATHSIG``, as the experiment runner's and the launch
  front's children) and in a process group of its own (:func:`stop` ends the child and whatever
  it started).
* :func:`install` makes SIGINT and SIGTERM to the bench stop every child still running (SIGINT to
  its group, SIGKILL after a grace period) first, then raise ``KeyboardInterrupt`` (SIGINT) or
  ``SystemExit(143)`` (SIGTERM) in the bench, whose own clean-up then runs; the children are
  stopped the same way when the bench ends normally (``atexit``).
* :func:`domain` gives the bench a ROS_DOMAIN_ID of its own from ``domain_coordinator`` (the
  tests' allocator: a bench run by hand beside the tests never shares their domain) and LOCALHOST
  discovery, for the bench and every child it starts.

The benches import it as ``from children import ...`` (scripts run from ``bench/``).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from typing import Any

from jlo_msgs_py.child_guard import guarded

GRACE_S = 15.0  # a child stopped with SIGINT gets this long before SIGKILL

_running: list[subprocess.Popen] = []
_installed = False


def start(cmd: Sequence[str], **popen_kwargs: Any) -> subprocess.Popen:
    """``subprocess.Popen(cmd, **popen_kwargs)``, guarded and in its own process group (see the
    module docstring); :func:`stop` ends it."""
    _install_once()
    proc = subprocess.Popen(guarded(list(cmd)), start_new_session=True, **popen_kwargs)
    _running.append(proc)
    return proc


def adopt(proc: subprocess.Popen) -> subprocess.Popen:
    """Track a child the bench started itself in a process group of its own (a process under test
    that must start exactly as a user starts it, without the guard in front): :func:`stop_all`
    and a signal to the bench end it too; :func:`release` once it has ended."""
    _install_once()
    _running.append(proc)
    return proc


def release(proc: subprocess.Popen) -> None:
    """Stop tracking a child that has ended (its process group id may be reused later)."""
    if proc in _running:
        _running.remove(proc)


def hogs(n: int) -> list[subprocess.Popen]:
    """``n`` busy-loop processes (CPU hogs) beside a measurement."""
    return [start([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop(proc: subprocess.Popen, timeout: float = GRACE_S, sig: int = signal.SIGINT) -> int | None:
    """Stop a child started by :func:`start`: ``sig`` (SIGINT: Ctrl-C, a clean stop for every jlo
    executable) to its process group, SIGKILL to the group after ``timeout`` s; returns its exit
    code. Whatever is left in its group (a grandchild) is killed too."""
    if proc.poll() is None:
        _signal_group(proc, sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
    _signal_group(proc, signal.SIGKILL)  # grandchildren of a child that is gone
    if proc in _running:
        _running.remove(proc)
    return proc.returncode


def stop_all(timeout: float = GRACE_S) -> None:
    """Stop every child still running: all of them asked at once, then waited for."""
    procs = [p for p in _running if p.poll() is None]
    for p in procs:
        _signal_group(p, signal.SIGINT)
    for p in list(_running):
        stop(p, timeout=timeout)


def _on_signal(signum: int, _frame: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C does not cut the clean-up short
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    stop_all(timeout=5.0)
    # then the bench's own clean-up (its finally clauses; partial figures where it prints them)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise SystemExit(128 + signum)


def install() -> None:
    """SIGINT/SIGTERM stop the children, then the bench; see the module docstring. Called by
    :func:`start` too, from the main thread."""
    global _installed
    import threading

    if _installed or threading.current_thread() is not threading.main_thread():
        return
    _installed = True
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    atexit.register(stop_all)


_install_once = install


@contextlib.contextmanager
def domain(selector: Any = None) -> Iterator[int]:
    """A DDS domain of the bench's own (``domain_coordinator``), with LOCALHOST discovery, in
    ``os.environ`` (and so in every child's) for the duration; yields its id."""
    import domain_coordinator

    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    with (domain_coordinator.domain_id(selector) if selector is not None else domain_coordinator.domain_id()) as dom:
        os.environ["ROS_DOMAIN_ID"] = str(dom)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        try:
            yield dom
        finally:
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
