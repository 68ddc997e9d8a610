"""A recorder SIGKILLed in the middle of a lock-step run: how long does the loop stand still?

One run: ``ros2 bag record -a``, ``ros2 run jlo_controller pd_star --with-reference`` and the plant
in lock-step with the start gate (``node.start_after_subscribers:=3``: controller, reference and
recorder), all as separate processes. This process watches /jlo/state (best effort, keep-last: it
never holds the loop back) and notes the arrival time of every cycle. Once the loop has run
``--before`` cycles the recorder is SIGKILLed; the longest gap between two arriving cycles in the
``--after`` seconds that follow is the pause the dead observer caused. Printed beside it: cycles
per second before and after the kill, and the plant's own lines about the dropped reader.

    .venv/bin/python bench/bench_dead_observer.py [--before 3000] [--after 15] [--hogs 0]

On a loaded machine the lock-step loop may run too slowly to fill a keep-all history (5000
samples) before even a 20 s lease ends, and then shows no pause with or without the profile.
``--raw`` measures the mechanism itself at full speed: a keep-all reliable publisher of this
process publishing flat out to a keep-all reliable subscriber in a child process, which is
SIGKILLed; printed: the longest time without a successful publish (each attempt on a full history
blocks Fast DDS's max_blocking_time, 100 ms, then fails) in the ``--after`` seconds, and when the
dead reader was dropped.
"""

from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_lossless import _start, _stop  # the same process handling as the lossless bench
from children import domain, hogs, start

VENV_BIN = Path(sys.executable).parent


def raw(after_s: float, rate_hz: float) -> int:
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header

    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10, reliability=ReliabilityPolicy.RELIABLE)
    topic = f"/bench_dead_observer_{os.getpid()}"
    rclpy.init()
    node = rclpy.create_node("dead_observer_raw")
    pub = node.create_publisher(Header, topic, qos)
    code = ("import sys, rclpy, jlo_msgs_py\n"
            "from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy\n"
            "from std_msgs.msg import Header\n"
            "rclpy.init(); n = rclpy.create_node('dead_reader')\n"
            "n.create_subscription(Header, sys.argv[1], lambda m: None, QoSProfile(history=HistoryPolicy.KEEP_ALL, "
            "depth=10, reliability=ReliabilityPolicy.RELIABLE))\n"
            "rclpy.spin(n)\n")
    reader = start([sys.executable, "-c", code, topic])
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        msg = Header()
        for _ in range(1000):  # matched and acknowledged both ways
            pub.publish(msg)
        time.sleep(1.0)
        reader.kill()
        reader.wait()
        t0 = time.monotonic()
        worst, published, failed, dropped, last_ok = 0.0, 0, 0, None, t0
        period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        next_t = t0
        while time.monotonic() - t0 < after_s:
            if period:
                next_t += period
                while time.monotonic() < next_t:
                    pass
            try:
                pub.publish(msg)
                published += 1
                now = time.monotonic()
                worst, last_ok = max(worst, now - last_ok), now
            except _rclpy.RCLError:  # history full: Fast DDS blocked max_blocking_time, then refused
                failed += 1
            if dropped is None and pub.get_subscription_count() == 0:
                dropped = time.monotonic() - t0
        worst = max(worst, time.monotonic() - last_ok)  # a stall still running at the end counts
    finally:
        if reader.poll() is None:
            reader.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    load = os.getloadavg()
    print(f"raw keep-all publisher, subscriber SIGKILLed (profile {os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')}; "
          f"load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})")
    print(f"  in the {after_s:.0f} s after the kill at {rate_hz:g}/s: {published} published, {failed} refused "
          f"(history full); longest time without a successful publish {worst:.3f} s")
    print("  dead reader dropped " + (f"{dropped:.2f} s after the kill" if dropped is not None
                                      else f"not within {after_s:.0f} s"))
    return 0


def main() -> int:
    with domain():  # a DDS domain of its own, never a test's (bench/children.py)
        return _main()


def _main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", type=int, default=3000, help="cycles run before the recorder is killed")
    ap.add_argument("--after", type=float, default=15.0, help="seconds watched after the kill")
    ap.add_argument("--hogs", type=int, default=0, help="busy-loop processes beside the run")
    ap.add_argument("--raw", action="store_true", help="the mechanism alone: a raw keep-all publisher (see above)")
    ap.add_argument("--rate", type=float, default=5000.0,
                    help="--raw: publishes per second (a lock-step loop idle: ~5000 cycles/s; 0 = flat out)")
    args = ap.parse_args()
    if args.raw:
        import jlo_msgs_py  # noqa: F401  (the stack's Fast DDS profile, as in every executable)

        return raw(args.after, args.rate)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    ros2 = str(VENV_BIN / "ros2")
    work = Path(tempfile.mkdtemp(prefix="jlo_dead_observer_"))
    busy = hogs(args.hogs)
    procs: list[subprocess.Popen] = []
    arrivals: list[tuple[float, int]] = []  # (monotonic s, cycle)
    rclpy.init()
    node = rclpy.create_node("dead_observer_bench")
    period_ns = 1_000_000

    def on_state(raw: bytes) -> None:
        sec, nsec = struct.unpack_from("<iI", raw, 4)  # CDR: encapsulation, then header.stamp
        arrivals.append((time.monotonic(), (sec * 1_000_000_000 + nsec) // period_ns))

    node.create_subscription(JointState, topics.STATE, on_state,
                             QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                                        reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        rec = _start([ros2, "bag", "record", "-a", "-o", str(work / "bag")], work / "rec.log")
        procs.append(rec)
        procs.append(_start([ros2, "run", "jlo_controller", "pd_star", "--with-reference"], work / "ctrl.log"))
        plant = _start([ros2, "run", "jlo_sim", "plant", "--ros-args", "-p", "node.start_after_subscribers:=3"],
                       work / "plant.log")
        procs.append(plant)
        deadline = time.monotonic() + 300
        while (not arrivals or arrivals[-1][1] < args.before) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if plant.poll() is not None:
                print((work / "plant.log").read_text())
                return 1
        if not arrivals or arrivals[-1][1] < args.before:
            print(f"the loop never reached cycle {args.before}; logs in {work}")
            return 1
        t_kill = time.monotonic()
        wall_kill = time.time()
        k_kill = arrivals[-1][1]
        rec.kill()
        rec.wait()
        while time.monotonic() < t_kill + args.after:
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p in reversed(procs):  # the plant first: the others leaving would be departures too
            _stop(p, timeout=30.0)
        for h in busy:
            h.kill()
            h.wait()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    before = [a for a in arrivals if a[0] < t_kill]
    after = [a for a in arrivals if a[0] >= t_kill]
    gaps = [(b[0] - a[0], a[1]) for a, b in zip([before[-1], *after], after, strict=False)]
    # a gap still running at the end of the watch counts too
    gaps.append((t_kill + args.after - (after[-1][0] if after else t_kill), after[-1][1] if after else k_kill))
    worst, at = max(gaps)
    rate_before = (before[-1][1] - before[0][1]) / max(before[-1][0] - before[0][0], 1e-9)
    rate_after = ((after[-1][1] - k_kill) / args.after) if after else 0.0
    load = os.getloadavg()
    print(f"recorder SIGKILLed at cycle {k_kill}; watched {args.after:.0f} s after (hogs {args.hogs}, "
          f"load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})")
    print(f"  longest pause of the lock-step loop: {worst:.3f} s (after cycle {at})")
    print(f"  cycles/s: {rate_before:.0f} before the kill, {rate_after:.0f} in the {args.after:.0f} s after "
          f"({(after[-1][1] - k_kill) if after else 0} cycles)")
    lines = [ln for ln in (work / "plant.log").read_text().splitlines() if "WARN" in ln or "ERROR" in ln]
    gone = [float(ln.split("[")[2].split("]")[0]) for ln in lines if "went away" in ln and "bag_recorder" in ln]
    print("  the plant saw the dead recorder go " + (f"{gone[0] - wall_kill:.2f} s after the kill" if gone else
                                                     f"not within {args.after:.0f} s"))
    print("  plant:", *(lines or ["(no WARN/ERROR line)"]), sep="\n    ")
    print(f"  logs: {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
