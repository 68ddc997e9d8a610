"""In-process: the plant tells command sources apart by the publishing endpoint, and logs
every drive fault once, at ERROR, when it happens (and its reset)."""

from __future__ import annotations

import math

import numpy as np
from jlo_device.drive import DriveState, FaultReason
from jlo_sim.node import PlantNode
from rclpy.parameter import Parameter
from rosutil import RecordingController, make_executor, spin_until
from std_srvs.srv import Trigger

from jlo_msgs_py import topics


def hold_law(value: float):
    def law(_stamp_ns: int, _m: np.ndarray) -> float:
        return value
    return law


def test_two_controllers_with_the_same_name_fault_two_sources(ros_context):
    # Two nodes named pd_star with the same frame_id: a drive that told sources apart by
    # name would take them for one source and count the second command of every cycle a "duplicate".
    # The nodes are destroyed at the end: a shut-down context's nodes stay in the DDS graph while
    # they are referenced, and this faulted plant's latched drive status would reach later tests.
    plant = PlantNode(context=ros_context)
    first = RecordingController(ros_context, "pd_star", hold_law(5.0), source="/pd_star")
    nodes = [first.node, plant]
    ex = make_executor(ros_context, plant, first.node, events=True)
    try:
        assert spin_until(ex, lambda: plant.plant.cycle >= 20)
        assert plant.drive.enabled
        twin = RecordingController(ros_context, "pd_star", hold_law(0.0), source="/pd_star")
        nodes.insert(0, twin.node)
        ex.add_node(twin.node)
        assert spin_until(ex, lambda: plant.drive.faulted)
        d = plant.drive
        assert d.fault_reason is FaultReason.TWO_SOURCES
        assert d.fault_source == "/pd_star" and "same name" in d.fault_detail
        assert d.counters.duplicate_commands <= 1  # not one per cycle
    finally:
        ex.shutdown()
        for node in nodes:
            node.destroy_node()


def test_a_fault_is_logged_once_at_error_and_its_reset_too(ros_context, capfd):
    plant = PlantNode(context=ros_context, parameter_overrides=[
        Parameter("node.lockstep_resend_timeout_s", value=0.02)])
    bad_from = 30
    ctrl = RecordingController(ros_context, "ctrl_nan",
                               lambda stamp_ns, m: math.nan if stamp_ns >= bad_from * 1_000_000 else 1.0)
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    try:
        assert spin_until(ex, lambda: plant.drive.faulted)
        # The controller keeps sending NaN (and the plant free-runs later): still one fault, one line.
        n_after = plant.drive.counters.commands_while_fault
        assert spin_until(ex, lambda: plant.drive.counters.commands_while_fault >= n_after + 5)
        assert plant.drive.fault_reason is FaultReason.NON_FINITE_COMMAND
        client = ctrl.node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)
        assert spin_until(ex, client.service_is_ready)
        fut = client.call_async(Trigger.Request())
        assert spin_until(ex, fut.done) and fut.result().success
        assert plant.drive.state is not DriveState.FAULT or plant.drive.counters.faults == 2
        err = capfd.readouterr().err
        errors = [line for line in err.splitlines() if "[ERROR]" in line and "[plant]" in line]
        assert len(errors) == plant.drive.counters.faults >= 1, err
        first = errors[0]
        assert "non_finite_command" in first and f"cycle {bad_from}" in first and "ctrl_nan" in first
        assert any("[INFO]" in line and "drive fault reset" in line for line in err.splitlines()), err
    finally:
        ex.shutdown()
        ctrl.node.destroy_node()
        plant.destroy_node()


def test_command_read_from_cdr_equals_rclpys_deserialization():
    """The plant reads /jlo/command from the bytes (convert.command_from_cdr): same numbers and
    the same refusals as rclpy's message object through convert.command_from_msg."""
    import pytest
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import convert

    cases = []
    for frame in ("", "a", "/pd_star", "/ns/feedback_linearizing_x"):
        for names in ([], ["motor"], ["motor", "ankle"], ["m"]):
            for pos in ([], [1.5], [1.0, 2.0, 3.0]):
                for vel in ([], [-3.25], [math.nan], [1.0, 2.0]):
                    m = JointState()
                    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345_000_000
                    m.header.frame_id, m.name, m.position, m.velocity = frame, names, pos, vel
                    cases.append(m)
    for m in cases:
        raw = serialize_message(m)
        try:
            want = (*convert.command_from_msg(m), m.header.frame_id)
        except convert.ContractError:
            with pytest.raises(convert.ContractError):
                convert.command_from_cdr(raw)
            continue
        got = convert.command_from_cdr(raw)
        assert got[0] == want[0] and got[2] == want[2]
        assert got[1] == want[1] or (math.isnan(got[1]) and math.isnan(want[1]))
    with pytest.raises(convert.ContractError):
        convert.command_from_cdr(serialize_message(cases[0])[:10] + b"\x00" * 8)


def test_realtime_loop_leaves_the_scheduling_as_it_found_it(ros_context):
    """spin_realtime asks for SCHED_FIFO (where permitted); afterwards the process must be back
    on its previous policy, or every process it starts later inherits a real-time priority."""
    import os

    def policies() -> dict[int, tuple[int, int]]:  # every thread: the loop sets all of them (DDS's too)
        out = {}
        for tid in map(int, os.listdir("/proc/self/task")):
            try:
                out[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
            except OSError:  # a thread that ended meanwhile
                pass
        return out

    plant = PlantNode(context=ros_context, parameter_overrides=[Parameter("node.mode", value="realtime")])
    ctrl = RecordingController(ros_context, "rt_sched", hold_law(1.0))
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    before = policies()
    during: list[dict[int, tuple[int, int]]] = []
    plant.spin_realtime(ex, until=lambda: plant.plant.cycle >= 50 or (plant.plant.cycle == 10 and
                                                                      not during.append(policies())))
    after = policies()
    assert {t: p for t, p in after.items() if t in before} == {t: p for t, p in before.items() if t in after}
    if any(p[0] & ~getattr(os, "SCHED_RESET_ON_FORK", 0) == os.SCHED_FIFO for p in during[0].values()):
        # granted (root or an rtprio limit): then for every thread that existed, not the main one alone
        assert all(during[0][t][0] & ~getattr(os, "SCHED_RESET_ON_FORK", 0) == os.SCHED_FIFO
                   for t in before if t in during[0])
    ex.shutdown()
    plant.destroy_node()


def test_a_command_naming_no_joint_is_refused_as_one_naming_the_wrong_joint(ros_context):
    """One rule for malformed names: ``name: []`` with a velocity is refused exactly as
    ``name: [ankle]`` is (counted malformed; the drive never enables, the motor does not turn),
    while ``name: [motor]`` drives it."""
    from jlo_sim.node import qos_profile
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import convert

    q = qos_profile(topics.CYCLE_QOS)
    for names, drives in (([], False), (["ankle"], False), (["motor"], True)):
        # a refused command leaves the state pending: the plant re-sends it, every 10 ms here (50 ms
        # by default), and each re-sent state gets one more command counted
        plant = PlantNode(context=ros_context, parameter_overrides=[
            Parameter("node.lockstep_resend_timeout_s", value=0.01)])
        sender = Node("named_" + "_".join(names or ["none"]), context=ros_context)
        pub = sender.create_publisher(JointState, topics.COMMAND, q)
        motor_speed = [0.0]

        def answer(msg, pub=pub, names=names, motor_speed=motor_speed) -> None:
            st = convert.state_from_msg(msg)
            motor_speed[0] = max(motor_speed[0], abs(st.dtheta_m_rad_s))
            cmd = convert.command_to_msg(st.stamp_ns, 5.0, "/sender")
            cmd.name = names
            pub.publish(cmd)

        sender.create_subscription(JointState, topics.STATE, answer, q)
        ex = make_executor(ros_context, plant, sender, events=True)
        c = plant.drive.counters
        assert spin_until(ex, lambda c=c: c.malformed_commands + c.accepted_commands >= 50)
        if drives:
            assert c.malformed_commands == 0 and plant.drive.enabled and motor_speed[0] > 1.0
        else:
            assert c.accepted_commands == 0 and not plant.drive.enabled and motor_speed[0] == 0.0, \
                (names, motor_speed)
        ex.shutdown()
        sender.destroy_node()
        plant.destroy_node()
