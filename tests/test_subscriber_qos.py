"""The stack's own subscribers of the per-cycle topics read keep-all (topics.CYCLE_SUB_QOS), and a
stopped keep-all reader never holds a real-time plant.

Why keep-all: a reliable keep-last reader of the lock-step loop's keep-all writers can go deaf for
good after its process was stopped about a second while the loop ran (Fast DDS 2.14 leaks its
change pool; topics.CYCLE_SUB_QOS). That takes minutes of stops to show
(bench/bench_stalled_stack.py, bench/bench_stalled_reader.py); here the nodes' subscriptions are
checked instead, as the nodes create them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import HistoryPolicy

from jlo_msgs_py import topics

PER_CYCLE = {s.name.lstrip("/") for s in topics.TOPICS if "every control cycle" in s.rate}


def _per_cycle_histories(node) -> dict[str, HistoryPolicy]:
    return {s.topic_name.lstrip("/"): s.qos_profile.history for s in node.subscriptions
            if s.topic_name.lstrip("/") in PER_CYCLE}


def test_the_stacks_subscribers_of_the_per_cycle_topics_read_keep_all(ros_context) -> None:
    from controller_util import overrides
    from jlo_controller.controller_node import ControllerNode
    from jlo_controller.manager_node import ManagerNode
    from jlo_controller.phase_estimator_node import PhaseEstimatorNode
    from jlo_controller.reference_node import ReferenceNode
    from jlo_ident.core import excitation
    from jlo_ident.excite_node import ExciteNode

    gait_triggered = overrides({"pulses.trigger": "gait_phase", "pulses.phase_source": "truth"})
    controller = ControllerNode("pd_star", context=ros_context)
    controller.trigger_configure()  # its subscriptions are made on configure
    nodes = {
        "reference": ReferenceNode(context=ros_context),
        "reference (gait-triggered)": ReferenceNode(node_name="reference_gait", context=ros_context,
                                                    parameter_overrides=gait_triggered),
        "pd_star": controller,
        "phase_estimator": PhaseEstimatorNode(context=ros_context),
        "manager": ManagerNode(context=ros_context),
        "excite": ExciteNode(excitation.build("motor"), context=ros_context, start=False),
    }
    seen = {name: _per_cycle_histories(node) for name, node in nodes.items()}
    assert all(seen.values()), f"a node without a per-cycle subscription: {seen}"  # the check is not empty
    assert "jlo/gait/phase" in seen["reference (gait-triggered)"], seen
    keep_last = {name: [t for t, h in hist.items() if h != HistoryPolicy.KEEP_ALL] for name, hist in seen.items()}
    assert not any(keep_last.values()), f"per-cycle subscriptions that are not keep-all: {keep_last}"


# The stopped reader's lease: long enough that it stays matched through the publishes below.
PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
  <participant profile_name="reader" is_default_profile="true"><rtps><builtin><discovery_config>
    <leaseDuration><sec>60</sec></leaseDuration>
    <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
  </discovery_config></builtin></rtps></participant>
</profiles></dds>
"""

READER = """
import sys, rclpy
from jlo_device.qos import qos_profile
from jlo_msgs_py import topics
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("jlo_test_stopped_keep_all_reader")
node.create_subscription(JointState, sys.argv[1], lambda m: None, qos_profile(topics.CYCLE_SUB_QOS))
print("ready", flush=True)
rclpy.spin(node)
"""


@pytest.mark.timeout(120)
def test_a_stopped_keep_all_reader_never_holds_a_realtime_plants_writer(ros_context, tmp_path) -> None:
    """The plant's per-cycle writers in realtime (PLANT_CYCLE_QOS, not lock-step: keep-last 10)
    beside a stopped keep-all reader: every publish returns, none is refused. (A keep-all writer's
    publish is refused once 5000 samples wait for that reader: tests/test_backpressure.py.)"""
    import rclpy
    from jlo_device.qos import qos_profile
    from sensor_msgs.msg import JointState

    topic = f"/jlo_test/realtime_state_{os.getpid()}"
    profile = tmp_path / "reader.xml"
    profile.write_text(PROFILE)
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
    reader = subprocess.Popen([sys.executable, "-c", READER, topic], env=env, stdout=subprocess.PIPE, text=True)
    node = rclpy.create_node("jlo_test_realtime_writer", context=ros_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        assert reader.stdout is not None and reader.stdout.readline().strip() == "ready"
        pub = node.create_publisher(JointState, topic, qos_profile(topics.PLANT_CYCLE_QOS, lockstep=False))
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() == 1
        msg = JointState(name=["motor", "ankle"], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
        pub.publish(msg)
        os.kill(reader.pid, signal.SIGSTOP)  # matched, taking and acknowledging nothing from now on
        refused = 0
        for i in range(12_000):  # over twice a keep-all writer's 5000 and the reader's 5000
            msg.header.stamp.nanosec = i
            try:
                pub.publish(msg)
            except _rclpy.RCLError:
                refused += 1
        assert refused == 0
        assert pub.get_subscription_count() == 1  # still matched all along (its lease: 60 s)
    finally:
        os.kill(reader.pid, signal.SIGKILL)
        reader.wait()
        ex.shutdown()
        node.destroy_node()


def test_echo_and_hz_read_the_keep_all_per_cycle_topics_best_effort(ros_context) -> None:
    """``ros2 topic echo|hz`` of the front: best effort on /jlo/state (keep-all writers in lock-step),
    reliable as ros2topic chooses on /jlo/drive/status, and what a --qos option asks for."""
    import argparse

    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from jlo_device.qos import qos_profile
    from jlo_msgs_py.cli.qos import add_qos_arguments, subscription_qos
    from rclpy.qos import ReliabilityPolicy
    from sensor_msgs.msg import JointState

    parser = argparse.ArgumentParser()
    add_qos_arguments(parser, "subscribe", "sensor_data")
    node = rclpy.create_node("jlo_test_echo_qos", context=ros_context)
    node.create_publisher(JointState, "/left/jlo/state", qos_profile(topics.PLANT_CYCLE_QOS, lockstep=True))
    node.create_publisher(DiagnosticStatus, "/left/jlo/drive/status", qos_profile(topics.LATCHED_QOS))
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        while (not node.get_publishers_info_by_topic("/left/jlo/state")
               or not node.get_publishers_info_by_topic("/left/jlo/drive/status")) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)

        def chosen(topic: str, *argv: str) -> ReliabilityPolicy:
            return subscription_qos(node, topic, parser.parse_args(list(argv))).reliability

        assert chosen("/left/jlo/state") == ReliabilityPolicy.BEST_EFFORT
        assert chosen("/left/jlo/drive/status") == ReliabilityPolicy.RELIABLE  # matches its publisher
        assert chosen("/left/jlo/state", "--qos-reliability", "reliable") == ReliabilityPolicy.RELIABLE
    finally:
        ex.shutdown()
        node.destroy_node()
