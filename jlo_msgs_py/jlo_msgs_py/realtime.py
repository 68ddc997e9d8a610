"""Real-time scheduling of a whole process where the OS permits it, with a fallback that says why.

A real-time loop in Python is more than its main thread: the DDS middleware receives every message
in threads of its own (Fast DDS's shared-memory and UDP listeners, its event thread), which exist
from ``rclpy.init`` on and run under the normal scheduler. Giving SCHED_FIFO to the main thread
alone (what ``os.sched_setscheduler(0, ...)`` does on Linux: 0 is the calling *thread*) leaves the
command that the loop waits for queued behind every other process on a loaded machine. So
:func:`make_realtime` gives every thread of the process the policy (``/proc/self/task``), locks
the process's memory (``mlockall``: no page fault in the cycle; as ``cyclictest -m`` does) and
pins it to a CPU if asked; SCHED_RESET_ON_FORK keeps a child process (a test's subprocess) from
inheriting the priority. Each step that is refused is named in the returned notes; the process
then runs under the normal scheduler. Never imports rclpy.

SCHED_RESET_ON_FORK resets threads as well as processes: a thread started after the set-up (the
EventsExecutor starts one per clock its timers use when a timer first appears; numpy's BLAS
starts its servers lazily) runs under the normal scheduler. Such a thread shares locks with the
real-time ones (the executor's event queue), so one preempted while it holds the lock stalls
them (priority inversion). :func:`adopt_new_threads` gives the policy to the threads started
since; a real-time loop calls it in its slack.

Locking the memory (``mlockall(MCL_CURRENT | MCL_FUTURE)``) faults every page of the process in
and locks it: with numba and the middleware loaded (~700 MB) 0.15-0.5 s in the calling thread at
load 8-12, seconds under heavier load, and the thread answers nothing meanwhile. A node that
answers a real-time cycle therefore does its set-up before it answers its first state
(jlo_controller/scheduling.py; the device shell before its first cycle): done in a thread of its
own while the node already answered, the lock held the process's memory-map lock for as long and
stalled the answering thread's page faults and allocations behind it (74-150 cycles at load 8-12,
past a drive's quick stop, at times past its 100-cycle watchdog: ``bench/bench_rt_startup.py``).
``MCL_ONFAULT`` (lock the pages as they are first touched) makes the set-up quick (~40 ms) but
leaves the first touch of every page to the cycles, which measured no better. The environment
variable ``JLO_LOCK_MEMORY`` (``current``, the default; ``onfault``; ``future``: only what is
mapped later; ``off``) overrides how a process that locks its memory does it (for such
measurements).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from collections.abc import Callable

MCL_CURRENT = 1
MCL_FUTURE = 2
MCL_ONFAULT = 4
LOCK_ENV = "JLO_LOCK_MEMORY"
LOCK_MODES = ("current", "onfault", "future", "off")

_policy: tuple[int, int] | None = None  # (policy, priority) given to this process's threads, if any
_adopted: set[int] = set()  # the thread ids that have it


def _threads() -> list[int]:
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name or "libc.so.6", use_errno=True)
    except OSError:
        return None


def adopt_new_threads() -> int:
    """Give the threads started since :func:`make_realtime` (see the module docstring) the
    policy it gave the others; returns how many. ~20-60 us (a read of ``/proc/self/task``);
    nothing without a real-time policy in force."""
    global _adopted
    if _policy is None:
        return 0
    policy, priority = _policy
    tids = set(_threads())
    n = 0
    for tid in tids - _adopted:
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(priority))
            n += 1
        except OSError:
            pass  # ended meanwhile
    _adopted = tids
    return n


def make_realtime(priority: int, cpu: int = -1,
                  lock_memory: bool | str = True) -> tuple[list[str], Callable[[], None]]:
    """SCHED_FIFO ``priority`` for every thread of this process (0: leave the scheduler alone),
    CPU ``cpu`` (-1: no pinning), ``mlockall`` (``lock_memory``: True, False or one of
    ``LOCK_MODES``, see the module docstring), all before it returns. Returns (notes for one log
    line, a function that puts the previous policies, affinity and memory locking back)."""
    global _policy, _adopted
    notes: list[str] = []
    undo: list[Callable[[], None]] = []

    def restore() -> None:
        global _policy
        for fn in reversed(undo):
            try:
                fn()
            except OSError:
                pass
        _policy = None

    if cpu >= 0:
        try:
            old_cpus = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {cpu})
            undo.append(lambda: os.sched_setaffinity(0, old_cpus))
            notes.append(f"pinned to CPU {cpu}")
        except (OSError, ValueError) as exc:
            notes.append(f"CPU pinning to {cpu} refused ({exc})")
    if priority > 0:
        policy = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
        done, refused = 0, ""
        for tid in _threads():
            try:
                old = (os.sched_getscheduler(tid), os.sched_getparam(tid))
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
            except (OSError, AttributeError) as exc:
                if tid in (0, os.getpid()):  # the main thread refused: nothing is real time
                    refused = getattr(exc, "strerror", None) or str(exc)
                    break
                continue  # a thread that ended meanwhile
            done += 1
            undo.append(functools.partial(os.sched_setscheduler, tid, old[0], old[1]))
        if refused:
            restore()
            undo.clear()
            notes.append(f"SCHED_FIFO not permitted ({refused}; needs CAP_SYS_NICE or an rtprio limit, e.g. "
                         "`ulimit -r 99`): running under the normal scheduler, so other processes can delay cycles")
        else:
            notes.append(f"SCHED_FIFO priority {priority} for all {done} threads")
            _policy, _adopted = (policy, priority), set(_threads())
    mode = "current" if lock_memory is True else (str(lock_memory) if lock_memory else "off")
    env_mode = os.environ.get(LOCK_ENV, "")
    if mode != "off" and env_mode:
        if env_mode in LOCK_MODES:
            mode = env_mode
        else:
            notes.append(f"{LOCK_ENV}={env_mode!r} is none of {', '.join(LOCK_MODES)}: ignored")
    if mode == "off":
        return notes, restore
    flags = {"current": MCL_CURRENT | MCL_FUTURE, "onfault": MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT,
             "future": MCL_FUTURE}[mode]
    libc = _libc()
    if libc is not None and libc.mlockall(flags) == 0:
        undo.append(lambda: libc.munlockall())
        notes.append("memory locked" + ("" if mode == "current" else f" ({mode})"))
    else:
        err = ctypes.get_errno() if libc is not None else 0
        notes.append(f"memory not locked ({os.strerror(err) if err else 'no libc'})")
    return notes, restore
