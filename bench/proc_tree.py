"""A process tree's CPU and scheduling, read and set through /proc: what bench_foxglove measures and
changes on a watcher or a loop process (``ros2 run`` starts the node as its child, so each is a tree).
"""

from __future__ import annotations

import os
from pathlib import Path

TCK = os.sysconf("SC_CLK_TCK")


def tree(root: int) -> list[int]:
    """``root`` and all its descendants (``ros2 run`` starts the node as its child)."""
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo += [c for c, pp in parents.items() if pp == pid]
    return out


def sched(root: int) -> tuple[float, int]:
    """(CPU seconds, times put on a CPU) of ``root``'s process tree: the CPU from /proc/PID/stat
    (every thread, also those that ended), the runs from its live threads' schedstat."""
    cpu, runs = 0.0, 0
    for pid in tree(root):
        try:
            f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            cpu += (int(f[11]) + int(f[12])) / TCK
            tasks = list(Path(f"/proc/{pid}/task").iterdir())
        except (OSError, IndexError, ValueError):
            continue
        for t in tasks:
            try:
                runs += int((t / "schedstat").read_text().split()[2])
            except (OSError, ValueError, IndexError):
                continue
    return cpu, runs


def shm_listeners_normal(root: int) -> None:
    """The Fast DDS shared-memory listener threads (``dds.shm.<port>``) of ``root``'s process tree back
    to SCHED_OTHER at niceness 0: they drain their port as the samples come, the rest stays low."""
    for pid in tree(root):
        for t in Path(f"/proc/{pid}/task").iterdir():
            try:
                if (t / "comm").read_text().startswith("dds.shm."):
                    os.sched_setscheduler(int(t.name), os.SCHED_OTHER, os.sched_param(0))
                    os.setpriority(os.PRIO_PROCESS, int(t.name), 0)
            except OSError:
                pass


def pin(root: int, cpus: set[int]) -> None:
    """Every thread of ``root``'s process tree onto ``cpus`` (threads started later inherit it)."""
    for pid in tree(root):
        for t in Path(f"/proc/{pid}/task").iterdir():
            try:
                os.sched_setaffinity(int(t.name), cpus)
            except OSError:
                pass


def sched_idle(root: int) -> None:
    """Every thread of ``root``'s process tree to SCHED_IDLE (threads started later inherit it)."""
    for pid in tree(root):
        for t in Path(f"/proc/{pid}/task").iterdir():
            try:
                os.sched_setscheduler(int(t.name), os.SCHED_IDLE, os.sched_param(0))
            except OSError:
                pass
