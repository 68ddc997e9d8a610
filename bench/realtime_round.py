"""The realtime round of ``bench/bench_ros.py``: the plant in realtime mode at 1 kHz against the
bench's PD* controller (:mod:`pd_loop`), ``cyclictest`` beside them, and its report.

The controller's messages are read and written serialized, as the
stack's controller nodes do (``--controller-messages typed``: rclpy message objects). The figures
are the plant's own, as it measures and publishes them on /diagnostics (``jlo_sim.node.PlantNode.spin_realtime``).
The measured window starts once the controller has answered a state (its own real-time set-up
done before the plant starts) and lasts ``--realtime-s``; counters and maxima are over that
window (differences of the plant's /diagnostics every 0.5 s), percentiles over its last 8192
cycles; what happened before it (discovery, the first commands) is printed apart as start-up.
Where the misses fall is printed too: every 0.5 s period with a miss, a late command, an
overrun or a late start, the controller's gaps over 2 ms, and the round trip's legs as the
controller sees them (state arrival, answer).

* jitter: the moment a cycle's step begins minus its deadline. The plant sleeps in the
  executor until ``node.realtime_busy_wait_s`` (200 us) before the deadline, then BUSY-WAITS
  on CLOCK_MONOTONIC, so whenever it reaches the busy part in time the step starts within the
  clock-poll granularity (p50 well below 1 us: that is what a busy wait buys, not a typo);
  the tail is OS preemption on the shared cores and callbacks that ran into the busy part.
  The CPU cost of the busy wait is printed (busy %: share of wall time spent polling; cpu %:
  the plant process's whole CPU use, DDS threads included, in % of one core);
* publish latency: /jlo/state of the new cycle handed to DDS minus the deadline (the step's
  physics and message building included): when the controller can start on the cycle;
* command delay: the controller's answer taken in minus its state sent (round trip as the
  plant sees it). A command not in by 30 us before the deadline is handled after the step:
  "late" counts every command for an already stepped cycle (applied in the next cycle if at
  most 2 cycles old, else dropped), "missed" every cycle stepped without its own command
  (the previous one held). One late answer: one late, one missed; a stall of n cycles (the
  plant then catches up back to back): n missed and up to n late. A drive watchdog fault
  means 100 cycles in a row without a command (a 100 ms stall of the controller);
* overruns: cycles that started more than one period late (then stepped back to back).
"""

from __future__ import annotations

import gc
import math
import re
import shutil
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from children import start, stop
from pd_loop import REPO, VENV_BIN, PdController, qos, start_plant

HIST_US = 3000  # cyclictest's histogram: 1 us buckets up to this, later wake-ups counted as overflows
POLL_GUARD_US = 30  # the plant's busy part stops taking commands in this long before the deadline


def cyclictest(seconds: float) -> subprocess.Popen | None:
    """``cyclictest -m -p 80 -i 1000`` (Debian package rt-tests) for ``seconds``, beside the run:
    the machine's own wake-up latency at the same period in the same minutes; None if not installed."""
    exe = shutil.which("cyclictest")
    if exe is None:
        return None
    return start([exe, "-m", "-p", "80", "-i", "1000", "-l", str(int(seconds * 1000)), "-q", "-h", str(HIST_US)],
                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@dataclass
class Cyclic:
    """cyclictest's result: worst wake-up latency [us], wake-ups later than 1 ms, and the
    histogram (count per 1 us bucket, ``hist[i]`` = latency i us; ``overflows`` beyond HIST_US)."""

    worst_us: float = math.nan
    over_1ms: float = math.nan
    hist: list[int] = field(default_factory=list)
    overflows: int = 0

    @property
    def wakeups(self) -> int:
        return sum(self.hist) + self.overflows

    def later_than(self, us: float) -> int:
        """Wake-ups later than ``us``."""
        return sum(c for i, c in enumerate(self.hist) if i > us) + self.overflows


def cyclictest_result(proc: subprocess.Popen | None) -> Cyclic:
    """Parse cyclictest's output (nan / empty if it did not run)."""
    if proc is None:
        return Cyclic()
    out, _ = proc.communicate(timeout=120)
    stop(proc)
    worst = re.findall(r"Max(?: Latencies)?:\s*(\d+)", out)
    over = re.findall(r"Histogram Overflows:\s*(\d+)", out)
    hist = [0] * HIST_US
    for line in out.splitlines():
        m = re.match(r"^(\d{6})\s+(\d+)", line)
        if m and int(m.group(1)) < HIST_US:
            hist[int(m.group(1))] += int(m.group(2))
    n_over = sum(int(x) for x in over) if over else 0
    return Cyclic(float(max(int(x) for x in worst)) if worst else math.nan,
                  float(sum(hist[1000:]) + n_over) if over else math.nan, hist, n_over)


@dataclass
class Run:
    """One realtime window: the plant's /diagnostics device values with their arrival times
    (monotonic s), the window's start, cyclictest beside it, the bench's controller (None: the
    stack's controller executable ran) and the controller's scheduling notes."""

    diags: list[tuple[float, dict[str, str]]]
    t_window: float
    cyc: Cyclic
    ctrl: PdController | None
    notes: list[str]
    label: str = ""
    loads: tuple[float, float] = (math.nan, math.nan)


def _ros2(root: Path) -> str:
    return str(root / ".venv" / "bin" / "ros2") if root != REPO else str(VENV_BIN / "ros2")


def start_stack_controller(root: Path, log: Path) -> subprocess.Popen:
    """``ros2 run jlo_controller pd_star --with-reference`` of the checkout ``root``: the stack's own
    controller executable, its scheduling as shipped (node.realtime_priority -1: as the plant)."""
    return start([_ros2(root), "run", "jlo_controller", "pd_star", "--with-reference"], cwd=root,
                 stdout=subprocess.DEVNULL, stderr=log.open("w"))


def realtime(node, ex, seconds: float, priority: int, raw: bool, *, root: Path = REPO, controller: str = "bench",
             work: Path | None = None, on_settled: Callable[[Callable[[float], None]], None] | None = None) -> Run:
    """Run the plant of the checkout ``root`` in realtime mode with a controller, cyclictest beside
    them, for one window of ``seconds``. ``controller`` "bench": :class:`pd_loop.PdController` in
    this process, real-time by the stack's own set-up (:func:`jlo_controller.scheduling.follow_plant`
    with ``priority``; 0 = none); "stack": the stack's pd_star executable of ``root``.
    ``on_settled(spin)`` runs once the loop has settled, before the measured window (a watcher
    started beside the running loop, e.g. :class:`live_view.LiveView`); ``spin(s)`` turns this
    process's executor (the bench's controller) for ``s`` seconds."""
    from diagnostic_msgs.msg import DiagnosticArray
    from jlo_controller.scheduling import follow_plant
    from jlo_msgs_py.realtime import adopt_new_threads
    from rclpy.serialization import deserialize_message

    from jlo_msgs_py import topics

    # The bench's controller is set up before the plant starts, by the code the stack's controllers
    # run (memory locked in the background); SCHED_RESET_ON_FORK: the plant and cyclictest start
    # under the normal scheduler.
    # The stack's controller is started first too, and the plant once it is up (configured and
    # active): its real-time set-up then happens as in a launch, while it already answers the
    # plant's cycles (it asks the plant for its mode first), so a stall of that set-up shows as
    # late commands or a drive watchdog fault in the start-up.
    sched = follow_plant(node, priority) if controller == "bench" else None
    log = (work or Path("/tmp")) / f"bench_ros_controller_{time.monotonic_ns()}.log"
    stack = start_stack_controller(root, log) if controller == "stack" else None
    if stack is not None:
        t_end = time.monotonic() + 90.0
        while time.monotonic() < t_end and stack.poll() is None and "active: commanding" not in (
                log.read_text(errors="replace") if log.exists() else ""):
            time.sleep(0.2)
    proc = start_plant("node.mode:=realtime", f"node.diagnostics_period_s:={DIAG_PERIOD_S}", root=root)
    ctrl = PdController(node, raw=raw) if controller == "bench" else None

    # The plant's /diagnostics kept as bytes and read after the run: turning a DiagnosticArray of
    # ~50 values into Python objects costs ~1 ms, a stall of this (the controller's) process
    # every diagnostics period if it were done in the loop.
    raw_diags: list[tuple[float, bytes]] = []
    sub = node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                   lambda data: raw_diags.append((time.monotonic(), data)), qos(), raw=True)

    def series(items: list[tuple[float, bytes]]) -> list[tuple[float, dict[str, str]]]:
        out = []
        for t, data in items:
            for st in deserialize_message(data, DiagnosticArray).status:
                if any(kv.key == "jitter_max_us" for kv in st.values):  # the plant's device status
                    out.append((t, {kv.key: kv.value for kv in st.values}))
        return out

    def spin(until: float) -> None:
        next_adopt = 0.0
        while time.monotonic() < until:
            ex.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if now >= next_adopt:  # as spin_events does in the stack's controllers
                next_adopt = now + 1.0
                adopt_new_threads()
    try:
        deadline = time.monotonic() + 90.0
        if ctrl is not None:
            while ctrl.cycles == 0 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.1)
            notes = list(sched.notes) if sched is not None else []
        else:
            notes = _stack_ready(node, ex, stack, log, deadline, raw_diags, series)
        spin(time.monotonic() + 1.0)  # the memory lock (in the background) done, the loop settled
        if on_settled is not None:
            on_settled(lambda s: spin(time.monotonic() + s))
            spin(time.monotonic() + 1.0)  # settled with the watcher too
        # No garbage collection pass in the middle of a cycle: what the plant does.
        gc.collect()
        gc.freeze()
        gc.disable()
        # The measured window starts here: the controller has answered and is set up (its
        # start-up, the plant's first cycles before any command and the set-up's own stall are
        # reported apart, as "start-up").
        t_window = time.monotonic()
        if ctrl is not None:
            ctrl.max_gap_ns, ctrl.gaps_over_2ms, ctrl.last_arrival, ctrl.gaps = 0, 0, 0, []
            ctrl.tracing = True
        cyc = cyclictest(seconds)
        try:
            spin(t_window + seconds)
        finally:
            if ctrl is not None:
                ctrl.tracing = False
            gc.enable()
            gc.unfreeze()
        return Run(series(raw_diags), t_window, cyclictest_result(cyc), ctrl, notes or ["normal"])
    finally:
        if stack is not None:
            stop(stack)
        if sched is not None:
            sched.restore()
        stop(proc)
        node.destroy_subscription(sub)
        if ctrl is not None:
            ctrl.close()


def _stack_ready(node, ex, stack: subprocess.Popen, log: Path, deadline: float, raw_diags: list[Any],
                 series: Any) -> list[str]:
    """Wait until the stack's controller has set up its scheduling (its log line) and the plant
    takes its commands; a drive that faulted meanwhile (a controller's set-up stalling it past the
    drive's watchdog) is reset first, and the fault named in the notes."""
    from std_srvs.srv import Trigger

    from jlo_msgs_py import topics

    line = ""
    while time.monotonic() < deadline and stack.poll() is None:
        ex.spin_once(timeout_sec=0.1)
        text = log.read_text(errors="replace") if log.exists() else ""
        found = [ln for ln in text.splitlines() if "realtime scheduling" in ln]
        if found:
            line = found[0].split("]: ", 1)[-1]
            break
    notes = [line or "no realtime scheduling line from the controller"]
    t_settle = time.monotonic() + 1.5
    while time.monotonic() < t_settle:
        ex.spin_once(timeout_sec=0.1)
    last = series(raw_diags[-1:])
    state = last[-1][1].get("drive_state", "?") if last else "?"
    if state == "fault":
        notes.append(f"the drive faulted during the controller's start-up ({last[-1][1].get('fault_reason', '?')}), "
                     "reset before the window")
        cli = node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)
        if cli.wait_for_service(timeout_sec=10.0):
            fut = cli.call_async(Trigger.Request())
            t_end = time.monotonic() + 10.0
            while not fut.done() and time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.1)
        node.destroy_client(cli)
        t_settle = time.monotonic() + 2.0
        while time.monotonic() < t_settle:
            ex.spin_once(timeout_sec=0.1)
    return notes


DIAG_PERIOD_S = 0.5
COUNTERS = ("commands.missed_cycles", "commands.late_commands", "overruns", "commands.faults")


def _f(values: dict[str, str], key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return math.nan


def window_figures(diags: list[tuple[float, dict[str, str]]], t_window: float) -> dict[str, float]:
    """Counters over the measured window: from the first /diagnostics after ``t_window`` (the
    base) to the last one; worst start delay = the largest per-period maximum after the base;
    ``startup_*`` = the counters of the base (everything since the plant started)."""
    inside = [(t, v) for t, v in diags if t >= t_window]
    if len(inside) < 2:
        return {}
    (_, base), (_, last) = inside[0], inside[-1]
    out = {"cycles": _f(last, "cycle") - _f(base, "cycle"),
           "startup_cycles": _f(base, "cycle"),
           "worst_start_us": max(_f(v, "jitter_period_max_us") for _, v in inside[1:]),
           "worst_command_delay_us": max(_f(v, "command_delay_period_max_us") for _, v in inside[1:])}
    if math.isnan(out["worst_start_us"]):  # a plant without per-period maxima (an older checkout)
        out["worst_start_us"] = _f(last, "jitter_max_us")  # since its start
        out["worst_command_delay_us"] = _f(last, "command_delay_max_us")
    for key in COUNTERS:
        out[key] = _f(last, key) - _f(base, key)
        out["startup_" + key] = _f(base, key)
    return out


def print_legs(ctrl: PdController) -> None:
    """The round trip's legs as the controller sees them, per state in the window (one clock,
    CLOCK_MONOTONIC, for both processes): *arrival* = the state taken in by the controller's
    callback minus (its stamp + the smallest such offset seen: the fastest arrival counts 0), and
    *answer* = the command handed to DDS minus that arrival. Percentiles and max [us]; then the
    states whose answer went out more than ``LATE_US`` after the fastest arrival, by which leg
    took longer."""
    import numpy as np

    tr = ctrl.trace[:ctrl.n_trace]
    if len(tr) < 100:
        return
    off = tr[:, 1] - tr[:, 0]
    arrival = (off - off.min()) * 1e-3
    answer = (tr[:, 2] - tr[:, 1]) * 1e-3

    def pct(x: np.ndarray) -> str:
        p50, p99, p999 = np.percentile(x, (50, 99, 99.9))
        return f"p50 {p50:.0f}, p99 {p99:.0f}, p99.9 {p999:.0f}, max {x.max():.0f} us"

    late = arrival + answer > LATE_US
    by_arrival = int(np.sum(late & (arrival >= answer)))
    print(f"  controller's view of {len(tr)} states: arrival (after the fastest) {pct(arrival)}; answer (callback "
          f"to command sent) {pct(answer)}; answered more than {LATE_US} us after the fastest arrival: "
          f"{int(late.sum())} ({by_arrival} mostly a late arrival, {int(late.sum()) - by_arrival} mostly a slow "
          "answer)")


LATE_US = 500


def print_timeline(diags: list[tuple[float, dict[str, str]]], t_window: float, ctrl: PdController | None,
                   max_rows: int = 40) -> None:
    """Where the misses fall: every diagnostics period (DIAG_PERIOD_S) in which a cycle was
    missed, a command came late, a cycle overran or a step started more than 1 ms late, with its
    time from the window's start (negative: start-up), and the controller's gaps over 2 ms."""
    rows = []
    for (_, prev), (t, cur) in zip(diags, diags[1:], strict=False):
        d = [_f(cur, k) - _f(prev, k) for k in COUNTERS]
        jmax = _f(cur, "jitter_period_max_us")
        if any(x > 0 for x in d) or jmax > 1000:
            rows.append(f"    {t - t_window:+7.2f} s  cycle {cur.get('cycle', '?'):>6}: missed {d[0]:.0f}, late "
                        f"{d[1]:.0f}, overruns {d[2]:.0f}; worst start {jmax:.0f} us, worst command delay "
                        f"{_f(cur, 'command_delay_period_max_us'):.0f} us")
    print(f"  periods of {DIAG_PERIOD_S:g} s with a miss, a late command, an overrun or a start > 1 ms late "
          f"({len(rows)} of {max(0, len(diags) - 1)}; time from the window's start):")
    for r in rows[:max_rows]:
        print(r)
    if len(rows) > max_rows:
        print(f"    ... {len(rows) - max_rows} more")
    if ctrl is not None:
        gaps = ", ".join(f"{t - t_window:+.2f} s: {g * 1e-3:.0f} us" for t, g in ctrl.gaps[:20])
        print(f"  controller gaps over 2 ms (time from the window's start: length): {gaps or 'none'}")


def floor(run: Run, w: dict[str, float]) -> tuple[float, float, float]:
    """The machine's own floor for the missed-cycle target, in the window's seconds: a cycle is
    missed when the controller's answer comes later than the loop's slack, i.e. the period minus
    the plant's publish latency (p50), the round trip's usual command delay (p50) and the busy
    part's guard. Returns (that slack [us], cyclictest's wake-ups later than it per 10 000 (a
    process woken like cyclictest, once per cycle), the same for the round trip's three wake-ups
    per cycle (the controller's DDS thread and executor, the plant's DDS thread), as if
    independent); nan without cyclictest."""
    rt = run.diags[-1][1] if run.diags else {}
    slack = 1000.0 - POLL_GUARD_US - _f(rt, "publish_latency_p50_us") - _f(rt, "command_delay_p50_us")
    n = run.cyc.wakeups
    if not n or math.isnan(slack):
        return slack, math.nan, math.nan
    p = run.cyc.later_than(slack) / n
    return slack, 1e4 * p, 1e4 * (1.0 - (1.0 - p) ** 3)


def report(run: Run, *, seconds: float, hogs: int, messages: str) -> dict[str, float]:
    """Print the realtime window's figures; returns its summary (missed per 10 000, worst start,
    cyclictest, floor, load, the jitter's p99)."""
    diags, t_window, ctrl = run.diags, run.t_window, run.ctrl
    rt = diags[-1][1] if diags else {}
    w = window_figures(diags, t_window)
    g = rt.get
    title = f"realtime 1 kHz{' ' + run.label if run.label else ''}"
    print(f"{title}, {w.get('cycles', math.nan):.0f} cycles in the measured "
          f"window ({seconds:g} s, from the moment the controller had answered once and was set up; percentiles over "
          "the last 8192 cycles, max over the window):")
    print(f"  jitter (step start - deadline): p50 {g('jitter_p50_us', '?')} us, p99 {g('jitter_p99_us', '?')} us, "
          f"max {w.get('worst_start_us', math.nan):.0f} us; overruns {w.get('overruns', math.nan):.0f}")
    print(f"  publish latency (/jlo/state sent - deadline): p50 {g('publish_latency_p50_us', '?')} us, "
          f"p99 {g('publish_latency_p99_us', '?')} us")
    print(f"  command delay (command in - state out): p50 {g('command_delay_p50_us', '?')} us, "
          f"p99 {g('command_delay_p99_us', '?')} us, max {w.get('worst_command_delay_us', math.nan):.0f} us")
    print(f"  commands late {w.get('commands.late_commands', math.nan):.0f}, cycles missed "
          f"{w.get('commands.missed_cycles', math.nan):.0f}, drive {g('drive_state', '?')}; busy wait "
          f"{g('busy_wait_percent', '?')} % of wall time, plant CPU {g('cpu_percent', '?')} % of a core (last "
          f"diagnostics period), rtf {g('real_time_factor', '?')}")
    if w.get("commands.faults", 0):
        print(f"  DRIVE FAULT in the window ({g('fault_reason', '?')}: {g('fault_detail', '')}): a faulted drive "
              "counts no missed cycles, the figures are not valid")
    print(f"  start-up (plant start to the window's start, {w.get('startup_cycles', math.nan):.0f} cycles, "
          f"not in the figures above): missed {w.get('startup_commands.missed_cycles', math.nan):.0f}, late "
          f"{w.get('startup_commands.late_commands', math.nan):.0f}, overruns "
          f"{w.get('startup_overruns', math.nan):.0f}, drive faults {w.get('startup_commands.faults', math.nan):.0f}; "
          f"command delay max since start {g('command_delay_max_us', '?')} us, start delay max since start "
          f"{g('jitter_max_us', '?')} us")
    cycles = w.get("cycles", math.nan)
    missed = w.get("commands.missed_cycles", math.nan)
    worst = w.get("worst_start_us", math.nan)
    cyc = run.cyc
    slack, floor1, floor3 = floor(run, w)
    per10k = 1e4 * missed / cycles if cycles else math.nan
    print(f"  missed cycles per 10000: {per10k:.1f} (target <= 1)")
    print(f"  the machine's floor in the same seconds: cyclictest woke later than the loop's slack ({slack:.0f} us = "
          f"1000 - {POLL_GUARD_US} guard - publish latency p50 - command delay p50) {cyc.later_than(slack)} times in "
          f"{cyc.wakeups}: {floor1:.1f} per 10000 for one such wake-up per cycle, {floor3:.1f} for the round trip's "
          "three (controller's DDS thread and executor, plant's DDS thread)")
    print(f"  worst start delay: plant {worst:.0f} us, cyclictest -m -p 80 -i 1000 in the same seconds "
          f"{cyc.worst_us:.0f} us (ratio {worst / cyc.worst_us:.2f}, target <= 2); {hogs} CPU hog(s); load average "
          f"{run.loads[0]:.2f} before, {run.loads[1]:.2f} after")
    print(f"  wake-ups more than 1 ms late: plant {w.get('overruns', math.nan):.0f} (overruns), cyclictest "
          f"{cyc.over_1ms:.0f}")
    if ctrl is not None:
        print(f"  controller (this process, {messages} messages): longest gap between two states "
              f"{ctrl.max_gap_ns * 1e-3:.0f} us, gaps over 2 ms {ctrl.gaps_over_2ms}; scheduling: "
              f"{'; '.join(run.notes)}")
        print_legs(ctrl)
    else:
        print(f"  controller (ros2 run jlo_controller pd_star --with-reference): {'; '.join(run.notes)}")
    print_timeline(diags, t_window, ctrl)
    return {"cycles": cycles, "missed": missed, "per10k": per10k, "worst_us": worst, "cyc_worst_us": cyc.worst_us,
            "floor1": floor1, "floor3": floor3, "slack_us": slack, "load0": run.loads[0], "load1": run.loads[1],
            "p99": float(rt.get("jitter_p99_us", "nan")), "faults": w.get("commands.faults", math.nan)}


def print_side_by_side(rows: list[tuple[str, dict[str, float]]]) -> None:
    """One line per window, in the order they ran, then the totals per label."""
    print(f"{'window':<28} {'cycles':>7} {'missed':>6} {'/10000':>7} {'floor 1':>8} {'floor 3':>8} "
          f"{'worst start':>11} {'cyclictest':>10} {'ratio':>6} {'load':>11}")
    for label, r in rows:
        print(f"{label:<28} {r['cycles']:>7.0f} {r['missed']:>6.0f} {r['per10k']:>7.1f} {r['floor1']:>8.1f} "
              f"{r['floor3']:>8.1f} {r['worst_us']:>9.0f}us {r['cyc_worst_us']:>8.0f}us "
              f"{r['worst_us'] / r['cyc_worst_us']:>6.2f} {r['load0']:>5.2f}-{r['load1']:<5.2f}")
    labels = list(dict.fromkeys(label.split(" #")[0] for label, _ in rows))
    if len(labels) > 1:
        for lab in labels:
            rs = [r for label, r in rows if label.split(" #")[0] == lab]
            cyc = sum(r["cycles"] for r in rs)
            mis = sum(r["missed"] for r in rs)
            print(f"  {lab}: {mis:.0f} missed of {cyc:.0f} = {1e4 * mis / cyc:.1f} per 10000 (floor for one wake-up "
                  f"per cycle {sum(r['floor1'] * r['cycles'] for r in rs) / cyc:.1f}, for three "
                  f"{sum(r['floor3'] * r['cycles'] for r in rs) / cyc:.1f}); worst start "
                  f"{max(r['worst_us'] for r in rs):.0f} us vs cyclictest {max(r['cyc_worst_us'] for r in rs):.0f} us")
