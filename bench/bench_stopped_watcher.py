"""Does a stopped watcher (SIGSTOP) cost the loop's own readers samples or time?

Two measurements, each with and without the stopped watcher, side by side in one run:

``raw`` (Fast DDS alone): this process publishes std_msgs/Header at ``--rate`` per second with a
reliable keep-all writer (the loop's writers' QoS, topics.CYCLE_PUB_QOS), stamp = CLOCK_MONOTONIC
of the publish, frame_id = sequence number. A fast reader child (reliable keep-all) notes every
sequence number and its latency. With the watcher, a second child subscribes with the Foxglove
bridge's QoS (best effort, keep-last 100) and never runs: it is SIGSTOPped ``--stop`` s after the
start for ``--stop`` s (its shared-memory port, 512 descriptors, fills within 0.25 s at 2 kHz),
then SIGCONTed. Printed: samples the fast reader missed, its latency (median, 99th percentile,
max) while the watcher was stopped, and the longest publish() call.

``stack``: the plant in lock-step (start gate: controller, reference, watcher) + ``pd_star
--with-reference``; the watcher (``--watcher all``) subscribes to every per-cycle topic (state,
command, reference, clock, gait phase, plant internals) with the bridge's QoS, or (``echo``) is
``ros2 topic echo`` of /jlo/state, best effort, depth 100; it is SIGSTOPped once the loop reached
``--before`` cycles, for ``--stop`` s, then SIGCONTed. This process watches
/jlo/state best effort (never stopped). Printed: cycles per second while the watcher was stopped
against before it, the longest gap between two cycles, and the plant's resends (a state whose
command did not come within 50 ms is sent again: a sample lost or late to the controller) from its
diagnostics, and its last status line (missed cycles, late commands).

    .venv/bin/python bench/bench_stopped_watcher.py [raw|stack|both] [--stop 3] [--rate 2000]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from children import domain, start, stop

VENV_BIN = Path(sys.executable).parent

_READER = """
import json, sys, time, rclpy, jlo_msgs_py
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy
from std_msgs.msg import Header
topic, n, fast = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "fast"
rclpy.init(); node = rclpy.create_node("fast_reader" if fast else "stopped_watcher")
got = {}
def cb(m):
    got[int(m.frame_id)] = time.monotonic_ns() - (m.stamp.sec * 1_000_000_000 + m.stamp.nanosec)
qos = (QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10, reliability=ReliabilityPolicy.RELIABLE) if fast
       else QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
node.create_subscription(Header, topic, cb, qos)
print("ready", flush=True)
deadline = time.monotonic() + 600
try:
    while rclpy.ok() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
        if fast and (n - 1) in got:
            break
except KeyboardInterrupt:  # the stopped watcher is ended with SIGINT
    pass
print(json.dumps(got), flush=True)
"""


_WATCHER = """
import importlib, rclpy, jlo_msgs_py
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy
from jlo_msgs_py import topics
rclpy.init(); node = rclpy.create_node("stopped_watcher")
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
for t in topics.TOPICS:
    if "every control cycle" in t.rate:
        pkg, _, name = t.type.split("/")
        node.create_subscription(getattr(importlib.import_module(pkg + ".msg"), name), t.name, lambda m: None,
                                 qos, raw=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def _reader(topic: str, n: int, kind: str) -> subprocess.Popen:
    p = start([sys.executable, "-c", _READER, topic, str(n), kind], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
              text=True)
    assert p.stdout is not None
    line = p.stdout.readline()
    if line.strip() != "ready":
        raise RuntimeError(f"{kind} reader did not start: {line!r}")
    return p


def raw(stop_s: float, rate: float, watcher: bool, payload: int) -> dict:
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header

    topic = f"/bench_stopped_watcher_{os.getpid()}_{int(watcher)}"
    n = int(rate * stop_s * 3)
    node = rclpy.create_node(f"stopped_watcher_writer_{int(watcher)}")
    pub = node.create_publisher(Header, topic, QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10,
                                                          reliability=ReliabilityPolicy.RELIABLE))
    fast = _reader(topic, n, "fast")
    slow = _reader(topic, n, "slow") if watcher else None
    want = 2 if watcher else 1
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < want and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)  # both readers matched both ways (discovery of the writer by the readers)
    msg = Header()
    worst_call = 0.0
    period = 1.0 / rate
    t0 = time.monotonic()
    stopped_at = continued_at = None
    for i in range(n):
        t_i = t0 + i * period
        while time.monotonic() < t_i:
            pass
        if slow is not None and stopped_at is None and i >= n // 3:
            os.kill(slow.pid, signal.SIGSTOP)
            stopped_at = i
        if slow is not None and continued_at is None and i >= 2 * n // 3:
            os.kill(slow.pid, signal.SIGCONT)
            continued_at = i
        ns = time.monotonic_ns()
        msg.stamp.sec, msg.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.frame_id = str(i).ljust(payload)
        c0 = time.monotonic()
        pub.publish(msg)
        worst_call = max(worst_call, time.monotonic() - c0)
    assert fast.stdout is not None
    out, _ = fast.communicate(timeout=120)
    got = {int(k): v for k, v in json.loads(out.strip().splitlines()[-1]).items()}
    watcher_got = -1
    if slow is not None:
        slow.send_signal(signal.SIGINT)
        try:
            w_out, _ = slow.communicate(timeout=30)
            watcher_got = len(json.loads(w_out.strip().splitlines()[-1]))
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            pass
        stop(slow)
    node.destroy_node()
    window = [got[i] * 1e-6 for i in range(n // 3, 2 * n // 3) if i in got]
    window.sort()
    return {"missed": n - len(got), "n": n, "lat_med_ms": statistics.median(window) if window else float("nan"),
            "lat_p99_ms": window[int(0.99 * (len(window) - 1))] if window else float("nan"),
            "lat_max_ms": window[-1] if window else float("nan"), "worst_publish_ms": worst_call * 1e3,
            "watcher_got": watcher_got}


def stack(stop_s: float, before: int, watcher: str | None, work: Path) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    ros2 = str(VENV_BIN / "ros2")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    arrivals: list[tuple[float, int]] = []
    resends: list[int] = []
    last_msg: list[str] = ["(no plant diagnostics)"]
    node = rclpy.create_node(f"stopped_watcher_stack_{watcher or 'none'}")

    def on_state(raw: bytes) -> None:
        sec, nsec = struct.unpack_from("<iI", raw, 4)  # CDR: encapsulation, then header.stamp
        arrivals.append((time.monotonic(), (sec * 1_000_000_000 + nsec) // 1_000_000))

    def on_diag(m: DiagnosticArray) -> None:
        for st in m.status:
            if "missed" in st.message:
                last_msg[:] = [st.message]
            for kv in st.values:
                if kv.key == "resends":
                    resends.append(int(kv.value))

    node.create_subscription(JointState, topics.STATE, on_state,
                             QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                                        reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, 100)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    tag = "w" if watcher else "n"
    procs = []
    echo = None
    if watcher == "all":
        echo = start([sys.executable, "-c", _WATCHER], stdout=subprocess.DEVNULL,
                     stderr=(work / f"watcher_{tag}.log").open("w"), env=env)
        procs.append(echo)
    elif watcher == "echo":
        echo = start([ros2, "topic", "echo", "--qos-reliability", "best_effort", "--qos-depth", "100",
                      topics.STATE, "sensor_msgs/msg/JointState"], stdout=subprocess.DEVNULL,
                     stderr=(work / f"echo_{tag}.log").open("w"), env=env)
        procs.append(echo)
    procs.append(start([ros2, "run", "jlo_controller", "pd_star", "--with-reference"],
                       stdout=(work / f"ctrl_{tag}.log").open("w"), stderr=subprocess.STDOUT, env=env))
    gate = 3 if watcher else 2
    plant = start([ros2, "run", "jlo_sim", "plant", "--ros-args", "-p", f"node.start_after_subscribers:={gate + 1}"],
                  stdout=(work / f"plant_{tag}.log").open("w"), stderr=subprocess.STDOUT, env=env)
    procs.append(plant)
    try:
        deadline = time.monotonic() + 300
        while (not arrivals or arrivals[-1][1] < before) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if plant.poll() is not None:
                raise RuntimeError((work / f"plant_{tag}.log").read_text())
        t_stop = time.monotonic()
        k_stop = arrivals[-1][1]
        r_stop = resends[-1] if resends else 0
        if echo is not None:
            os.killpg(echo.pid, signal.SIGSTOP)
        while time.monotonic() < t_stop + stop_s:
            ex.spin_once(timeout_sec=0.05)
        if echo is not None:
            os.killpg(echo.pid, signal.SIGCONT)
        t_cont = time.monotonic()
        k_cont = arrivals[-1][1]
        while time.monotonic() < t_cont + 2.5:  # a diagnostics message (1 Hz) after the stop
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p in reversed(procs):
            stop(p, timeout=30.0)
        ex.shutdown()
        node.destroy_node()
    before_a = [a for a in arrivals if a[0] < t_stop]
    during = [a for a in arrivals if t_stop <= a[0] < t_cont]
    gaps = [b[0] - a[0] for a, b in zip([before_a[-1], *during], during, strict=False)]
    rate_before = (before_a[-1][1] - before_a[0][1]) / max(before_a[-1][0] - before_a[0][0], 1e-9)
    return {"rate_before": rate_before, "rate_during": (k_cont - k_stop) / stop_s,
            "longest_gap_ms": max(gaps, default=stop_s) * 1e3,
            "resends_during": (resends[-1] if resends else 0) - r_stop,
            "resends_total": resends[-1] if resends else 0, "plant": last_msg[0]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", nargs="?", default="both", choices=("raw", "stack", "both"))
    ap.add_argument("--stop", type=float, default=3.0, help="seconds the watcher stays SIGSTOPped")
    ap.add_argument("--rate", type=float, default=2000.0, help="raw: publishes per second")
    ap.add_argument("--payload", type=int, default=16, help="raw: bytes of frame_id per sample (at 2048, the "
                    "stopped watcher's 512 queued samples would need 1 MB: twice a writer's 512 KB segment)")
    ap.add_argument("--watcher", choices=("all", "echo"), default="all",
                    help="stack: the stopped watcher: a reader of every per-cycle topic with the bridge's QoS "
                    "(all) or ros2 topic echo of jlo/state, best effort, depth 100 (echo)")
    ap.add_argument("--before", type=int, default=2000, help="stack: cycles run before the watcher is stopped")
    args = ap.parse_args()
    import rclpy

    import jlo_msgs_py  # noqa: F401  (the stack's Fast DDS profile, as in every executable)

    with domain():
        rclpy.init()
        try:
            if args.what in ("raw", "both"):
                for w in (False, True):
                    r = raw(args.stop, args.rate, w, args.payload)
                    load = os.getloadavg()
                    print(f"raw {'stopped watcher' if w else 'no watcher     '} ({args.payload} B): "
                          f"fast reader missed {r['missed']} of "
                          f"{r['n']}; latency while stopped median {r['lat_med_ms']:.2f} ms p99 "
                          f"{r['lat_p99_ms']:.2f} ms max {r['lat_max_ms']:.2f} ms; longest publish() "
                          f"{r['worst_publish_ms']:.2f} ms" + (f"; the watcher got {r['watcher_got']}" if w else "")
                          + f" (load {load[0]:.2f})", flush=True)
            if args.what in ("stack", "both"):
                work = Path(tempfile.mkdtemp(prefix="jlo_stopped_watcher_"))
                for w in (None, args.watcher):
                    r = stack(args.stop, args.before, w, work)
                    load = os.getloadavg()
                    print(f"stack {('stopped ' + w) if w else 'no watcher'}: cycles/s {r['rate_before']:.0f} before, "
                          f"{r['rate_during']:.0f} during the {args.stop:g} s; "
                          f"longest gap {r['longest_gap_ms']:.1f} ms; "
                          f"plant resends {r['resends_during']} during (total {r['resends_total']}) "
                          f"(load {load[0]:.2f}; logs {work})\n  plant at the end: {r['plant']}", flush=True)
        finally:
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
