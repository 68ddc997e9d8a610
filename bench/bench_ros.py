"""ROS-side benchmark of the plant node, measured side by side in one run.

1. raw rclpy ping-pong: round trips per second between two processes (JointState both ways,
   EventsExecutor), the ceiling of any lock-step loop over DDS on this machine;
2. lock-step closed loop: ``ros2 run jlo_sim plant`` (lockstep, all topics on) against a PD*
   controller (Eq. 5.12) in this process: control cycles per wall second, i.e. simulated seconds
   per wall second at 1 kHz, and its ratio to the ping-pong rate;
3. realtime mode at 1 kHz with the same controller, as the plant itself measures and publishes
   it on /diagnostics (``jlo_sim.node.PlantNode.spin_realtime``), over the last 8192 cycles:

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
     plant sees it). A command not in by ``period - busy wait`` is handled after the step:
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
class PdController:
    """PD* law of Eq. 5.12 (k_p = 100 rad/s/Nm on the torque error; the D term is left out as in
    the stack's tests), reference: 2 Nm. Answers every /jlo/state, re-answers re-sent ones."""

    def __init__(self, node) -> None:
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
        # arrival of each new state in this process (monotonic ns): the controller side's stalls
        self.last_arrival = 0
        self.max_gap_ns = 0
        self.gaps_over_2ms = 0
        self.sub = node.create_subscription(JointState, topics.STATE, self.on_state, q)

    def close(self) -> None:
        self.closed = True
        self.node.destroy_subscription(self.sub)
        self.node.destroy_publisher(self.pub)

    def on_state(self, msg) -> None:
        if self.closed:  # the EventsExecutor may still deliver a state queued before close()
            return
        stamp = msg.header.stamp
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        if ns != self.last_ns:
            self.last_ns = ns
            self.cycles += 1
            now = time.monotonic_ns()
            if self.last_arrival:
                gap = now - self.last_arrival
                if gap > self.max_gap_ns:
                    self.max_gap_ns = gap
                if gap > 2_000_000:
                    self.gaps_over_2ms += 1
            self.last_arrival = now
            if self.cycles == self.mark_at:
                self.t_mark = time.perf_counter()
        self.cmd.header.stamp = stamp
        self.cmd.velocity = [100.0 * (2.0 - msg.effort[1])]
        self.pub.publish(self.cmd)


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


def realtime(node, ex, seconds: float, priority: int
             ) -> tuple[dict[str, str], tuple[float, float], PdController, list[str]]:
    """Run the plant in realtime mode with the controller, cyclictest beside them; the plant's last
    /diagnostics values, cyclictest's worst wake-up [us], the controller, its scheduling notes."""
    from diagnostic_msgs.msg import DiagnosticArray
    from jlo_msgs_py.realtime import make_realtime

    from jlo_msgs_py import topics

    proc = start_plant("node.mode:=realtime", "node.diagnostics_period_s:=0.5")
    ctrl = PdController(node)
    from rclpy.serialization import deserialize_message

    # The plant's /diagnostics kept as bytes and read after the run: turning a DiagnosticArray of
    # ~50 values into Python objects costs ~1 ms, a stall of this (the controller's) process
    # every diagnostics period if it were done in the loop.
    raw: list[bytes] = []
    sub = node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, raw.append, _qos(), raw=True)

    def last_values() -> dict[str, str]:
        for data in reversed(raw):
            for st in deserialize_message(data, DiagnosticArray).status:
                if any(kv.key == "jitter_max_us" for kv in st.values):  # the plant's device status
                    return {kv.key: kv.value for kv in st.values}
        return {}
    try:
        deadline = time.monotonic() + 60.0
        while ctrl.cycles == 0 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        start_cycle = ctrl.cycles
        # The controller process as a real-time process too (all its threads, as the plant's),
        # and no garbage collection pass in the middle of a cycle: what the plant does.
        notes, restore = make_realtime(priority, lock_memory=priority > 0)
        gc.collect()
        gc.freeze()
        gc.disable()
        ctrl.max_gap_ns, ctrl.gaps_over_2ms, ctrl.last_arrival = 0, 0, 0
        cyc = cyclictest(seconds)
        t_end = time.monotonic() + seconds
        try:
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.1)
        finally:
            gc.enable()
            gc.unfreeze()
            restore()
        snapshot = last_values()
        snapshot["controller_cycles"] = str(ctrl.cycles - start_cycle)
        return snapshot, cyclictest_result(cyc), ctrl, notes
    finally:
        stop(proc)
        node.destroy_subscription(sub)
        ctrl.close()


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
            rt, (cyc_max, cyc_over), ctrl, ctrl_notes = realtime(node, ex, args.realtime_s, args.controller_priority)
        finally:
            for h in hogs:
                h.kill()
                h.wait()
        load1 = os.getloadavg()
        g = rt.get
        print(f"realtime 1 kHz, {g('cycle', '?')} cycles ({args.realtime_s:g} s with the controller; "
              f"percentiles over the last 8192 cycles, max since start):")
        print(f"  jitter (step start - deadline): p50 {g('jitter_p50_us', '?')} us, p99 {g('jitter_p99_us', '?')} us, "
              f"max {g('jitter_max_us', '?')} us; overruns {g('overruns', '?')}")
        print(f"  publish latency (/jlo/state sent - deadline): p50 {g('publish_latency_p50_us', '?')} us, "
              f"p99 {g('publish_latency_p99_us', '?')} us, max {g('publish_latency_max_us', '?')} us")
        print(f"  command delay (command in - state out): p50 {g('command_delay_p50_us', '?')} us, "
              f"p99 {g('command_delay_p99_us', '?')} us, max {g('command_delay_max_us', '?')} us")
        print(f"  commands late {g('commands.late_commands', '?')}, cycles missed {g('commands.missed_cycles', '?')}, "
              f"drive {g('drive_state', '?')}; busy wait {g('busy_wait_percent', '?')} % of wall time, plant CPU "
              f"{g('cpu_percent', '?')} % of a core (last diagnostics period), rtf {g('real_time_factor', '?')}")
        p99 = float(rt.get("jitter_p99_us", "nan"))
        cycles = float(rt.get("cycle", "nan"))
        missed = float(rt.get("commands.missed_cycles", "nan"))
        worst = float(rt.get("jitter_max_us", "nan"))
        print(f"  missed cycles per 10000: {1e4 * missed / cycles:.1f} (target <= 1)")
        print(f"  worst start delay: plant {worst:.0f} us, cyclictest -m -p 80 -i 1000 in the same seconds "
              f"{cyc_max:.0f} us (ratio {worst / cyc_max:.2f}, target <= 2); {args.hogs} CPU hog(s); load average "
              f"{load0[0]:.2f} before, {load1[0]:.2f} after")
        print(f"  wake-ups more than 1 ms late: plant {g('overruns', '?')} (overruns), cyclictest {cyc_over:.0f}")
        print(f"  controller process: longest gap between two states {ctrl.max_gap_ns * 1e-3:.0f} us, gaps over "
              f"2 ms {ctrl.gaps_over_2ms}; scheduling: {'; '.join(ctrl_notes) or 'normal'}")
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
