"""``excite`` before its first command: who publishes /jlo/state is found out by discovery, not by a
short timeout (with a timeout, a plant node slow to appear on a loaded machine would be taken for hardware)."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rosutil import BackgroundSpin, run_cli
from sensor_msgs.msg import JointState

from jlo_msgs_py import convert, topics

pytestmark = pytest.mark.e2e


def test_no_plant_at_all_is_an_error_naming_the_topic() -> None:
    proc = run_cli(["ros2", "run", "jlo_ident", "excite", "--experiment", "motor", "--timeout-s", "1"])
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (
        f"excite: error: nobody publishes {topics.STATE} within 1 s (is the plant running?)")


def test_a_state_publisher_that_is_no_plant_node_is_hardware_and_the_recorder_count_is_waited_for(
        ros_context) -> None:
    """A bridge node publishes /jlo/state: the set-up check is skipped with a warning naming it.
    Nobody subscribes to /jlo/command, so ``--subscribers 2`` cannot be met: an error that says so.
    ``--timeout-s`` bounds both excite's discovery of the bridge and the (here hopeless) wait for
    subscribers, so it is what this test takes: 10 s, several of Fast DDS's periodic participant
    announcements (3 s), for a machine too loaded to catch the first ones (2 s used to fail)."""
    bridge = rclpy.create_node("jlo_hardware_bridge", context=ros_context)
    pub = bridge.create_publisher(JointState, topics.STATE, 10)
    bridge.create_timer(0.05, lambda: pub.publish(convert.state_to_msg(0, np.zeros(6))))
    try:
        with BackgroundSpin(ros_context, bridge):
            proc = run_cli(["ros2", "run", "jlo_ident", "excite", "--experiment", "motor", "--timeout-s", "10",
                            "--subscribers", "2"])
    finally:
        bridge.destroy_node()
    assert proc.returncode == 2, proc.stderr
    assert (f"excite: warning: {topics.STATE} comes from jlo_hardware_bridge, no node 'plant' (hardware?): "
            "set-up not checked") in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(
        f"excite: error: 0 subscriber(s) of {topics.COMMAND} within 10.0 s, --subscribers asks for 2")
    assert "Traceback" not in proc.stderr


def test_bad_wait_options_are_refused_before_ros_starts() -> None:
    proc = run_cli(["ros2", "run", "jlo_ident", "excite", "--experiment", "motor", "--subscribers", "0"])
    assert proc.returncode == 2
    assert proc.stderr.strip() == "excite: error: --subscribers must be >= 1, got 0"
