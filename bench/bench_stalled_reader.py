"""Does a reliable watcher of a lock-step loop hear the loop again after its process was stopped?

A lock-step pair like the plant and its controller: ``loop`` publishes /bench/s (std_msgs/Int64,
reliable keep-all, back-pressured by jlo_msgs_py.backpressure.publish_acked, as the plant in
lock-step) and waits for the /bench/c answering it; ``answer`` answers every /bench/s with a /bench/c
(reliable keep-all, back-pressured, as a controller). A third process, the watcher, subscribes to
both with the QoS under test and counts what it takes, as the launch tests' ``Watch`` does:
reliable keep-last (the contract's subscriber QoS, topics.CYCLE_QOS), reliable keep-all
(topics.CYCLE_PUB_QOS) or best effort (what ``Watch`` and the Foxglove bridge use).

For each watcher QoS, a fresh trio: once the watcher has taken 300 of each stream it is stopped
(SIGSTOP) for ``--stop`` s while the loop runs, then continued (SIGCONT), up to ``--rounds`` times.
After each stop it must take 300 more of both streams within 15 s; if it does not, it has gone deaf:
the bench then reports the stop at which that happened and whether the loop is held (its cycle
count still after 5 s: the loop's writers wait for the watcher's acknowledgements, which never
come). Printed: one line per QoS, in one run, side by side.

    .venv/bin/python bench/bench_stalled_reader.py [--qos keep_last_10 keep_all best_effort_10]
        [--stop 1.3] [--rounds 20]

Both transports of the stack's LOCALHOST discovery are in play (shared memory for the data, UDP for
discovery); ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4 ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` in
front of the command puts everything on UDP (the bench then keeps that discovery range), and
``FASTRTPS_DEFAULT_PROFILES_FILE=bench/fastdds_nack0.xml`` gives the writers Fast DDS's default NACK
suppression instead of the stack's 5 ms.

``--warnings`` turns Fast DDS's warnings on in the watcher (``Log::SetVerbosity(Warning)``, through
ctypes) and counts, for a deaf one, the two that name the cause: its change pool exhausted
("Maximum number of allowed reserved caches reached") and every later sample rejected ("Reached
the maximum number of samples allowed by this reader's QoS"). What exhausts it (Fast DDS 2.14.5):
a keep-last reader whose history is full of newer samples discards a sample older than its oldest
(DataReaderHistory::received_change_keep_last) but reports it stored, so the CacheChange reserved
for it never returns to the pool; the repairs of the samples lost while the watcher was stopped are
such samples. A keep-all reader never discards so (jlo_msgs_py.topics.CYCLE_SUB_QOS).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

from children import domain, start, stop

_ROLE = """
import os, sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int64
import jlo_msgs_py  # noqa: F401  (the stack's Fast DDS profile)
from jlo_msgs_py.backpressure import publish_acked

role, watcher_qos, out = sys.argv[1], sys.argv[2], sys.argv[3]
if role == "watcher" and os.environ.get("BENCH_FASTDDS_WARNINGS"):
    import ctypes  # eprosima::fastdds::dds::Log::SetVerbosity(Log::Warning); output on stdout
    ctypes.CDLL("libfastrtps.so.2.14")._ZN8eprosima7fastdds3dds3Log12SetVerbosityENS2_4KindE(1)
rclpy.init()
node = Node(f"bench_{role}")
keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
depth = 10 if watcher_qos == "keep_all" else int(watcher_qos.rsplit("_", 1)[1])
watch = keep_all if watcher_qos == "keep_all" else QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=depth,
    reliability=ReliabilityPolicy.BEST_EFFORT if watcher_qos.startswith("best_effort") else ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
got = {"s": 0, "c": 0, "answered": 0}
cycle = 0


def report():
    with open(out + ".tmp", "w") as f:
        f.write(f"{got['s']} {got['c']} {cycle}")
    os.replace(out + ".tmp", out)


try:
    if role == "watcher":
        node.create_subscription(Int64, "/bench/s", lambda m: got.__setitem__("s", got["s"] + 1), watch)
        node.create_subscription(Int64, "/bench/c", lambda m: got.__setitem__("c", got["c"] + 1), watch)
        last = 0.0
        while True:
            rclpy.spin_once(node, timeout_sec=0.01)
            if time.monotonic() - last > 0.1:
                last = time.monotonic()
                report()
    elif role == "answer":
        pub = node.create_publisher(Int64, "/bench/c", keep_all)
        node.create_subscription(Int64, "/bench/s", lambda m: publish_acked(node, pub, m), keep_all)
        while True:
            rclpy.spin_once(node, timeout_sec=0.1)
    else:
        pub = node.create_publisher(Int64, "/bench/s", keep_all)
        node.create_subscription(Int64, "/bench/c", lambda m: got.__setitem__("answered", m.data), keep_all)
        msg = Int64()
        last = 0.0
        while True:
            cycle += 1
            msg.data = cycle
            publish_acked(node, pub, msg)
            t0 = time.monotonic()
            while got["answered"] < cycle and time.monotonic() - t0 < 1.0:  # 1 s: publish the cycle again
                rclpy.spin_once(node, timeout_sec=0.1)
                if time.monotonic() - last > 0.1:
                    last = time.monotonic()
                    report()
            if time.monotonic() - last > 0.1:
                last = time.monotonic()
                report()
except KeyboardInterrupt:
    pass
"""


def _read(path: Path) -> tuple[int, int, int]:
    try:
        s, c, cycle = (int(x) for x in path.read_text().split())
    except (OSError, ValueError):
        return 0, 0, 0
    return s, c, cycle


def _both_grow(path: Path, by: int, timeout_s: float) -> bool:
    s0, c0, _ = _read(path)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(0.2)
        s, c, _ = _read(path)
        if s >= s0 + by and c >= c0 + by:
            return True
    return False


def _pool_warnings(path: Path) -> str:
    text = path.read_text(errors="replace")
    exhausted = text.count("Maximum number of allowed reserved caches")
    rejected = text.count("Rejecting change")
    return f"; its Fast DDS warnings: change pool exhausted x{exhausted}, sample rejected x{rejected}"


def run(qos: str, stop_s: float, rounds: int, tmp: Path, warnings: bool) -> str:
    files = {role: tmp / f"{qos}_{role}" for role in ("loop", "answer", "watcher")}
    env = dict(os.environ, **({"BENCH_FASTDDS_WARNINGS": "1"} if warnings else {}))
    procs = {role: start([sys.executable, "-c", _ROLE, role, qos, str(path)],
                         stdout=open(tmp / f"{qos}_{role}.out" if warnings else os.devnull, "w"),
                         stderr=open(tmp / f"{qos}_{role}.log", "w"), env=env)
             for role, path in files.items()}
    try:
        if not _both_grow(files["watcher"], 300, 60.0):
            return f"{qos}: the watcher never heard the loop (not started?)"
        for r in range(1, rounds + 1):
            os.kill(procs["watcher"].pid, signal.SIGSTOP)
            time.sleep(stop_s)  # the stimulus: a stopped process, as on a loaded machine
            os.kill(procs["watcher"].pid, signal.SIGCONT)
            if not _both_grow(files["watcher"], 300, 15.0):
                s, c, _ = _read(files["watcher"])
                cycle0 = _read(files["loop"])[2]
                time.sleep(5.0)
                cycle1 = _read(files["loop"])[2]
                held = (f"held (cycle {cycle1}, still after 5 s)" if cycle1 - cycle0 <= 5
                        else f"running ({cycle1 - cycle0} cycles in 5 s)")
                return (f"{qos}: DEAF after stop {r} of {rounds}: took {s} /bench/s and {c} /bench/c in all, "
                        f"none in the 15 s after the stop; the loop {held}"
                        + (_pool_warnings(tmp / f"{qos}_watcher.out") if warnings else ""))
        return f"{qos}: heard both streams again after each of {rounds} stops of {stop_s} s"
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
            stop(p)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--qos", nargs="+", default=["keep_last_10", "keep_all", "best_effort_10"],
                    help="watcher QoS, each keep_all (reliable), keep_last_<depth> (reliable) or "
                         "best_effort_<depth> (default: keep_last_10 keep_all best_effort_10)")
    ap.add_argument("--stop", type=float, default=1.3, help="seconds each stop lasts (default 1.3)")
    ap.add_argument("--rounds", type=int, default=20, help="stops per QoS at most (default 20)")
    ap.add_argument("--warnings", action="store_true",
                    help="Fast DDS warnings on in the watcher; a deaf one's pool warnings are counted")
    args = ap.parse_args()
    for q in args.qos:
        if q != "keep_all" and not (q.startswith(("keep_last_", "best_effort_")) and q.rsplit("_", 1)[1].isdigit()):
            print(f"bench_stalled_reader: error: --qos {q!r}: keep_all, keep_last_<depth> (reliable) or "
                  "best_effort_<depth>", file=sys.stderr)
            sys.exit(2)
    keep_range = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    with domain(), tempfile.TemporaryDirectory() as tmp:
        if keep_range == "SYSTEM_DEFAULT":
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = keep_range
        print(f"watcher stopped {args.stop} s at a time, up to {args.rounds} times per QoS; domain "
              f"{os.environ['ROS_DOMAIN_ID']}, discovery {os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}, "
              f"transports {os.environ.get('FASTDDS_BUILTIN_TRANSPORTS', 'the stack default')}, profile "
              f"{os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', 'the stack profile')}; load {os.getloadavg()[0]:.1f}",
              flush=True)
        for q in args.qos:
            print(run(q, args.stop, args.rounds, Path(tmp), args.warnings), flush=True)
        print(f"load at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
