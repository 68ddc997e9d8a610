"""Where a watcher's DDS readers live, and what that costs a lock-step ping-pong: the question
behind the live view's target (docs/foxglove.md), without the stack's own work in the way.

    .venv/bin/python bench/bench_reader_placement.py [--rounds 5] [--cycles 20000]

Two processes play the lock-step loop's hand-over with its topics: each cycle ``ping`` (the plant)
publishes a ``sensor_msgs/JointState`` (the size of ``jlo/state``) on each of 5 topics, ``pong``
(the controller, reading all 5) answers on each of 2, and ping waits for the answer, unpaced, with
the plant's lock-step QoS (reliable, keep-all). Each run starts fresh processes in one of three
placements of seven extra readers (one of each topic; best effort, keep-last 10, never taken: the
Foxglove bridge's subscriptions, its pump left out):

* ``none``: no extra reader;
* ``own process``: the readers in a third process (where the bridge runs today);
* ``pong's process``: the readers on a second node in pong's process (one participant with pong's
  own readers of ping's topics; the readers of pong's topics are then in the writer's own process).

The bench holds the plant's PM QoS request while it runs (``--cpu-wakeup-latency-us``, default 0:
the idle CPUs poll, as with the plant as it starts; -1: as the machine ships). Runs are
interleaved (none, own, pong's, none, ...), and each placement's rate is compared with the mean of
the ``none`` runs beside it. Printed per run: cycles/s and each process's CPU per cycle; at the
end the median ratios. Each run's children get ``ROS_DOMAIN_ID`` of the bench's own.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PING_TOPICS = 5  # per cycle, as the plant's writers (state, clock, phase, internals, drive status)
PONG_TOPICS = 2  # as the controller's (command, reference)
A = [f"bench_ping_{i}" for i in range(PING_TOPICS)]  # A[0] is the one pong answers
B = [f"bench_pong_{i}" for i in range(PONG_TOPICS)]  # B[0] is the answer ping waits for
PLACEMENTS = ("none", "own process", "pong's process")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# ---------------------------------------------------------------- the children (rclpy inside)

def _init() -> tuple:
    import signal

    # The bench stops its children with SIGINT (children.stop): end at once, quietly.
    signal.signal(signal.SIGINT, lambda *_: os._exit(0))
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    import jlo_msgs_py  # noqa: F401 - the stack's Fast DDS profile, before rclpy's participant

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    loop = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
    watch = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    return rclpy, loop, watch


def _extra_readers(rclpy, watch, name: str) -> list:
    """Never-taken subscriptions of every topic on a node of their own (no executor spins it)."""
    from sensor_msgs.msg import JointState

    node = rclpy.create_node(name)
    return [node, *(node.create_subscription(JointState, t, lambda _m: None, watch) for t in A + B)]


def _pong(extra: bool) -> int:
    rclpy, loop, watch = _init()
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("pong")
    pubs = [node.create_publisher(JointState, t, loop) for t in B]

    def answer(m: JointState) -> None:
        for p in reversed(pubs):  # B[0], the answer, last: ping's next cycle waits for it
            p.publish(m)

    node.create_subscription(JointState, A[0], answer, loop)
    for t in A[1:]:  # pong reads what a controller reads: every one of ping's topics
        node.create_subscription(JointState, t, lambda _m: None, loop)
    keep = _extra_readers(rclpy, watch, "pong_watcher") if extra else []
    ex = EventsExecutor()
    ex.add_node(node)
    print(json.dumps({"event": "ready"}), flush=True)
    while not _stdin_closed():
        ex.spin_once(timeout_sec=0.1)
    del keep
    return 0


def _watch() -> int:
    rclpy, _loop, watch = _init()
    keep = _extra_readers(rclpy, watch, "own_watcher")
    print(json.dumps({"event": "ready"}), flush=True)
    while not _stdin_closed():
        time.sleep(0.1)  # nothing to spin: the readers are never taken
    del keep
    return 0


def _stdin_closed() -> bool:
    import select

    r, _, _ = select.select([sys.stdin], [], [], 0)
    return bool(r) and sys.stdin.read(1) == ""


def _ping(cycles: int, subscribers: int) -> int:
    rclpy, loop, _watch = _init()
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("ping")
    got: list[int] = []
    pubs = [node.create_publisher(JointState, t, loop) for t in A]
    node.create_subscription(JointState, B[0], lambda m: got.append(m.header.stamp.nanosec), loop)
    for t in B[1:]:
        node.create_subscription(JointState, t, lambda _m: None, loop)
    ex = EventsExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + 60.0
    while (min(p.get_subscription_count() for p in pubs) < subscribers
           or min(node.count_publishers(t) for t in B) < 1
           or min(node.count_subscribers(t) for t in B) < subscribers) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    msg = JointState(name=["motor", "spring", "ankle"], position=[0.1, 0.2, 0.3], velocity=[1.0, 2.0, 3.0],
                     effort=[0.5, 0.6, 0.7])

    def run(n: int, first: int) -> None:
        for k in range(first, first + n):
            msg.header.stamp.nanosec = k
            for p in reversed(pubs):  # A[0], the one pong answers, last
                p.publish(msg)
            while not got or got[-1] != k:
                ex.spin_once(timeout_sec=1.0)

    warm = max(1000, cycles // 10)
    run(warm, 0)
    print(json.dumps({"event": "start"}), flush=True)
    t0, c0 = time.perf_counter(), time.process_time()
    run(cycles, warm)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(json.dumps({"event": "done", "wall_s": wall, "cpu_s": cpu}), flush=True)
    return 0


# ---------------------------------------------------------------- the bench

def _child(role: str, *args: str) -> subprocess.Popen:
    from children import start

    return start([sys.executable, str(Path(__file__).resolve()), "--role", role, *args],
                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _await(proc: subprocess.Popen, event: str) -> dict:
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("{"):
            ev = json.loads(line)
            if ev.get("event") == event:
                return ev
    raise RuntimeError(f"{proc.args} ended before '{event}' (rc {proc.wait()})")


def one_run(placement: str, cycles: int) -> dict:
    from children import stop

    procs = []
    try:
        watcher = None
        if placement == "own process":
            watcher = _child("watch")
            procs.append(watcher)
            _await(watcher, "ready")
        pong = _child("pong", *(["--extra"] if placement == "pong's process" else []))
        procs.append(pong)
        _await(pong, "ready")
        ping = _child("ping", "--cycles", str(cycles), "--subscribers", "1" if placement == "none" else "2")
        procs.append(ping)
        _await(ping, "start")
        p0 = _cpu_s(pong.pid)
        done = _await(ping, "done")
        p1 = _cpu_s(pong.pid)
        return {"placement": placement, "rate": cycles / done["wall_s"], "ping_us": done["cpu_s"] / cycles * 1e6,
                "pong_us": (p1 - p0) / cycles * 1e6}
    finally:
        for p in reversed(procs):
            if p.stdin is not None:
                p.stdin.close()
            stop(p)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=20000)
    ap.add_argument("--cpu-wakeup-latency-us", type=int, default=0,
                    help="PM QoS request held while the runs go, as the plant's node.cpu_wakeup_latency_us "
                         "(default 0: idle CPUs poll, as under the plant; -1: leave the kernel's choice)")
    ap.add_argument("--role", choices=("ping", "pong", "watch"), help=argparse.SUPPRESS)
    ap.add_argument("--extra", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--subscribers", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "ping":
        return _ping(args.cycles, args.subscribers)
    if args.role == "pong":
        return _pong(args.extra)
    if args.role == "watch":
        return _watch()

    sys.path.insert(0, str(HERE))
    from children import domain, install
    from machine import idle_conditions

    from jlo_msgs_py import cpu_latency

    install()
    with domain() as dom, cpu_latency.held(args.cpu_wakeup_latency_us, print):
        print(f"domain {dom}; {args.rounds} round(s) of {args.cycles} cycles; load {os.getloadavg()[0]:.2f}; "
              f"{idle_conditions()}", flush=True)
        runs: list[dict] = []
        order = [p for _ in range(args.rounds) for p in PLACEMENTS] + ["none"]
        for placement in order:
            r = one_run(placement, args.cycles)
            runs.append(r)
            print(f"{placement:16s} {r['rate']:8.0f} cycles/s  ping {r['ping_us']:6.1f} us  pong {r['pong_us']:6.1f} us"
                  f" /cycle  load {os.getloadavg()[0]:.2f}", flush=True)
    for placement in PLACEMENTS[1:]:
        ratios, ping_d, pong_d = [], [], []
        for i, r in enumerate(runs):
            if r["placement"] != placement:
                continue
            before = next(x for x in reversed(runs[:i]) if x["placement"] == "none")
            after = next(x for x in runs[i + 1:] if x["placement"] == "none")
            ratios.append(r["rate"] / ((before["rate"] + after["rate"]) / 2))
            ping_d.append(r["ping_us"] - (before["ping_us"] + after["ping_us"]) / 2)
            pong_d.append(r["pong_us"] - (before["pong_us"] + after["pong_us"]) / 2)
        print(f"{placement}: loop with / without (its neighbours) median {100 * statistics.median(ratios):.1f} % "
              f"(min {100 * min(ratios):.1f}, max {100 * max(ratios):.1f}; "
              f"{', '.join(f'{100 * x:.0f}' for x in ratios)}); CPU per cycle median "
              f"ping {statistics.median(ping_d):+.1f} us, pong {statistics.median(pong_d):+.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
