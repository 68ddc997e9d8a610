"""A console script keeps its DDS participant until the process ends (termination.init_rclpy):
the hidden node that holds it is in the graph while ``ros2 run jlo_controller reference`` runs,
one per process; a main called as a library function makes none."""

from __future__ import annotations

import pytest
from rclpy.node import Node
from rosutil import make_executor, spin_until, start_process, stop_process

from jlo_msgs_py import termination


@pytest.mark.e2e
def test_a_running_console_script_holds_its_participant_with_one_hidden_node(ros_context) -> None:
    proc = start_process(["ros2", "run", "jlo_controller", "reference"])
    probe = Node("participant_probe", context=ros_context)
    ex = make_executor(ros_context, probe)
    anchor = f"{termination.ANCHOR_PREFIX}{proc.pid}_0"
    try:
        def names() -> list[str]:
            return [n for n, _ns in probe.get_node_names_and_namespaces()]

        assert spin_until(ex, lambda: "reference" in names() and anchor in names(), timeout_s=120.0), names()
        assert [n for n in names() if n.startswith(f"{termination.ANCHOR_PREFIX}{proc.pid}_")] == [anchor]
        # no rosout, no topic of the stack: only what every rclpy node publishes
        assert [t for t, _ in probe.get_publisher_names_and_types_by_node(anchor, "/")] == ["/parameter_events"]
        assert probe.get_service_names_and_types_by_node(anchor, "/") == []  # no parameter services
    finally:
        out = stop_process(proc)
        ex.shutdown()
        probe.destroy_node()
    assert proc.returncode == 0 and "Traceback" not in out, out


def test_a_library_call_holds_no_participant(ros_context) -> None:
    before = len(termination._anchors)
    termination.hold_participant(ros_context)  # no console script runs in the test process
    assert len(termination._anchors) == before
