"""Whom a set of threads waited behind after they woke: the kernel's scheduler tracepoints
(``perf record -a -e sched:sched_wakeup -e sched:sched_switch``, root or
``kernel.perf_event_paranoid <= -1``), for bench_foxglove's ``--sched``.

For every wake-up of a watched thread (``sched_wakeup``) the time until it was switched in
(``sched_switch`` with it as ``next``) is its wait; the wait is charged to the thread that was
switched out then (``prev``): the one the CPU ran while the woken thread waited, or the idle task
(the CPU was idle: the wait is the wake-up's own latency). :func:`charge` sums the waits per
group of threads (a process tree each, and "other" for everything else on the machine).
"""

from __future__ import annotations

import re
import subprocess
from collections import Counter
from pathlib import Path

_LINE = re.compile(r"^\s*.+?\s+\d+\s+\[\d+\]\s+([\d.]+):\s+sched:(sched_wakeup|sched_switch):\s+(.*)$")
_PID = re.compile(r"\bpid=(\d+)")
_PREV = re.compile(r"prev_pid=(\d+)")
_NEXT = re.compile(r"next_pid=(\d+)")


def threads(pids: list[int]) -> set[int]:
    """The thread ids of the processes ``pids`` now."""
    out: set[int] = set()
    for pid in pids:
        try:
            out |= {int(t.name) for t in Path(f"/proc/{pid}/task").iterdir()}
        except OSError:
            continue
    return out


def record(data: Path, seconds: float) -> subprocess.Popen:
    """Start recording every CPU's wake-ups and switches for ``seconds`` into ``data``."""
    return subprocess.Popen(["perf", "record", "-q", "-a", "-e", "sched:sched_wakeup", "-e", "sched:sched_switch",
                             "-o", str(data), "--", "sleep", str(seconds)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def charge(data: Path, watched: set[int], groups: dict[str, set[int]]) -> dict[str, tuple[float, int]]:
    """{group: (seconds the ``watched`` threads waited behind it, how many waits)}; the groups are
    thread-id sets, "idle" is the idle task, "other" the rest."""
    text = subprocess.run(["perf", "script", "-i", str(data), "-F", "comm,tid,cpu,time,event,trace"],
                          capture_output=True, text=True, check=False).stdout
    group_of = {t: g for g, ts in groups.items() for t in ts}
    woke: dict[int, float] = {}
    waited: Counter[str] = Counter()
    count: Counter[str] = Counter()
    for line in text.splitlines():
        m = _LINE.match(line)
        if m is None:
            continue
        t, event, rest = float(m.group(1)), m.group(2), m.group(3)
        if event == "sched_wakeup":
            pid = _PID.search(rest)
            if pid and int(pid.group(1)) in watched:
                woke.setdefault(int(pid.group(1)), t)
            continue
        nxt, prev = _NEXT.search(rest), _PREV.search(rest)
        if nxt is None or prev is None or int(nxt.group(1)) not in woke:
            continue
        since = woke.pop(int(nxt.group(1)))
        p = int(prev.group(1))
        g = "idle" if p == 0 else group_of.get(p, "other")
        waited[g] += t - since
        count[g] += 1
    return {g: (waited[g], count[g]) for g in waited}
