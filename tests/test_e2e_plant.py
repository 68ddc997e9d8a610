"""End to end: ``ros2 run jlo_sim plant`` as a subprocess, driven from this test process.

The plant gets a params file and ``-p`` overrides through ``ros2 run``; a controller in this
process closes the loop in lock-step; the trajectory must equal the offline core's, and the
plant must exit by itself (``node.max_cycles``) with code 0.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from jlo_sim.node import load_config
from rosutil import RecordingController, make_executor, spin_until, start_process, stop_process
from test_plant_node import offline_closed_loop, pulse_law

pytestmark = pytest.mark.e2e


def test_ros2_run_plant_lockstep_against_controller_in_another_process(ros_context, tmp_path):
    n = 400
    params_file = tmp_path / "plant.yaml"
    params_file.write_text("plant:\n  ros__parameters:\n    gait:\n      stride_period_s: 0.8\n"
                           "    motor:\n      velocity_limit_rad_s: 400.0\n")
    proc = start_process(["ros2", "run", "jlo_sim", "plant", "--ros-args", "--params-file", str(params_file),
                          "-p", f"node.max_cycles:={n}", "-p", "drive.watchdog_cycles:=50"])
    ctrl = RecordingController(ros_context, "e2e_ctrl", pulse_law)
    # A passive listener (as a recorder is): it must get every cycle, the last ones included,
    # although the plant exits right after its last cycle (it waits for the acknowledgements).
    from jlo_sim.node import qos_profile
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    listener = Node("e2e_listener", context=ros_context)
    heard: set[int] = set()
    listener.create_subscription(JointState, topics.STATE,
                                 lambda m: heard.add((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // 10**6),
                                 qos_profile(topics.CYCLE_QOS))
    ex = make_executor(ros_context, ctrl.node, listener, events=True)
    try:
        assert spin_until(ex, lambda: n in ctrl.states or proc.poll() is not None, timeout_s=120.0)
        assert n in ctrl.states, stop_process(proc)
        proc.wait(timeout=60)
        spin_until(ex, lambda: len(heard) == n + 1, timeout_s=5.0)
    except subprocess.TimeoutExpired:
        pass
    finally:
        out = stop_process(proc)
        ex.shutdown()
        ctrl.destroy()
        listener.destroy_node()
    assert proc.returncode == 0, out
    assert heard == set(range(n + 1))
    assert "plant ready: lockstep" in out and "Traceback" not in out
    params, _ = load_config(params_file)
    assert params.gait.stride_period_s == 0.8 and params.motor.velocity_limit_rad_s == 400.0
    assert np.array_equal(ctrl.trajectory(0, n), offline_closed_loop(params, pulse_law, n))


def test_ctrl_c_of_a_running_plant_and_controller_is_a_clean_exit(ros_context):
    """SIGTERM (what ``kill`` and process supervisors send) to ``ros2 run jlo_sim plant`` and SIGINT
    (Ctrl-C) to ``ros2 run jlo_controller pd_star`` while they run the loop flat out: a callback is
    nearly always running then, and its publish races the shutdown. Both must exit with 0 and print
    no traceback or fatal callback error (jlo_msgs_py.termination: SIGTERM does what Ctrl-C does;
    one run covers both signals)."""
    import signal

    from jlo_controller.reference_node import ReferenceNode
    from jlo_sim.node import qos_profile
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    plant = start_process(["ros2", "run", "jlo_sim", "plant"])
    ctrl = start_process(["ros2", "run", "jlo_controller", "pd_star"])
    ref = ReferenceNode(context=ros_context)
    listener = Node("ctrl_c_listener", context=ros_context)
    stamps: list[int] = []
    listener.create_subscription(JointState, topics.STATE, lambda m: stamps.append(m.header.stamp.nanosec),
                                 qos_profile(topics.CYCLE_QOS))
    ex = make_executor(ros_context, ref, listener, events=True)
    try:
        assert spin_until(ex, lambda: len(set(stamps)) >= 500 or plant.poll() is not None
                          or ctrl.poll() is not None, timeout_s=120.0)
        assert len(set(stamps)) >= 500, "the loop never ran"
        for proc, sig in ((plant, signal.SIGTERM), (ctrl, signal.SIGINT)):
            proc.send_signal(sig)
        spin_until(ex, lambda: plant.poll() is not None and ctrl.poll() is not None, timeout_s=30.0)
    finally:
        outs = [stop_process(p) for p in (plant, ctrl)]
        ex.shutdown()
        listener.destroy_node()
        ref.destroy_node()
    for proc, out in zip((plant, ctrl), outs, strict=True):
        assert proc.returncode == 0, out
        for bad in ("Traceback", "FATAL", "Error occurred", "error:"):
            assert bad not in out, out
