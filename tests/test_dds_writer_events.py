"""A reliable writer does not wake its Fast DDS event thread once per sample (the stack's profile).

Fast DDS 2.14 restarts a reliable reader's NACK-suppression timer with every sample its writer
sends it, and a restart after the timer has fired wakes the participant's event thread (dds.ev.N),
which then takes the writer's mutex to fire it. With Fast DDS's default suppression (0) a writer
wakes it about once per sample; the stack's profile (``jlo_msgs_py/fastdds_profiles.xml``: 5 ms)
keeps the timer running across the next samples, so the thread wakes a few times per 5 ms and
reader at most. The writer here is a separate process that runs a lock-step ping-pong with one
reliable reader, as the loop's plant and controller do (a sample, then the reader's echo of it,
then the next), and counts its event threads' voluntary context switches (each wake-up of a
sleeping thread is one) around the exchange. Lock-step keeps the reader's shared-memory port from
filling (a burst of thousands of samples overflows it, and the reader's repair requests then wake
the event thread as often as the machine's scheduling decides).
"""

from __future__ import annotations

import json
import sys

from rosutil import start_process, stop_process

SAMPLES = 2000
SUPPRESSION_S = 0.005  # nackSupressionDuration in jlo_msgs_py/fastdds_profiles.xml

QOS = "QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=N, reliability=ReliabilityPolicy.RELIABLE)"

READER = r"""
import sys
import jlo_msgs_py, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node("event_probe_reader")
N = int(sys.argv[1])
got = []
echo = node.create_publisher(Float64, "/event_probe_echo", QOS)
def on_sample(m):
    echo.publish(m)
    if m.data >= 0:  # not one of the writer's pings
        got.append(m.data)
node.create_subscription(Float64, "/event_probe", on_sample, QOS)
print("ready", flush=True)
while len(got) < N:
    rclpy.spin_once(node, timeout_sec=0.1)
print("got", len(got), got == [float(i) for i in range(N)], flush=True)
while rclpy.ok() and node.count_publishers("/event_probe") > 0:  # until the writer has every echo
    rclpy.spin_once(node, timeout_sec=0.05)
""".replace("QOS", QOS)

WRITER = r"""
import json, sys, time
from pathlib import Path
import jlo_msgs_py, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

def event_thread_switches():
    n = 0
    for task in Path("/proc/self/task").iterdir():
        if (task / "comm").read_text().startswith("dds.ev"):
            status = (task / "status").read_text().splitlines()
            n += int(next(x for x in status if x.startswith("voluntary_ctxt_switches")).split()[1])
    return n

N = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node("event_probe_writer")
pub = node.create_publisher(Float64, "/event_probe", QOS)
echoed, pinged = [], []
node.create_subscription(Float64, "/event_probe_echo",
                         lambda m: (echoed if m.data >= 0 else pinged).append(m.data), QOS)
deadline = time.monotonic() + 60
msg = Float64()
msg.data = -1.0  # a ping until both directions are matched (nothing published before that is seen)
while not pinged:
    if time.monotonic() > deadline:
        raise SystemExit("no echo")
    if pub.get_subscription_count() >= 1:
        pub.publish(msg)
    rclpy.spin_once(node, timeout_sec=0.05)
e0, t0 = event_thread_switches(), time.monotonic()
for i in range(N):
    msg.data = float(i)
    pub.publish(msg)
    while len(echoed) <= i and time.monotonic() < deadline + 60:
        rclpy.spin_once(node, timeout_sec=0.1)
t1, e1 = time.monotonic(), event_thread_switches()
assert echoed == [float(i) for i in range(N)], (len(echoed), echoed[:3])
print(json.dumps({"wakeups": e1 - e0, "seconds": t1 - t0}), flush=True)
node.destroy_node()  # every echo is in: the reader has everything (it ends once this publisher is gone)
rclpy.shutdown()
""".replace("QOS", QOS)


def test_a_reliable_writer_wakes_its_event_thread_per_suppression_period_not_per_sample() -> None:
    reader = start_process([sys.executable, "-c", READER, str(SAMPLES)])
    writer = None
    try:
        assert reader.stdout.readline().strip() == "ready"
        writer = start_process([sys.executable, "-c", WRITER, str(SAMPLES)])
        line = writer.stdout.readline()
        assert line.startswith("{"), line + stop_process(writer)
        r = json.loads(line)
        # Per suppression period the thread sleeps a few times: until the restart's notify, until
        # the timer is due, on the writer's mutex while firing it, and for the echo's subscription;
        # measured 2.5-3.6 per period (153-261 wake-ups in 0.30-0.41 s, idle machine), against
        # 35-55 per period (2 700-4 600 in 0.35-0.42 s) with Fast DDS's default 0
        # (bench/fastdds_nack0.xml). The participant's periodic events (announcements every
        # 0.25 s) add a few. The bound: 8 per period, so a slower (loaded) exchange has more room.
        bound = 40 + 8 * r["seconds"] / SUPPRESSION_S
        assert r["wakeups"] <= bound, \
            f"{r['wakeups']} event-thread wake-ups for {SAMPLES} samples in {r['seconds']:.3f} s"
        # and the reliable reader got every sample, in order, and ended by itself once the writer left
        assert reader.stdout.readline().split() == ["got", str(SAMPLES), "True"]
        assert reader.wait(timeout=60) == 0
    finally:
        stop_process(reader)
        if writer is not None:
            stop_process(writer)
