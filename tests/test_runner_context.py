"""The experiment runner's participant (jlo_controller.experiments.ros_context): in a library call
it outlives the nodes of each run and is destroyed only once no other node is left in the graph,
so that no discovery callback can be in flight when Fast DDS destroys it (docs/signals.md).

The console script's side (one held participant for all scenarios and runs) is checked in
test_experiment_ros.py, on the real ``ros2 run jlo_controller experiment``."""

from __future__ import annotations

import pytest
import rclpy
from jlo_controller.experiments.ros_context import runner_context
from rosutil import make_executor, spin_until, start_process, stop_process


@pytest.mark.e2e
def test_in_a_library_call_the_participant_outlives_the_runs_and_goes_once_the_graph_is_empty() -> None:
    rc = runner_context()  # a library call (no console script runs here): a new one, not held
    assert not rc.held
    proc = start_process(["ros2", "run", "jlo_controller", "reference"])
    try:
        # a run: its node and executor on the runner's context; the run's end destroys them
        node = rclpy.create_node("jlo_experiment", context=rc.context)
        ex = make_executor(rc.context, node)
        assert spin_until(ex, lambda: "/reference" in rc.others_in_graph(), timeout_s=120.0), rc.others_in_graph()
        ex.shutdown()
        node.destroy_node()
        assert rc.context.ok() and "/reference" in rc.others_in_graph()  # the participant is still there
    finally:
        out = stop_process(proc)
    assert proc.returncode == 0 and "Traceback" not in out, out
    # The reference's own node is gone at its exit; the participant that held it (its hidden node,
    # termination.init_rclpy) goes only when its lease runs out: close() waits for that.
    rc.close()
    assert rc.left_in_graph == (), rc.left_in_graph
    assert not rc.context.ok()

