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

from pd_loop import PdController, qos, start_plant, stop


def cyclictest(seconds: float) -> subprocess.Popen | None:
    """``cyclictest -m -p 80 -i 1000`` (Debian package rt-tests) for ``seconds``, beside the run:
    the machine's own wake-up latency at the same period in the same minutes; None if not installed."""
    exe = shutil.which("cyclictest")
    if exe is None:
        return None
    return subprocess.Popen([exe, "-m", "-p", "80", "-i", "1000", "-l", str(int(seconds * 1000)), "-q", "-h", "1000"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def cyclictest_result(proc: subprocess.Popen | None) -> tuple[float, float]:
    """cyclictest's worst wake-up latency [us] (``Max``) and its wake-ups later than 1 ms (the
    histogram's overflows, ``-h 1000``); nan if it did not run."""
    if proc is None:
        return math.nan, math.nan
    out, _ = proc.communicate(timeout=120)
    worst = re.findall(r"Max(?: Latencies)?:\s*(\d+)", out)
    over = re.findall(r"Histogram Overflows:\s*(\d+)", out)
    return (float(max(int(x) for x in worst)) if worst else math.nan,
            float(sum(int(x) for x in over)) if over else math.nan)


def realtime(node, ex, seconds: float, priority: int, raw: bool) -> tuple[list[tuple[float, dict[str, str]]], float,
                                                              tuple[float, float], PdController, list[str]]:
    """Run the plant in realtime mode with the controller, cyclictest beside them. Returns the
    plant's /diagnostics device values with their arrival times (monotonic s), the moment the
    measured window began, cyclictest's worst wake-up and late wake-ups, the controller and its
    scheduling notes."""
    from diagnostic_msgs.msg import DiagnosticArray
    from jlo_msgs_py.realtime import make_realtime

    from jlo_msgs_py import topics

    # The controller process as a real-time process too (all its threads, as the plant's), set up
    # before the plant starts: locking the memory takes up to a second, and done after the first
    # answer it stalled the controller long enough for the drive's watchdog (100 cycles) to trip.
    # SCHED_RESET_ON_FORK: the plant and cyclictest start under the normal scheduler.
    notes, restore = make_realtime(priority, lock_memory=priority > 0)
    proc = start_plant("node.mode:=realtime", f"node.diagnostics_period_s:={DIAG_PERIOD_S}")
    ctrl = PdController(node, raw=raw)
    from rclpy.serialization import deserialize_message

    # The plant's /diagnostics kept as bytes and read after the run: turning a DiagnosticArray of
    # ~50 values into Python objects costs ~1 ms, a stall of this (the controller's) process
    # every diagnostics period if it were done in the loop.
    raw: list[tuple[float, bytes]] = []
    sub = node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                   lambda data: raw.append((time.monotonic(), data)), qos(), raw=True)

    def series() -> list[tuple[float, dict[str, str]]]:
        out = []
        for t, data in raw:
            for st in deserialize_message(data, DiagnosticArray).status:
                if any(kv.key == "jitter_max_us" for kv in st.values):  # the plant's device status
                    out.append((t, {kv.key: kv.value for kv in st.values}))
        return out
    try:
        deadline = time.monotonic() + 60.0
        while ctrl.cycles == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        # No garbage collection pass in the middle of a cycle: what the plant does.
        gc.collect()
        gc.freeze()
        gc.disable()
        # The measured window starts here: the controller has answered and is set up (its
        # start-up, the plant's first cycles before any command and the set-up's own stall are
        # reported apart, as "start-up").
        t_window = time.monotonic()
        ctrl.max_gap_ns, ctrl.gaps_over_2ms, ctrl.last_arrival, ctrl.gaps = 0, 0, 0, []
        ctrl.tracing = True
        cyc = cyclictest(seconds)
        t_end = t_window + seconds
        try:
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.1)
        finally:
            ctrl.tracing = False
            gc.enable()
            gc.unfreeze()
        return series(), t_window, cyclictest_result(cyc), ctrl, notes
    finally:
        restore()
        stop(proc)
        node.destroy_subscription(sub)
        ctrl.close()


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


def print_timeline(diags: list[tuple[float, dict[str, str]]], t_window: float, ctrl: PdController,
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
    gaps = ", ".join(f"{t - t_window:+.2f} s: {g * 1e-3:.0f} us" for t, g in ctrl.gaps[:20])
    print(f"  controller gaps over 2 ms (time from the window's start: length): {gaps or 'none'}")


def report(diags: list[tuple[float, dict[str, str]]], t_window: float, cyc: tuple[float, float], ctrl: PdController,
           notes: list[str], *, seconds: float, hogs: int, loads: tuple[float, float], messages: str) -> float:
    """Print the realtime round's figures; returns the jitter's p99 [us] (bench_ros's target line)."""
    cyc_max, cyc_over = cyc
    rt = diags[-1][1] if diags else {}
    w = window_figures(diags, t_window)
    g = rt.get
    print(f"realtime 1 kHz, {w.get('cycles', math.nan):.0f} cycles in the measured window ({seconds:g} s, "
          "from the moment the controller had answered once and was set up; percentiles over the last 8192 "
          "cycles, max over the window):")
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
    if w.get("commands.faults", 0) or w.get("startup_commands.faults", 0):
        print(f"  DRIVE FAULT ({g('fault_reason', '?')}: {g('fault_detail', '')}; "
              f"{w.get('startup_commands.faults'):.0f} in the start-up, {w.get('commands.faults'):.0f} in the "
              "window): a faulted drive counts no missed cycles, the figures are not valid")
    print(f"  start-up (plant start to the window's start, {w.get('startup_cycles', math.nan):.0f} cycles, "
          f"not in the figures above): missed {w.get('startup_commands.missed_cycles', math.nan):.0f}, late "
          f"{w.get('startup_commands.late_commands', math.nan):.0f}, overruns "
          f"{w.get('startup_overruns', math.nan):.0f}; command delay max since start "
          f"{g('command_delay_max_us', '?')} us, start delay max since start {g('jitter_max_us', '?')} us")
    p99 = float(rt.get("jitter_p99_us", "nan"))
    cycles = w.get("cycles", math.nan)
    missed = w.get("commands.missed_cycles", math.nan)
    worst = w.get("worst_start_us", math.nan)
    print(f"  missed cycles per 10000: {1e4 * missed / cycles:.1f} (target <= 1)")
    print(f"  worst start delay: plant {worst:.0f} us, cyclictest -m -p 80 -i 1000 in the same seconds "
          f"{cyc_max:.0f} us (ratio {worst / cyc_max:.2f}, target <= 2); {hogs} CPU hog(s); load average "
          f"{loads[0]:.2f} before, {loads[1]:.2f} after")
    print(f"  wake-ups more than 1 ms late: plant {w.get('overruns', math.nan):.0f} (overruns), cyclictest "
          f"{cyc_over:.0f}")
    print(f"  controller process: longest gap between two states {ctrl.max_gap_ns * 1e-3:.0f} us, gaps over "
          f"2 ms {ctrl.gaps_over_2ms}; {messages} messages; scheduling: "
          f"{'; '.join(notes) or 'normal'}")
    print_legs(ctrl)
    print_timeline(diags, t_window, ctrl)
    return p99
