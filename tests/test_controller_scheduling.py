"""A controller executable's real-time scheduling follows the plant (jlo_controller.scheduling):
``node.realtime_priority`` -1 asks the node that publishes /jlo/state for its mode and priority
(a real PlantNode's parameter service); a realtime plant gives the controller's process its
priority (every thread SCHED_FIFO where the OS permits), a lock-step plant none; restore() puts
the process back as it was."""

from __future__ import annotations

import os

from jlo_controller.scheduling import AS_PLANT, follow_plant
from jlo_sim.node import PlantNode
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosutil import make_executor, spin_until

RESET = getattr(os, "SCHED_RESET_ON_FORK", 0)


def _main_policy() -> tuple[int, int]:
    return os.sched_getscheduler(0) & ~RESET, os.sched_getparam(0).sched_priority


def test_the_controller_takes_the_realtime_plants_priority_and_none_from_a_lockstep_plant(ros_context):
    before = _main_policy()
    for mode, priority, expected in (("lockstep", 50, 0), ("realtime", 7, 7)):
        plant = PlantNode(context=ros_context, parameter_overrides=[
            Parameter("node.mode", value=mode), Parameter("node.realtime_priority", value=priority)])
        ctrl = Node("sched_ctrl", context=ros_context)
        ex = make_executor(ros_context, plant, ctrl, events=True)
        sched = follow_plant(ctrl, AS_PLANT)
        assert spin_until(ex, lambda s=sched: s.decided, 60.0), mode
        assert sched.applied == expected, mode
        if expected and _main_policy()[0] == os.SCHED_FIFO:  # granted (root or an rtprio limit)
            assert _main_policy() == (os.SCHED_FIFO, expected)
        elif not expected:
            assert _main_policy() == before
        sched.restore()
        assert _main_policy() == before
        ex.shutdown()
        ctrl.destroy_node()
        plant.destroy_node()


def test_a_thread_started_after_the_realtime_set_up_gets_its_policy_from_adopt_new_threads():
    # SCHED_RESET_ON_FORK resets threads too: the EventsExecutor's timer thread, started after the
    # set-up, ran under the normal scheduler and shared the executor's queue lock with the rest
    import threading

    from jlo_msgs_py.realtime import adopt_new_threads, make_realtime

    notes, restore = make_realtime(3, lock_memory=False)
    try:
        if _main_policy()[0] != os.SCHED_FIFO:  # not granted here (no CAP_SYS_NICE): nothing to adopt
            assert any("not permitted" in n for n in notes) and adopt_new_threads() == 0
            return
        go = threading.Event()
        late = threading.Thread(target=go.wait, daemon=True)
        late.start()
        try:
            assert os.sched_getscheduler(late.native_id) & ~RESET == os.SCHED_OTHER
            assert adopt_new_threads() >= 1
            assert os.sched_getscheduler(late.native_id) & ~RESET == os.SCHED_FIFO
            assert os.sched_getparam(late.native_id).sched_priority == 3
            assert adopt_new_threads() == 0  # once
        finally:
            go.set()
            late.join()
    finally:
        restore()
    assert adopt_new_threads() == 0  # restored: no policy to give


def test_the_phase_estimator_has_the_controllers_realtime_option(ros_context):
    import pytest
    from jlo_controller.phase_estimator_node import PhaseEstimatorNode
    from jlo_msgs_py.config import ParameterError

    node = PhaseEstimatorNode(context=ros_context, parameter_overrides=[Parameter("node.realtime_priority", value=0)])
    assert node.shell.realtime_priority == 0 and node.get_parameter("node.realtime_priority").value == 0
    node.destroy_node()
    default = PhaseEstimatorNode(context=ros_context)
    assert default.shell.realtime_priority == AS_PLANT
    default.destroy_node()
    with pytest.raises(ParameterError, match="realtime_priority"):
        PhaseEstimatorNode(context=ros_context, parameter_overrides=[Parameter("node.realtime_priority", value=100)])


def test_a_following_controller_holds_its_states_until_its_scheduling_is_decided(ros_context):
    # The real-time set-up (a realtime plant's: seconds of memory locking at load) is over before
    # the node answers: until the scheduling is decided, a state is held, not answered; then the
    # newest held state is answered as any state (a lock-step plant waits for that answer).
    from jlo_controller.controller_node import ControllerNode
    from jlo_controller.reference_node import ReferenceNode
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    ctrl = ControllerNode("pd_star", context=ros_context)
    ref = ReferenceNode(context=ros_context)
    assert ctrl.autostart()
    sched = follow_plant(ctrl, AS_PLANT)
    follow_plant(ref, AS_PLANT)
    state0 = JointState(name=["motor", "ankle"], position=[0.0, 0.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])
    ctrl._on_state(serialize_message(state0))  # before any plant: nothing decided, the state is held
    assert sched.held_states == 1 and ctrl.states_received == 0 and not sched.decided
    plant = PlantNode(context=ros_context, parameter_overrides=[Parameter("node.max_cycles", value=50)])
    ex = make_executor(ros_context, plant, ref, ctrl, events=True)
    try:
        assert spin_until(ex, lambda: plant.finished, 60.0)
        assert sched.decided and sched.applied == 0  # lock-step: no real-time set-up
        assert ctrl.states_received >= 50 and ctrl.commands_sent >= 50
    finally:
        ex.shutdown()
        for n in (ctrl, ref, plant):
            n.destroy_node()


def test_the_plant_is_asked_only_once_its_node_is_known():
    """A publisher of /jlo/state is seen before its node's graph information arrives (the
    middleware names it _NODE_NAME_UNKNOWN_ meanwhile): no service for that name, the known one
    once it comes; a namespace is kept."""
    from jlo_controller.scheduling import parameter_service
    from rclpy.topic_endpoint_info import TopicEndpointInfo

    unknown = TopicEndpointInfo(node_name="_NODE_NAME_UNKNOWN_", node_namespace="_NODE_NAMESPACE_UNKNOWN_")
    assert parameter_service([]) is None and parameter_service([unknown]) is None
    assert parameter_service([unknown, TopicEndpointInfo(node_name="ads_bridge", node_namespace="/")]) \
        == "/ads_bridge/get_parameters"
    assert parameter_service([TopicEndpointInfo(node_name="plant", node_namespace="/jlo_a")]) \
        == "/jlo_a/plant/get_parameters"


def test_a_plant_that_never_answers_is_asked_again_through_new_clients_then_given_up(ros_context, monkeypatch):
    """A state publisher whose get_parameters service is there but never answers (a node that does
    not spin; one gone, until its lease runs out): the follower asks again through a new client
    every ASK_AGAIN_S and, ASKED_UNANSWERED_S after its first held state, answers its held state on
    the normal scheduler instead of holding the loop for good."""
    import jlo_controller.scheduling as scheduling
    from sensor_msgs.msg import JointState

    monkeypatch.setattr(scheduling, "ASK_AGAIN_S", 0.2)
    monkeypatch.setattr(scheduling, "ASKED_UNANSWERED_S", 1.5)
    silent = Node("plant", namespace="/jlo_silent", context=ros_context)  # never spun: never answers
    silent.create_publisher(JointState, "jlo/state", 10)
    follower = Node("follower", namespace="/jlo_silent", context=ros_context)
    sched = follow_plant(follower, AS_PLANT)
    answered: list[str] = []
    assert sched.hold(answered.append, "state 0") and not sched.decided
    ex = make_executor(ros_context, follower, events=True)
    try:
        assert spin_until(ex, lambda: sched.decided, 30.0)
        assert answered == ["state 0"] and sched.applied == 0 and sched.unanswered_asks >= 2
    finally:
        ex.shutdown()
        sched.restore()
        follower.destroy_node()
        silent.destroy_node()
