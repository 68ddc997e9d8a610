"""Where a process tree spends its CPU: the kernel's CPU-clock sampling (``perf record -e cpu-clock
-p PIDS``, root or ``kernel.perf_event_paranoid <= 1``), for bench_foxglove's ``--perf``.

Each sample is one tick of ``1 / FREQ_HZ`` of CPU time on one of the processes' threads (those they
have when the recording starts), charged to the shared object it was in and the function.
:func:`split` sums one recording's samples into CPU seconds per shared object and per (shared
object, symbol); the caller divides by the cycles the loop ran in the window to get microseconds
per cycle, and compares windows with and without a watcher.
"""

from __future__ import annotations

import re
import subprocess
from collections import Counter
from pathlib import Path

FREQ_HZ = 4000  # samples per second of CPU: a 6 s window of ~1.5 cores is ~36 000 samples

# "  12.34%   1234  libfastcdr.so.2  [.] eprosima::fastcdr::..."
_LINE = re.compile(r"^\s*[\d.]+%\s+(\d+)\s+(\S+)\s+\[([.k])\]\s+(.*\S)\s*$")


def record(data: Path, pids: list[int], seconds: float) -> subprocess.Popen:
    """Start sampling the threads of ``pids`` (a process tree: CPU clock, ``FREQ_HZ``) for ``seconds``
    into ``data``."""
    return subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", str(FREQ_HZ),
                             "-p", ",".join(map(str, pids)),
                             "-o", str(data), "--", "sleep", str(seconds)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def split(data: Path) -> tuple[Counter[str], Counter[tuple[str, str]]]:
    """CPU seconds per shared object and per (shared object, symbol) of one recording."""
    out = subprocess.run(["perf", "report", "-i", str(data), "--stdio", "-n", "--no-children",
                          "--sort", "dso,sym", "-F", "overhead,sample,dso,sym"],
                         capture_output=True, text=True, check=True).stdout
    by_dso: Counter[str] = Counter()
    by_sym: Counter[tuple[str, str]] = Counter()
    for line in out.splitlines():
        m = _LINE.match(line)
        if m:
            by_dso[m[2]] += int(m[1]) / FREQ_HZ
            by_sym[(m[2], m[4])] += int(m[1]) / FREQ_HZ
    return by_dso, by_sym


def record_wakeups(data: Path, pids: list[int], seconds: float) -> subprocess.Popen:
    """Start recording every wake-up that the threads of ``pids`` do (``sched:sched_wakeup`` fires in
    the waker's context) for ``seconds`` into ``data``."""
    return subprocess.Popen(["perf", "record", "-q", "-e", "sched:sched_wakeup", "-p", ",".join(map(str, pids)),
                             "-o", str(data), "--", "sleep", str(seconds)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


_WOKEN = re.compile(r"sched:sched_wakeup:.*?\bcomm=(.+?) pid=(\d+)")


def wakeups(data: Path, groups: dict[str, set[int]]) -> tuple[Counter[str], Counter[str]]:
    """How many threads one recording of :func:`record_wakeups` woke, per group of the woken thread
    (``groups``: thread-id sets; "other" for the rest), and per the woken thread's name in those
    groups (``group: name``, e.g. a Fast DDS shared-memory listener ``dds.shm.<port>``)."""
    text = subprocess.run(["perf", "script", "-i", str(data), "-F", "event,trace"],
                          capture_output=True, text=True, check=False).stdout
    group_of = {t: g for g, ts in groups.items() for t in ts}
    by_group: Counter[str] = Counter()
    by_name: Counter[str] = Counter()
    for line in text.splitlines():
        m = _WOKEN.search(line)
        if m:
            g = group_of.get(int(m[2]), "other")
            by_group[g] += 1
            name = re.sub(r"[.]\d+$", ".N", m[1])  # dds.shm.7411 -> dds.shm.N
            by_name[f"{g}: {name}"] += 1
    return by_group, by_name
