"""ROS-side benchmark of the plant node, measured side by side in one run.

1. raw rclpy ping-pong: round trips per second between two processes (JointState both ways,
   EventsExecutor), the ceiling of any lock-step loop over DDS on this machine;
2. lock-step closed loop: ``ros2 run jlo_sim plant`` (lockstep, all topics on) against a PD*
   controller (Eq. 5.12) in this process: control cycles per wall second, i.e. simulated seconds
   per wall second at 1 kHz, and its ratio to the ping-pong rate;
3. realtime mode at 1 kHz with the same law (its messages read and written serialized, as the
   stack's controller nodes do; ``--controller-messages typed`` for rclpy message objects), as the
   plant itself measures and publishes it on /diagnostics (``jlo_sim.node.PlantNode.spin_realtime``).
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

Targets: lock-step >= 2x real time and >= 60 % of the ping-pong rate; p99 <= 200 us
(the jitter's p99; the publish latency's p99 is printed next to it).
Rounds 1 and 2 alternate (``--rounds``) so that both see the same machine load.

    .venv/bin/python bench/bench_ros.py [--cycles 5000] [--rounds 2] [--realtime-s 6]
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def _qos():
    from jlo_sim.node import qos_profile

    from jlo_msgs_py import topics

    return qos_profile(topics.CYCLE_QOS)


# ---- ping-pong ----------------------------------------------------------------------------------
def echo_main(gid: bool = False) -> int:
    """The other end of the ping-pong: answers every /bench/ping with a /bench/pong. With ``gid``
    (topics /bench/ping_gid, /bench/pong_gid) it subscribes as the plant takes its commands, with
    the publisher's GID (:class:`jlo_msgs_py.endpoint.GidSubscription`, the ping read from its bytes):
    the two ping-pong rates side by side are the cost of telling sources apart by endpoint."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_echo_gid" if gid else "bench_echo")
    q = _qos()
    suffix = "_gid" if gid else ""
    pub = node.create_publisher(JointState, "/bench/pong" + suffix, q)
    out = JointState()
    out.name = ["motor"]

    def on_ping(msg: JointState) -> None:
        out.header.stamp = msg.header.stamp
        out.velocity = [msg.position[0]]
        pub.publish(out)

    if gid:
        from jlo_controller.cdr import joint_state_arrays
        from jlo_msgs_py.endpoint import GidSubscription

        from jlo_msgs_py import convert

        def on_raw(raw: bytes, _gid: bytes) -> None:  # read from the bytes, as the plant does
            stamp, pos, _v, _e = joint_state_arrays(raw)
            out.header.stamp = convert.time_from_ns(stamp)
            out.velocity = [pos[0]]
            pub.publish(out)

        GidSubscription(node, JointState, "/bench/ping" + suffix, q, on_raw)
    else:
        node.create_subscription(JointState, "/bench/ping", on_ping, q)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except BaseException:  # SIGINT / shutdown ends the helper
        pass
    return 0


def ping_pong(node, ex, n: int, suffix: str = "") -> float:
    """Round trips per second over ``n`` round trips (after a warm-up of 200)."""
    from sensor_msgs.msg import JointState

    q = _qos()
    pub = node.create_publisher(JointState, "/bench/ping" + suffix, q)
    msg = JointState()
    msg.name = ["motor", "ankle"]
    msg.velocity = [0.0, 0.0]
    msg.effort = [0.0, 0.0]
    state = {"count": 0, "t0": 0.0}
    warm = 200

    def on_pong(_m) -> None:
        state["count"] += 1
        if state["count"] == warm:
            state["t0"] = time.perf_counter()
        if state["count"] >= warm + n:
            return  # done: let the exchange die out
        msg.position = [float(state["count"]), 0.0]
        pub.publish(msg)

    sub = node.create_subscription(JointState, "/bench/pong" + suffix, on_pong, q)
    deadline = time.monotonic() + 30.0
    while (pub.get_subscription_count() == 0 or node.count_publishers("/bench/pong" + suffix) == 0) and \
            time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    # Kick off; resend the first ping until the echo's reader is matched both ways.
    while state["count"] == 0 and time.monotonic() < deadline:
        msg.position = [0.0, 0.0]
        pub.publish(msg)
        t_kick = time.monotonic()
        while state["count"] == 0 and time.monotonic() - t_kick < 0.2:
            ex.spin_once(timeout_sec=0.05)
    while state["count"] < warm + n:
        ex.spin_once(timeout_sec=1.0)
    rate = n / (time.perf_counter() - state["t0"])
    node.destroy_subscription(sub)
    node.destroy_publisher(pub)
    return rate


# ---- the plant in a subprocess, a controller here ---------------------------------------------
TRACE_MAX = 400_000  # states traced (400 s at 1 kHz)


class PdController:
    """PD* law of Eq. 5.12 (k_p = 100 rad/s/Nm on the torque error; the D term is left out as in
    the stack's tests), reference: 2 Nm. Answers every /jlo/state, re-answers re-sent ones.

    ``raw`` False: rclpy message objects both ways (the lock-step rounds, comparable with earlier
    figures); True: as the stack's controller nodes do it (``jlo_controller.cdr``: the few numbers
    read from the serialized state, a pre-serialized command patched in place; ~20 us less each
    way)."""

    def __init__(self, node, raw: bool = False) -> None:
        import numpy as np
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import topics

        q = _qos()
        self.pub = node.create_publisher(JointState, topics.COMMAND, q)
        self.cmd = JointState()
        self.cmd.name = ["motor"]
        self.cmd.header.frame_id = "bench_pd"
        self.cycles = 0
        self.last_ns = -1
        self.t_first = 0.0
        self.t_mark = 0.0
        self.mark_at = 0
        self.closed = False
        self.node = node
        self.tracing = False
        # arrival of each new state in this process (monotonic ns): the controller side's stalls
        self.last_arrival = 0
        self.max_gap_ns = 0
        self.gaps_over_2ms = 0
        self.gaps: list[tuple[float, int]] = []  # (monotonic s, gap ns) of the gaps over 2 ms
        # per new state while tracing: its stamp, when it arrived here and when the answer was
        # handed to DDS (monotonic ns, the plant's clock too): the round trip's legs (print_legs)
        self.trace = np.zeros((TRACE_MAX, 3), dtype=np.int64)
        self.n_trace = 0
        if raw:
            from jlo_controller.cdr import CommandWriter, decode_joint_state

            self._decode = decode_joint_state
            self._writer = CommandWriter("bench_pd")
            self.sub = node.create_subscription(JointState, topics.STATE, self.on_state_raw, q, raw=True)
        else:
            self.sub = node.create_subscription(JointState, topics.STATE, self.on_state, q)

    def close(self) -> None:
        self.closed = True
        self.node.destroy_subscription(self.sub)
        self.node.destroy_publisher(self.pub)

    def _new_state(self, ns: int) -> bool:
        """Count a new state (not a re-sent one) and its arrival; True if it is new."""
        if ns == self.last_ns:
            return False
        self.last_ns = ns
        self.cycles += 1
        now = time.monotonic_ns()
        if self.last_arrival:
            gap = now - self.last_arrival
            if gap > self.max_gap_ns:
                self.max_gap_ns = gap
            if gap > 2_000_000:
                self.gaps_over_2ms += 1
                self.gaps.append((now * 1e-9, gap))
        self.last_arrival = now
        if self.cycles == self.mark_at:
            self.t_mark = time.perf_counter()
        return True

    def _traced(self, ns: int) -> None:
        if self.tracing and self.n_trace < TRACE_MAX:
            row = self.trace[self.n_trace]
            row[0], row[1], row[2] = ns, self.last_arrival, time.monotonic_ns()
            self.n_trace += 1

    def on_state(self, msg) -> None:
        if self.closed:  # the EventsExecutor may still deliver a state queued before close()
            return
        stamp = msg.header.stamp
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        new = self._new_state(ns)
        self.cmd.header.stamp = stamp
        self.cmd.velocity = [100.0 * (2.0 - msg.effort[1])]
        self.pub.publish(self.cmd)
        if new:
            self._traced(ns)

    def on_state_raw(self, raw: bytes) -> None:
        if self.closed:
            return
        ns, _p, _v, effort = self._decode(raw)
        new = self._new_state(ns)
        self.pub.publish(self._writer.serialize(ns, 100.0 * (2.0 - effort[1])))
        if new:
            self._traced(ns)


def start_plant(*params: str) -> subprocess.Popen:
    args = [str(VENV_BIN / "ros2"), "run", "jlo_sim", "plant", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def lockstep(node, ex, n: int, *extra: str) -> float:
    """Control cycles per wall second over n cycles after a 500-cycle warm-up (1 kHz: = RTF)."""
    warm = 500
    proc = start_plant(f"node.max_cycles:={warm + n + 10}", "node.lockstep_resend_timeout_s:=0.02", *extra)
    ctrl = PdController(node)
    ctrl.mark_at = warm
    try:
        deadline = time.monotonic() + 120.0
        while ctrl.cycles < warm + n and time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.5)
        if ctrl.cycles < warm + n:
            err = proc.stderr.read() if proc.poll() is not None else ""
            raise RuntimeError(f"lock-step stalled at {ctrl.cycles} cycles: {err}")
        return n / (time.perf_counter() - ctrl.t_mark)
    finally:
        stop(proc)
        ctrl.close()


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
                                   lambda data: raw.append((time.monotonic(), data)), _qos(), raw=True)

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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000, help="cycles per lock-step / ping-pong round")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--realtime-s", type=float, default=6.0, help="wall seconds of the realtime run")
    ap.add_argument("--realtime-only", action="store_true",
                    help="skip the ping-pong and lock-step rounds (e.g. a 60 s realtime run, or against an older "
                         "plant: run this script with that checkout's venv python)")
    ap.add_argument("--hogs", type=int, default=0, help="busy-loop processes beside the realtime run")
    ap.add_argument("--controller-priority", type=int, default=50,
                    help="SCHED_FIFO priority of this (the controller's) process in the realtime run; 0 = none")
    ap.add_argument("--controller-messages", choices=("raw", "typed"), default="raw",
                    help="the realtime run's controller: raw = serialized bytes as the stack's controller nodes "
                         "(jlo_controller.cdr), typed = rclpy message objects")
    ap.add_argument("--role", default="main", help=argparse.SUPPRESS)
    args = ap.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if args.role in ("echo", "echo-gid"):
        return echo_main(gid=args.role == "echo-gid")

    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ["PATH"] = f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}"
        import rclpy
        from rclpy.experimental import EventsExecutor

        rclpy.init()
        node = rclpy.create_node("bench_ros")
        ex = EventsExecutor()
        ex.add_node(node)
        echo = subprocess.Popen([sys.executable, __file__, "--role", "echo"], cwd=REPO)
        echo_gid = subprocess.Popen([sys.executable, __file__, "--role", "echo-gid"], cwd=REPO)
        print(f"bench_ros: domain {domain}, {os.cpu_count()} CPUs, load average "
              f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
        print(f"{'round':>5} {'ping-pong rt/s':>15} {'with GID sub':>13} {'lock-step cyc/s':>16} {'RTF':>6} "
              f"{'lockstep/pingpong':>18} {'keep-last cyc/s':>16}", flush=True)
        ratios, rtfs = [], []
        try:
            for r in range(0 if args.realtime_only else args.rounds):
                pp = ping_pong(node, ex, args.cycles)
                ppg = ping_pong(node, ex, args.cycles, "_gid")
                ls = lockstep(node, ex, args.cycles)
                ls_kl = lockstep(node, ex, args.cycles, "node.lockstep_keep_all:=false")
                rtfs.append(ls / 1000.0)
                ratios.append(ls / pp)
                print(f"{r + 1:>5} {pp:>15.0f} {ppg:>13.0f} {ls:>16.0f} {ls / 1000.0:>6.2f} {ls / pp:>17.0%} "
                      f"{ls_kl:>16.0f}", flush=True)
        finally:
            stop(echo)
            stop(echo_gid)
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
        load0 = os.getloadavg()
        try:
            diags, t_window, (cyc_max, cyc_over), ctrl, ctrl_notes = realtime(
                node, ex, args.realtime_s, args.controller_priority, args.controller_messages == "raw")
        finally:
            for h in hogs:
                h.kill()
                h.wait()
        load1 = os.getloadavg()
        rt = diags[-1][1] if diags else {}
        w = window_figures(diags, t_window)
        g = rt.get
        print(f"realtime 1 kHz, {w.get('cycles', math.nan):.0f} cycles in the measured window ({args.realtime_s:g} s, "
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
              f"{cyc_max:.0f} us (ratio {worst / cyc_max:.2f}, target <= 2); {args.hogs} CPU hog(s); load average "
              f"{load0[0]:.2f} before, {load1[0]:.2f} after")
        print(f"  wake-ups more than 1 ms late: plant {w.get('overruns', math.nan):.0f} (overruns), cyclictest "
              f"{cyc_over:.0f}")
        print(f"  controller process: longest gap between two states {ctrl.max_gap_ns * 1e-3:.0f} us, gaps over "
              f"2 ms {ctrl.gaps_over_2ms}; {args.controller_messages} messages; scheduling: "
              f"{'; '.join(ctrl_notes) or 'normal'}")
        print_legs(ctrl)
        print_timeline(diags, t_window, ctrl)
        if rtfs:
            print(f"targets: lock-step >= 2x real time: {min(rtfs):.2f}x {'ok' if min(rtfs) >= 2 else 'MISSED'}; "
                  f">= 60 % of ping-pong: {min(ratios):.0%} {'ok' if min(ratios) >= 0.6 else 'MISSED'}; "
                  f"realtime p99 <= 200 us: {p99:.0f} us {'ok' if p99 <= 200 else 'MISSED'}")
        print("(2 cores shared with whatever else runs now: figures vary with the machine's load)")
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
