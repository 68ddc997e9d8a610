"""Stalls of a whole CPU, and which task held it: the machine's floor under every realtime loop.

One probe process per CPU, pinned to it, under SCHED_FIFO at ``--priority`` (above the loops'
50), sleeps ``--interval-us`` at a time on CLOCK_MONOTONIC for ``--seconds`` and notes every
wake-up that came more than ``--threshold-us`` late. At that priority nothing of ours delays the
wake-up: a late one means the CPU ran nothing the scheduler could preempt -- a task inside the
kernel (the kernel here is ``preempt=none``), interrupts off, or the virtual CPU not running.

With ``perf`` (root, or ``kernel.perf_event_paranoid <= -1``) the scheduler's switches and the
local timer interrupts of every CPU are recorded meanwhile (``-k mono``: on the probes' clock), and
each late wake-up is charged to the task that was current on its CPU when the stall began (the
last ``sched_switch`` before it), with its process (``/proc/<tid>/status``'s Tgid) and whether
the CPU took any timer interrupt during the stall (none: the CPU did not take interrupts at all).
Printed: the stalls, their lengths (p50/max), the time between successive ones (median), and the
tasks that held the CPUs. The load average is printed before and after.

    .venv/bin/python bench/bench_cpu_stalls.py [--seconds 15] [--threshold-us 500] [--interval-us 200]
        [--priority 90] [--no-perf]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from children import start, stop

_EVENT = re.compile(r"^\s*(.+?)\s+(\d+)\s+\[(\d+)\]\s+([\d.]+):\s+(\S+):\s*(.*)$")
_NEXT = re.compile(r"next_comm=(.*) next_pid=(\d+)")


def probe(cpu: int, seconds: float, interval_ns: int, threshold_ns: int, priority: int) -> None:
    """The probe on ``cpu`` (a child process): prints ``due_s cpu late_us`` per late wake-up."""
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    clock = time.monotonic_ns
    end = clock() + int(seconds * 1e9)
    due = clock()
    late_ones = []
    wakeups = 0
    while due < end:
        due += interval_ns
        rem = due - clock()
        if rem > 0:
            time.sleep(rem * 1e-9)
        now = clock()
        wakeups += 1
        if now - due > threshold_ns:
            late_ones.append((due, now - due))
            due = now  # a stall of several intervals is one late wake-up, not many
    for due_ns, late_ns in late_ones:
        print(f"{due_ns * 1e-9:.6f} {cpu} {late_ns // 1000}")
    print(f"# cpu{cpu} wakeups {wakeups}", flush=True)


def process_of(tid: int) -> str:
    """``comm`` of the process that thread ``tid`` belongs to (now), or "?"."""
    try:
        status = Path(f"/proc/{tid}/status").read_text()
        tgid = int(re.search(r"^Tgid:\s+(\d+)", status, re.M).group(1))  # type: ignore[union-attr]
        return f"{Path(f'/proc/{tgid}/comm').read_text().strip()} (pid {tgid})"
    except (OSError, AttributeError, ValueError):
        return "?"


def attribute(data: Path, stalls: list[tuple[float, int, int]]) -> list[tuple[str, bool]]:
    """For each stall (due_s, cpu, late_us): (the task current on its CPU as it began, whether the
    CPU took a timer interrupt during it)."""
    text = subprocess.run(["perf", "script", "-i", str(data), "-F", "comm,tid,cpu,time,event,trace"],
                          capture_output=True, text=True, check=False).stdout
    switches: dict[int, list[tuple[float, str]]] = {}
    timers: dict[int, list[float]] = {}
    for line in text.splitlines():
        m = _EVENT.match(line)
        if m is None:
            continue
        cpu, t, event = int(m.group(3)), float(m.group(4)), m.group(5)
        if event == "sched:sched_switch":
            n = _NEXT.search(m.group(6))
            if n is not None:
                switches.setdefault(cpu, []).append((t, f"{n.group(1)}/{n.group(2)}"))
        elif event == "irq_vectors:local_timer_entry":
            timers.setdefault(cpu, []).append(t)
    out = []
    for due, cpu, late_us in stalls:
        before = [name for t, name in switches.get(cpu, []) if t <= due]
        # the probe's own wake-up is due at `due`: the task current then held the CPU
        holder = before[-1] if before else "?"
        end = due + late_us * 1e-6
        ticks = any(due + 20e-6 < t < end - 20e-6 for t in timers.get(cpu, []))
        out.append((holder, ticks))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--threshold-us", type=int, default=500, help="a wake-up later than this is a stall")
    ap.add_argument("--interval-us", type=int, default=200, help="the probes' sleep")
    ap.add_argument("--priority", type=int, default=90, help="the probes' SCHED_FIFO priority")
    ap.add_argument("--no-perf", action="store_true", help="do not record the scheduler (no attribution)")
    ap.add_argument("--probe", type=int, default=-1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.probe >= 0:
        probe(args.probe, args.seconds, args.interval_us * 1000, args.threshold_us * 1000, args.priority)
        return 0
    cpus = sorted(os.sched_getaffinity(0))
    print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {len(cpus)} CPUs, probes at SCHED_FIFO "
          f"{args.priority} sleeping {args.interval_us} us, stall threshold {args.threshold_us} us, "
          f"{args.seconds:g} s", flush=True)
    with tempfile.TemporaryDirectory() as td:
        data = Path(td) / "perf.data"
        perf = None
        if not args.no_perf:
            perf = start(["perf", "record", "-q", "-k", "mono", "-a", "-e", "sched:sched_switch", "-e",
                          "irq_vectors:local_timer_entry", "-o", str(data), "--", "sleep", str(args.seconds + 3)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            time.sleep(1.0)  # perf's own start-up is not measured
        probes = [start([sys.executable, __file__, "--probe", str(c), "--seconds", str(args.seconds),
                         "--interval-us", str(args.interval_us), "--threshold-us", str(args.threshold_us),
                         "--priority", str(args.priority)], stdout=subprocess.PIPE, text=True) for c in cpus]
        outs = [p.communicate()[0] for p in probes]
        for p in probes:
            stop(p)
        if any(p.returncode for p in probes):
            print("a probe failed (SCHED_FIFO needs root or CAP_SYS_NICE)", file=sys.stderr)
            return 2
        if perf is not None:
            perf.wait()
        stalls = sorted((float(d), int(c), int(late)) for out in outs for ln in out.splitlines()
                        if ln and not ln.startswith("#") for d, c, late in [ln.split()])
        who = attribute(data, stalls) if perf is not None and data.exists() else [("?", False)] * len(stalls)
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for (due, cpu, late), (holder, ticks) in zip(stalls, who, strict=True):
        print(f"  {due:.3f} s  cpu{cpu}  {late:5d} us late; held by {holder}"
              + ("" if holder == "?" else f" [{process_of(int(holder.rsplit('/', 1)[1]))}]")
              + ("" if ticks or holder == "?" else "; no timer interrupt on the CPU meanwhile"))
    if not stalls:
        print(f"no stall over {args.threshold_us} us in {args.seconds:g} s")
        return 0
    lengths = sorted(s[2] for s in stalls)
    times = [s[0] for s in stalls]
    gaps = sorted(b - a for a, b in zip(times, times[1:], strict=False))
    median_gap = gaps[len(gaps) // 2] if gaps else float("nan")
    print(f"{len(stalls)} stalls over {args.threshold_us} us in {args.seconds:g} s: length p50 "
          f"{lengths[len(lengths) // 2]} us, max {lengths[-1]} us; median time between them {median_gap:.3f} s")
    held = Counter(h for h, _ in who)
    print("held by: " + ", ".join(f"{h} {n}" for h, n in held.most_common()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
