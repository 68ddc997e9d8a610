"""A controller's first seconds on a realtime plant: its answer to every cycle from its first state.

A controller process started beside a realtime plant (the ADS bridge, ``jlo_sim plant`` with
``node.mode: realtime``) decides its own scheduling from the plant's (``node.realtime_priority``
-1, jlo_controller/scheduling.py) and then sets up real time (SCHED_FIFO, memory locked, objects
frozen). Whatever that set-up costs must not fall on cycles it already answers: the drive
quick-stops after ``realtime_max_command_age_cycles`` (2) cycles without a fresh command and faults
after its watchdog's 100.

This bench is the plant: a node of its own (``plant``, with the parameters ``node.mode`` and
``node.realtime_priority`` a controller asks for) publishes /jlo/state at 1 kHz on wall time
from its first state on, and takes every /jlo/command in (raw: the stamp is read from the bytes),
for ``--seconds``. Per variant, one controller process (``ros2 run jlo_controller <controller>
--with-reference``, normal scheduler at start) per ``--repeats``, the variants interleaved:

* ``rt``: the plant says realtime, priority 50 (the controller follows it);
* ``normal``: the plant says realtime, priority 0 (the controller stays on the normal scheduler);

each with ``JLO_LOCK_MEMORY`` (jlo_msgs_py/realtime.py) set to the mode after the colon
(``rt:current``; no colon: the default), and with ``@base`` the controller of the tree
``--baseline`` names (its own ``.venv``: an A/B of the code in one run). Printed per run: when the
controller's first answer on time came (after the first state), the longest silence (the longest run of
consecutive cycles whose command came more than 2 cycles late or never: what the drive sees), how
many such silences longer than 2 cycles (quick stops) and than 100 (watchdog faults), and per
second the answer latency p50/p99/max and the cycles without an answer by the next deadline. This
process takes SCHED_FIFO ``--plant-priority`` (60) and locks its memory before its first state, as
the plant does.

    .venv/bin/python bench/bench_rt_startup.py [--seconds 10] [--variants rt,normal] [--repeats 1]
        [--controller pd_star] [--baseline /work/main]
"""

from __future__ import annotations

import argparse
import os
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from children import start as start_child
from children import stop as stop_child

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
STAMP = struct.Struct("<iI")
PERIOD_NS = 1_000_000
MAX_AGE = 2  # the drive's realtime_max_command_age_cycles
WATCHDOG = 100  # the drive's watchdog_cycles
BUSY_NS = 200_000


def one_run(variant: str, controller: str, seconds: float, tmp: Path, idx: int, tree_bins: dict) -> dict:
    import rclpy
    from jlo_device.qos import qos_profile
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    variant_, _, tree = variant.partition("@")
    sched, _, lock = variant_.partition(":")
    bin_dir = Path(tree_bins[tree]) if tree else VENV_BIN
    prio = {"rt": 50, "normal": 0}[sched]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = Node("plant", context=ctx)
    node.declare_parameter("node.mode", "realtime", ParameterDescriptor())
    node.declare_parameter("node.realtime_priority", prio, ParameterDescriptor())
    pub = node.create_publisher(JointState, topics.STATE, qos_profile(topics.spec(topics.STATE).qos))
    n_max = int(seconds * 1000) + 1
    t_cmd = np.full(n_max, np.nan)
    arrivals: list[tuple[int, int]] = []

    def on_command(raw: bytes) -> None:
        sec, nsec = STAMP.unpack_from(raw, 4)
        arrivals.append((time.monotonic_ns(), (sec * 1_000_000_000 + nsec) // PERIOD_NS))

    node.create_subscription(JointState, topics.COMMAND, on_command, qos_profile(topics.spec(topics.COMMAND).qos),
                             raw=True)
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONUNBUFFERED="1")
    if lock:
        env["JLO_LOCK_MEMORY"] = lock
    log = tmp / f"ctrl_{idx}.log"
    proc = start_child([str(bin_dir / "ros2"), "run", "jlo_controller", controller, "--with-reference"], env=env,
                       stdout=log.open("w"), stderr=subprocess.STDOUT, cwd=REPO)
    try:
        # The controller and its reference node subscribe /jlo/state; the controller publishes commands.
        deadline = time.monotonic() + 300
        while not (pub.get_subscription_count() >= 2 and node.count_publishers(topics.COMMAND) >= 1):
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f"{variant}: the controller did not come up:\n{log.read_text()}")
            ex.spin_once(timeout_sec=0.05)
        msg = JointState(name=["motor", "ankle"], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
        t_pub = np.zeros(n_max, dtype=np.int64)
        wall0 = time.time()
        clock = time.monotonic_ns
        t0 = clock()
        for k in range(n_max):
            due = t0 + k * PERIOD_NS
            while True:
                rem = due - clock()
                if rem <= BUSY_NS:
                    break
                ex.spin_once(timeout_sec=(rem - BUSY_NS) * 1e-9)
            while clock() < due:
                ex.spin_once(timeout_sec=0.0)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * PERIOD_NS, 1_000_000_000)
            t_pub[k] = clock()
            pub.publish(serialize_message(msg))
        end = clock() + 50 * PERIOD_NS
        while clock() < end:
            ex.spin_once(timeout_sec=0.005)
    finally:
        stop_child(proc)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    for t, k in arrivals:
        if 0 <= k < n_max and np.isnan(t_cmd[k]):
            t_cmd[k] = t
    lat_us = (t_cmd - t_pub) * 1e-3
    text = log.read_text()
    m = re.search(r"\[(\d+\.\d+)\] \[\w+\]: realtime scheduling[^\n]*", text)
    setup_s = float(m.group(1)) - wall0 if m else float("nan")
    answered = ~np.isnan(lat_us)
    # What the drive sees from the first answer on time on (a drive is enabled after it): a cycle
    # without a command at most MAX_AGE cycles old, i.e. the command for k came by the deadline of
    # k + MAX_AGE.
    ok = answered & (lat_us < (MAX_AGE * PERIOD_NS) * 1e-3)
    first = int(np.argmax(ok)) if ok.any() else n_max
    runs, cur, longest, longest_at = [], 0, 0, -1
    for k in range(first, n_max):
        if ok[k]:
            if cur:
                runs.append(cur)
            cur = 0
        else:
            cur += 1
            if cur > longest:
                longest, longest_at = cur, k - cur + 1
    if cur:
        runs.append(cur)
    per_s = []
    for s in range(int(seconds)):
        sl = lat_us[s * 1000:(s + 1) * 1000]
        got = sl[~np.isnan(sl)]
        late = int(np.sum(np.isnan(sl) | (sl >= PERIOD_NS * 1e-3)))
        per_s.append((np.percentile(got, 50) if len(got) else np.nan, np.percentile(got, 99) if len(got) else np.nan,
                      got.max() if len(got) else np.nan, late))
    return {"variant": variant, "first_answer_ms": first, "setup_s": setup_s, "longest": longest,
            "longest_at_ms": longest_at, "quick_stops": sum(1 for r in runs if r > MAX_AGE),
            "watchdog": sum(1 for r in runs if r >= WATCHDOG), "per_s": per_s,
            "rt_line": m.group(0) if m else "(no realtime scheduling line)"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--variants", default="rt,normal")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--controller", default="pd_star")
    ap.add_argument("--plant-priority", type=int, default=60)
    ap.add_argument("--baseline", default="", help="a worktree with its own .venv: the variants ending in @base")
    args = ap.parse_args()
    import tempfile

    import domain_coordinator
    from jlo_msgs_py.realtime import make_realtime

    notes, _restore = make_realtime(args.plant_priority, lock_memory=True)
    print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; this process: {'; '.join(notes)}",
          flush=True)
    with domain_coordinator.domain_id() as domain, tempfile.TemporaryDirectory() as td:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        idx = 0
        for _rep in range(args.repeats):
            for variant in args.variants.split(","):
                r = one_run(variant, args.controller, args.seconds, Path(td), idx,
                            {"base": str(Path(args.baseline) / ".venv" / "bin")})
                idx += 1
                print(f"{r['variant']:16s} first answer on time {r['first_answer_ms']} ms after the first state; "
                      f"set-up line at {r['setup_s']:+.3f} s; longest silence {r['longest']} cycles (from cycle "
                      f"{r['longest_at_ms']}); silences > {MAX_AGE} cycles: {r['quick_stops']}, >= {WATCHDOG}: "
                      f"{r['watchdog']}  (load {os.getloadavg()[0]:.2f})", flush=True)
                tail = sum(x[3] for x in r["per_s"][1:])
                print(f"    after the first second: {tail} of {1000 * (len(r['per_s']) - 1)} cycles unanswered by the "
                      "next deadline", flush=True)
                print("    per second p50/p99/max us, unanswered by the next deadline: " + "  ".join(
                    f"{a:.0f}/{b:.0f}/{c:.0f},{d}" for a, b, c, d in r["per_s"]), flush=True)
                print(f"    {r['rt_line'][:200]}", flush=True)
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
