"""A keep-all per-cycle publisher whose reader stops acknowledging waits for it instead of
crashing (jlo_msgs_py.backpressure.publish_acked, used by the plant, the reference and the
controllers).

The reader is a real subscriber in another process, SIGSTOPped: it stays matched (its participant
announces a 6 s lease of its own, from a profile written here) but acknowledges nothing. A plain
``publish`` then fails with RCLError once the writer's history is full (what took a reference
node down under load); ``publish_acked`` waits for the acknowledgements and goes on once the
reader is dropped at the end of its lease, without raising.

The stopped reader talks UDP on 127.0.0.1 only (its profile; ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``
in its environment, because under LOCALHOST rmw_fastrtps replaces a profile's transports with its
own shared memory + UDP), so the writer's sends never wait for it. Over shared memory they depend on
where the stop caught the reader (Fast DDS 2.14): stopped inside its port's critical section, it
holds the port's interprocess mutex, and a send to that port waits 1 s for it (Fast DDS's lock
timeout) until the port is found unhealthy and recreated, three sends later; every later send then
reopens the recreated port, which has no listener, at about 1 ms a send. The 5000 plain publishes
that fill the history then outlasted the 6 s lease and none failed: 6 of 10 runs beside a DDS
flood and 2 CPU hogs (load 3-10). Over UDP the history filled in 0.35-0.4 s in 5 runs of 5 there."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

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

# The reader is dropped ~6 s after its SIGSTOP (6.0-6.2 s at load 1-10): the plain publishes
# below fill the writer's history (5000 samples) and fail within 0.15-0.4 s of it (load 1-10).
# UDP on 127.0.0.1 only: the unicast locators set, so no default multicast one.
PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
  <transport_descriptors><transport_descriptor>
    <transport_id>udp_localhost</transport_id><type>UDPv4</type>
    <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
  </transport_descriptor></transport_descriptors>
  <participant profile_name="reader" is_default_profile="true"><rtps>
    <builtin>
      <discovery_config>
        <leaseDuration><sec>6</sec></leaseDuration>
        <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
      </discovery_config>
      <metatrafficUnicastLocatorList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></metatrafficUnicastLocatorList>
      <initialPeersList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></initialPeersList>
    </builtin>
    <defaultUnicastLocatorList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></defaultUnicastLocatorList>
    <userTransports><transport_id>udp_localhost</transport_id></userTransports>
    <useBuiltinTransports>false</useBuiltinTransports>
  </rtps></participant>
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
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile), ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
    reader = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], env=env, stdout=subprocess.PIPE, text=True)
    node = rclpy.create_node("jlo_test_backpressure", context=ros_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        assert reader.stdout is not None and reader.stdout.readline().strip() == "ready"
        maps = Path(f"/proc/{reader.pid}/maps").read_text().splitlines()
        shm = [line.split()[-1] for line in maps if "/dev/shm/fastrtps" in line]
        assert shm == [], shm  # the profile took effect: no shared-memory port or segment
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
