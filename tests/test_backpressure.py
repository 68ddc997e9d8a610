"""A keep-all per-cycle publisher whose reader stops acknowledging waits for it instead of
crashing (jlo_msgs_py.backpressure.publish_acked, used by the plant, the reference and the
controllers).

The reader is a real subscriber in another process, SIGSTOPped: it stays matched (its participant
announces a 6 s lease of its own, from a profile written here) but acknowledges nothing. A plain
``publish`` then fails with RCLError once the writer's history is full (what took a reference
node down under load); ``publish_acked`` waits for the acknowledgements and goes on once the
reader is dropped at the end of its lease, without raising."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from jlo_msgs_py.backpressure import publish_acked, reliable_subscribers
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64

TOPIC = "/jlo_test/backpressure"
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10, reliability=ReliabilityPolicy.RELIABLE)

SUBSCRIBER = f"""
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64
rclpy.init()
node = rclpy.create_node("jlo_test_stopped_reader")
node.create_subscription(UInt64, "{TOPIC}", lambda m: None,
                         QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=10, reliability=ReliabilityPolicy.RELIABLE))
print("ready", flush=True)
rclpy.spin(node)
"""

# The reader is dropped ~6 s after its SIGSTOP (6.07 s in two runs at load 5): the
# plain publishes below fill the writer's history and fail within 0.2-0.5 s of it (load 5-9).
PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
  <participant profile_name="reader" is_default_profile="true"><rtps><builtin><discovery_config>
    <leaseDuration><sec>6</sec></leaseDuration>
    <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
  </discovery_config></builtin></rtps></participant>
</profiles></dds>
"""


def _until(condition, timeout_s: float, step) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        step()
    return True


@pytest.mark.timeout(120)
def test_a_reader_that_stops_acknowledging_is_waited_for_not_a_crash(ros_context, tmp_path):
    import rclpy

    profile = tmp_path / "reader.xml"
    profile.write_text(PROFILE)
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
    reader = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], env=env, stdout=subprocess.PIPE, text=True)
    node = rclpy.create_node("jlo_test_backpressure", context=ros_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        assert reader.stdout is not None and reader.stdout.readline().strip() == "ready"
        pub = node.create_publisher(UInt64, TOPIC, KEEP_ALL)
        assert _until(lambda: pub.get_subscription_count() == 1, 60.0, lambda: ex.spin_once(timeout_sec=0.05))
        # what the wait's warning names: the reliable subscribers, the stopped one among them
        assert _until(lambda: reliable_subscribers(node, TOPIC) == "/jlo_test_stopped_reader", 30.0,
                      lambda: ex.spin_once(timeout_sec=0.05)), reliable_subscribers(node, TOPIC)
        os.kill(reader.pid, signal.SIGSTOP)  # matched, acknowledging nothing from now on

        msg = UInt64()
        with pytest.raises(_rclpy.RCLError):  # what a plain publish does once the history is full
            for i in range(100_000):
                msg.data = i
                pub.publish(msg)
        waits = 0
        for i in range(1000):
            msg.data = i
            waits += publish_acked(node, pub, msg)
        assert waits >= 1  # the history was full: it waited for the reader ...
        # ... until its lease ran out and it was dropped. The wait ends once Fast DDS has removed the
        # reader from the writer; the matched count rmw reports is kept by the writer's listener,
        # which may hear of that removal a moment later: it can still read 1 here.
        assert _until(lambda: pub.get_subscription_count() == 0, 30.0, lambda: ex.spin_once(timeout_sec=0.05))
    finally:
        os.kill(reader.pid, signal.SIGKILL)
        reader.wait()
        ex.shutdown()
        node.destroy_node()
