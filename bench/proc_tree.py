"""A process tree's CPU and scheduling, read and set through /proc: what bench_foxglove measures and
changes on a watcher or a loop process (``ros2 run`` starts the node as its child, so each is a tree).
"""

from __future__ import annotations

import os
import re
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


def cpu_quota(root: int, runtime_us: int, period_us: int) -> Path:
    """``root``'s process tree into a new cgroup limited to ``runtime_us`` of CPU per ``period_us``
    (CFS bandwidth control, as root; cgroup v2 with its cpu controller, else v1's cpu hierarchy).
    Processes started later by the tree inherit it. Returns the cgroup, for :func:`remove_cgroup`."""
    v2 = Path("/sys/fs/cgroup")
    controllers = v2 / "cgroup.controllers"
    if controllers.exists() and "cpu" in controllers.read_text().split():
        cg = v2 / f"jlo_bench_{root}"
        cg.mkdir()
        (cg / "cpu.max").write_text(f"{runtime_us} {period_us}")
    else:
        cg = Path("/sys/fs/cgroup/cpu") / f"jlo_bench_{root}"
        cg.mkdir()
        (cg / "cpu.cfs_period_us").write_text(str(period_us))
        (cg / "cpu.cfs_quota_us").write_text(str(runtime_us))
    for pid in tree(root):
        (cg / "cgroup.procs").write_text(str(pid))
    return cg


def remove_cgroup(cg: Path) -> None:
    """Remove a cgroup of :func:`cpu_quota` once its processes are gone (moving any left to the root)."""
    for pid in (cg / "cgroup.procs").read_text().split():
        try:
            (cg.parent / "cgroup.procs").write_text(pid)
        except OSError:
            pass
    cg.rmdir()


def sched_idle(root: int) -> None:
    """Every thread of ``root``'s process tree to SCHED_IDLE (threads started later inherit it)."""
    for pid in tree(root):
        for t in Path(f"/proc/{pid}/task").iterdir():
            try:
                os.sched_setscheduler(int(t.name), os.SCHED_IDLE, os.sched_param(0))
            except OSError:
                pass


def renice(root: int, nice: int) -> None:
    """Every thread of ``root``'s process tree to niceness ``nice`` (Linux: niceness is per thread)."""
    for pid in tree(root):
        for t in Path(f"/proc/{pid}/task").iterdir():
            try:
                os.setpriority(os.PRIO_PROCESS, int(t.name), nice)
            except OSError:
                pass


def thread_name(comm: str) -> str:
    """A thread's group: its name with a number after a last ``.``, ``-`` or ``_`` as ``N``
    (``dds.shm.7411`` -> ``dds.shm.N``; ``python3``, ``tokio-rt-worker`` as they are)."""
    return re.sub(r"([._-])[0-9]+$", r"\1N", comm)


def threads(root: int) -> dict[int, tuple[str, int, int, int]]:
    """Every live thread of ``root``'s process tree: tid -> (process name, CPU ticks, voluntary and
    involuntary context switches so far), from /proc/PID/task/TID/stat and status."""
    out: dict[int, tuple[str, int, int, int]] = {}
    for pid in tree(root):
        try:
            proc = Path(f"/proc/{pid}/comm").read_text().strip()
            tasks = list(Path(f"/proc/{pid}/task").iterdir())
        except OSError:
            continue
        for t in tasks:
            try:
                head, rest = (t / "stat").read_text().rsplit(")", 1)
                f = rest.split()
                status = (t / "status").read_text()
            except (OSError, ValueError):
                continue
            sw = dict(line.split(":\t", 1) for line in status.splitlines() if "ctxt_switches" in line)
            name = f"{proc}/{thread_name(head.split('(', 1)[1])}"
            out[int(t.name)] = (name, int(f[11]) + int(f[12]), int(sw.get("voluntary_ctxt_switches", 0)),
                                int(sw.get("nonvoluntary_ctxt_switches", 0)))
    return out


def thread_rates(before: dict[int, tuple[str, int, int, int]], after: dict[int, tuple[str, int, int, int]],
                 seconds: float) -> dict[str, tuple[int, float, float, float]]:
    """Per thread group (``process/name``) over a window: (threads, cores, voluntary and involuntary
    context switches per second), counting the threads alive at both ends (a thread that started or
    ended inside the window is left out)."""
    acc: dict[str, list[float]] = {}
    for tid, (name, ticks, vol, inv) in after.items():
        if tid not in before or before[tid][0] != name:
            continue
        _, t0, v0, i0 = before[tid]
        a = acc.setdefault(name, [0, 0.0, 0.0, 0.0])
        a[0] += 1
        a[1] += (ticks - t0) / TCK / seconds
        a[2] += (vol - v0) / seconds
        a[3] += (inv - i0) / seconds
    return {k: (int(v[0]), v[1], v[2], v[3]) for k, v in acc.items()}
