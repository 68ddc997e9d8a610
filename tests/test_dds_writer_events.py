"""A reliable writer does not wake its Fast DDS event thread once per sample (the stack's profile).

Fast DDS 2.14 restarts a reliable reader's NACK-suppression timer with every sample its writer
sends it, and a restart after the timer has fired wakes the participant's event thread (dds.ev.N),
which then takes the writer's mutex to fire it. With Fast DDS's default suppression (0) a writer
that publishes faster than that thread sleeps wakes it about once per sample; the stack's profile
(``jlo_msgs_py/fastdds_profiles.xml``: 5 ms) keeps the timer running across the next samples, so
the thread wakes a few times per 5 ms and reader at most. The writer here is a separate process that
publishes 3000 samples as fast as it can to one reliable reader and counts its event threads'
voluntary context switches (each wake-up of a sleeping thread is one) around the burst.
"""

from __future__ import annotations

import json
import sys

from rosutil import start_process, stop_process

SAMPLES = 3000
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
node.create_subscription(Float64, "/event_probe", lambda m: got.append(m.data),
                         QOS)
print("ready", flush=True)
while len(got) < N:
    rclpy.spin_once(node, timeout_sec=0.1)
print("got", len(got), got == [float(i) for i in range(N)], flush=True)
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
deadline = time.monotonic() + 60
while pub.get_subscription_count() < 1:
    if time.monotonic() > deadline:
        raise SystemExit("no reader matched")
    rclpy.spin_once(node, timeout_sec=0.05)
msg = Float64()
e0, t0 = event_thread_switches(), time.monotonic()
for i in range(N):
    msg.data = float(i)
    pub.publish(msg)
t1, e1 = time.monotonic(), event_thread_switches()
print(json.dumps({"wakeups": e1 - e0, "seconds": t1 - t0}), flush=True)
while rclpy.ok() and pub.get_subscription_count() > 0:  # stay until the reader has everything
    rclpy.spin_once(node, timeout_sec=0.05)
""".replace("QOS", QOS)


def test_a_reliable_writer_wakes_its_event_thread_at_most_once_per_suppression_period() -> None:
    reader = start_process([sys.executable, "-c", READER, str(SAMPLES)])
    writer = None
    try:
        assert reader.stdout.readline().strip() == "ready"
        writer = start_process([sys.executable, "-c", WRITER, str(SAMPLES)])
        line = writer.stdout.readline()
        assert line.startswith("{"), line + stop_process(writer)
        r = json.loads(line)
        # Per suppression period the thread may sleep three times: until the restart's notify, until
        # the timer is due, and on the writer's mutex while firing it; the participant's periodic
        # events (announcements every 0.25 s, the discovery of the reader just matched) add a few.
        # A wake-up per sample would be ~SAMPLES.
        bound = 40 + 3 * r["seconds"] / SUPPRESSION_S
        assert r["wakeups"] <= bound, \
            f"{r['wakeups']} event-thread wake-ups for {SAMPLES} samples in {r['seconds']:.3f} s"
        # and the reliable reader still got every sample, in order, and ended by itself
        assert reader.stdout.readline().split() == ["got", str(SAMPLES), "True"]
        assert reader.wait(timeout=60) == 0
    finally:
        stop_process(reader)
        if writer is not None:
            stop_process(writer)
