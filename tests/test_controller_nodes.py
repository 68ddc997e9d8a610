"""Controller and reference nodes with the real plant node, in-process (fresh Context per test)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from controller_util import CycleRecorder, overrides, plant_node, running
from jlo_controller.controller_node import ControllerNode
from jlo_controller.core import FeedbackLinearizing, PDStar, make_reference, simulate
from jlo_controller.errors import TorqueReferenceError
from jlo_controller.reference_node import ReferenceNode
from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant
from rosutil import spin_until, start_process, stop_process

from jlo_msgs_py import topics

N = 1200


def _run_until_finished(ctx, nodes, plant, rec: CycleRecorder, n: int, timeout_s: float = 60.0) -> None:
    with running(ctx, *nodes) as run:
        ex = run.ex
        assert spin_until(ex, lambda: plant.finished, timeout_s), f"plant stopped at cycle {plant.plant.cycle}"
        assert spin_until(ex, lambda: rec.has_cycles(n), 20.0), "the recorder missed the last cycles"


def test_reference_plant_pd_star_lockstep_equals_offline(ros_context) -> None:
    ctx = ros_context
    plant = plant_node(ctx, {"node.max_cycles": N})
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides({"pulses.first_pulse_start_s": 0.2}))
    ctrl = ControllerNode("pd_star", context=ctx)
    rec = CycleRecorder(ctx)
    assert ctrl.autostart()
    _run_until_finished(ctx, [plant, ref, ctrl, rec.node], plant, rec, N)
    assert plant.drive.counters.faults == 0
    sources, commands = rec.single_commands(N)
    assert set(sources) == {"/pd_star"}
    offline = simulate(Plant(PlantParams()), PDStar(), make_reference("trapezoid_pulses", first_pulse_start_s=0.2), N)
    # Bit for bit: states, references and commands of the ROS run are the offline core's.
    assert np.array_equal(rec.state_array(N + 1), offline.outputs[:, :K.N_MEAS])
    assert np.array_equal(np.array([rec.references[k] for k in range(N)]), offline.references)
    assert np.array_equal(commands, offline.commands)
    assert offline.tau_s.max() > 5.0  # the pulses were really tracked, not a zero run


def test_gait_triggered_pulses_through_ros_equal_offline(ros_context) -> None:
    ctx = ros_context
    n = 1500
    plant = plant_node(ctx, {"node.max_cycles": n})
    spec = {"shape": "logistic_pulses", "pulses.trigger": "gait_phase", "pulses.trigger_phase": 0.3,
            "pulses.first_pulse_start_s": 0.0, "pulses.phase_source": "truth"}
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides(spec))
    ctrl = ControllerNode("feedback_linearizing", context=ctx)
    rec = CycleRecorder(ctx)
    assert ctrl.autostart() and ref.gait_triggered and ref.lead == 0
    _run_until_finished(ctx, [plant, ref, ctrl, rec.node], plant, rec, n)
    _, commands = rec.single_commands(n)
    reference = make_reference("logistic_pulses", trigger="gait_phase", trigger_phase=0.3, first_pulse_start_s=0.0,
                               phase_source="truth")
    offline = simulate(Plant(PlantParams()), FeedbackLinearizing(), reference, n)
    assert np.array_equal(np.array([rec.references[k] for k in range(n)]), offline.references)
    assert np.array_equal(commands, offline.commands)
    assert np.array_equal(rec.state_array(n + 1), offline.outputs[:, :K.N_MEAS])
    # One pulse per stride, starting at 30 % of the gait cycle (stride 1 s).
    tau = offline.references[:, 0]
    assert int(np.argmax(tau[:1000])) == 300 + 50  # the middle of the 0.1 s pulse
    assert int(np.argmax(tau[1000:])) + 1000 == 1300 + 50
    # Logistic edges: 10 % at the trigger, 90 % one rise time (20 ms) later.
    assert tau[300] == pytest.approx(1.0, abs=1e-3) and tau[320] == pytest.approx(9.0, abs=1e-3)
    assert tau[:250].max() < 1e-3


@pytest.mark.parametrize("source", ["truth", "estimate"])
def test_reference_warns_once_when_nobody_publishes_the_gait_phase(ros_context, source: str) -> None:
    """Gait-triggered pulses wait for a phase; with nobody publishing the one they ask for (no plant
    truth on hardware, no estimator started) the node says so once instead of staying silent."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosutil import spin_until
    from sensor_msgs.msg import JointState

    ctx = ros_context
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides(
        {"shape": "trapezoid_pulses", "pulses.trigger": "gait_phase", "pulses.phase_source": source}))
    src = Node("fake_state", context=ctx)
    pub = src.create_publisher(JointState, "jlo/state", 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(ref)
    ex.add_node(src)
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        k = 0

        def send() -> bool:
            nonlocal k
            msg = JointState()
            msg.header.stamp.nanosec = (k % 1000) * 1_000_000
            msg.header.stamp.sec = k // 1000
            msg.position = [0.0, 0.0]
            msg.velocity = [0.0, 0.0]
            msg.effort = [0.0, 0.0]
            pub.publish(msg)
            k += 1
            return ref._warned_no_gait

        assert spin_until(ex, send)
        assert ref.published == 0
    finally:
        ex.shutdown()
        src.destroy_node()
        ref.destroy_node()


def test_lifecycle_transitions_gate_the_commands(ros_context) -> None:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    ctx = ros_context
    plant = plant_node(ctx)
    ref = ReferenceNode(context=ctx)
    ctrl = ControllerNode("pd_star", context=ctx, parameter_overrides=overrides({"node.autostart": "inactive"}))
    rec = CycleRecorder(ctx)
    assert ctrl.autostart()
    cli_node = rec.node
    change = cli_node.create_client(ChangeState, "/pd_star/change_state")
    get = cli_node.create_client(GetState, "/pd_star/get_state")
    with running(ctx, plant, ref, ctrl, rec.node) as run:
        ex = run.ex

        def call(client, request):
            assert spin_until(ex, client.service_is_ready, 10.0)
            fut = client.call_async(request)
            assert spin_until(ex, fut.done, 10.0)
            return fut.result()

        # Inactive: the core runs in the background on every state, nothing is commanded.
        assert spin_until(ex, lambda: ctrl.shadow_updates >= 1, 10.0)
        assert call(get, GetState.Request()).current_state.label == "inactive"
        assert ctrl.commands_sent == 0 and plant.plant.cycle == 0
        # ros2 lifecycle set /pd_star activate
        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))).success
        assert spin_until(ex, lambda: plant.plant.cycle >= 300, 20.0)
        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DEACTIVATE))).success
        stopped_at, resends = plant.plant.cycle, plant.resends
        # Lock-step: nobody answers, the plant waits and re-sends its state (twice, to be sure).
        assert spin_until(ex, lambda: plant.resends >= resends + 2, 20.0)
        assert plant.plant.cycle == stopped_at
        assert ctrl.get_parameter("handover.drive_until_cycle").value == -1
        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVATE))).success
        assert spin_until(ex, lambda: plant.plant.cycle >= stopped_at + 100, 20.0)
        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DEACTIVATE))).success
        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CLEANUP))).success
        assert call(get, GetState.Request()).current_state.label == "unconfigured"
        assert ctrl.core is None
    n = stopped_at + 100
    sources, _ = rec.single_commands(n)  # one command per cycle across deactivate/activate
    assert plant.drive.counters.faults == 0


def test_a_controller_without_reference_commands_nothing_and_says_why(ros_context, capfd, monkeypatch) -> None:
    """``ros2 run jlo_sim plant`` + ``ros2 run jlo_controller pd_star`` without a reference node:
    the controller waits for /jlo/reference k (it never invents one) and logs what is missing."""
    from jlo_controller import controller_node

    monkeypatch.setattr(controller_node, "NO_REFERENCE_WARNING_S", 0.0)
    ctx = ros_context
    plant = plant_node(ctx, {"node.lockstep_resend_timeout_s": 0.01})
    ctrl = ControllerNode("pd_star", context=ctx)
    assert ctrl.autostart()
    with running(ctx, plant, ctrl) as run:
        assert spin_until(run.ex, lambda: ctrl.states_received >= 3, 20.0)
    assert ctrl.commands_sent == 0 and plant.plant.cycle == 0 and not plant.drive.enabled
    err = capfd.readouterr().err
    assert f"no {topics.REFERENCE} for it" in err and "ros2 run jlo_controller reference" in err, err


def test_window_parameters_refuse_a_cycle_already_commanded(ros_context) -> None:
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    ctx = ros_context
    plant = plant_node(ctx)
    ref = ReferenceNode(context=ctx)
    ctrl = ControllerNode("pd_star", context=ctx)
    assert ctrl.autostart()
    with running(ctx, plant, ref, ctrl) as run:
        ex = run.ex
        assert spin_until(ex, lambda: plant.plant.cycle >= 200, 20.0)
        last = ctrl.last_commanded_cycle
        res = ctrl.set_parameters([Parameter("handover.drive_until_cycle", value=last)])[0]
        assert not res.successful and f"already commanded cycle {last}" in res.reason
        stop = ctrl.last_commanded_cycle + 30
        assert ctrl.set_parameters([Parameter("handover.drive_until_cycle", value=stop)])[0].successful
        assert spin_until(ex, lambda: plant.plant.cycle >= stop, 20.0)
        resends = plant.resends  # the plant re-sends the unanswered state of cycle stop (twice, to be sure)
        assert spin_until(ex, lambda: plant.resends >= resends + 2, 20.0)
        assert plant.plant.cycle == stop and ctrl.last_commanded_cycle == stop - 1  # stopped exactly before
        # Revoking the end answers the state that was held back, and the loop runs on.
        assert ctrl.set_parameters([Parameter("handover.drive_until_cycle", value=-1)])[0].successful
        assert spin_until(ex, lambda: plant.plant.cycle >= stop + 50, 20.0)
        # A gain set while configured is validated at once and kept for the next configure.
        refused = ctrl.set_parameters([Parameter("kd", value=-1.0)])[0]
        assert not refused.successful and "kd" in refused.reason and "-1.0" in refused.reason  # rclpy's range check
        assert ctrl.set_parameters([Parameter("kd", value=0.5)])[0].successful
        assert ctrl.core.params.kd == 0.8
        for transition in (ctrl.trigger_deactivate, ctrl.trigger_cleanup, ctrl.trigger_configure):
            assert transition() == TransitionCallbackReturn.SUCCESS
        assert ctrl.core.params.kd == 0.5
    assert plant.drive.counters.faults == 0



def test_invalid_parameters_are_refused_by_name(ros_context, tmp_path) -> None:
    ctx = ros_context
    with pytest.raises(ParameterError, match="'kp_per_s' = -1.0"):
        ControllerNode("feedback_linearizing", context=ctx, parameter_overrides=overrides({"kp_per_s": -1.0}))
    with pytest.raises(ParameterError, match="unknown parameter 'kpp'"):
        ControllerNode("pd_star", context=ctx, parameter_overrides=overrides({"kpp": 1.0}))
    with pytest.raises(ParameterError, match="node.autostart"):
        ControllerNode("pd_star", context=ctx, parameter_overrides=overrides({"node.autostart": "maybe"}))
    with pytest.raises(TorqueReferenceError, match="cannot read"):
        ReferenceNode(context=ctx, parameter_overrides=overrides({"shape": "csv",
                                                                  "csv.path": str(tmp_path / "no.csv")}))


@pytest.mark.e2e
def test_executables_exit_2_with_one_line_on_user_errors(tmp_path) -> None:
    bad_reference = tmp_path / "reference.yaml"
    bad_reference.write_text("reference:\n  ros__parameters:\n    shape: saw\n")
    cases = ((["ros2", "run", "jlo_controller", "pd_star", "--ros-args", "-p", "kd:=-1.0"], "'kd'"),
             (["ros2", "run", "jlo_controller", "reference", "--ros-args", "-p", "shape:=saw"], "'shape'"),
             (["ros2", "run", "jlo_controller", "controller", "lqr"], "unknown controller 'lqr'"),
             (["ros2", "run", "jlo_controller", "phase_estimator", "--ros-args", "-p", "event_phase:=1.5"],
              "'event_phase'"),
             (["ros2", "run", "jlo_controller", "manager", "--ros-args", "-p", "initial_controller:=lqr"],
              "initial_controller"),
             (["ros2", "run", "jlo_controller", "pd_star", f"--with-reference={bad_reference}"], "'shape'"),
             (["ros2", "run", "jlo_controller", "pd_star", f"--with-reference={tmp_path / 'none.yaml'}"],
              "no such params file"))
    procs = [start_process(args) for args, _ in cases]  # in parallel: each start imports rclpy and numba
    for proc, (args, needle) in zip(procs, cases, strict=True):
        try:
            proc.wait(timeout=60)
        finally:
            out = stop_process(proc)
        assert proc.returncode == 2, (args, out)
        lines = [ln for ln in out.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in out, out


def test_reference_node_publishes_ahead_and_again_on_a_resent_state(ros_context) -> None:
    ctx = ros_context
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides({"node.lead_cycles": 3, "shape": "sine"}))
    from jlo_controller.ros_common import qos_profile
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import convert, topics

    pub_node = Node("fake_plant", context=ctx)
    pub = pub_node.create_publisher(JointState, topics.STATE, qos_profile(topics.CYCLE_QOS))
    rec = CycleRecorder(ctx)
    got: list[int] = []
    rec.node.create_subscription(JointState, topics.REFERENCE,
                                 lambda m: got.append(convert.ns_from_time(m.header.stamp) // 1_000_000),
                                 qos_profile(topics.CYCLE_QOS))
    with running(ctx, ref, pub_node, rec.node) as run:
        ex = run.ex
        assert spin_until(ex, lambda: pub.get_subscription_count() >= 2, 10.0)
        # cycle 1 is re-sent once; each state is answered (k .. k + lead, what is not yet sent) before the next
        for k, total in ((0, 4), (1, 5), (1, 9), (2, 10)):
            pub.publish(convert.state_to_msg(k * 1_000_000, np.zeros(6)))
            assert spin_until(ex, lambda total=total: len(got) >= total, 10.0), (k, got)
    assert got == [0, 1, 2, 3, 4, 1, 2, 3, 4, 5]
    ref_obj = make_reference("sine")
    assert rec.references[3] == ref_obj.at_stamp(3_000_000)
    assert math.isfinite(rec.references[5][1])


def test_a_destroyed_controller_leaves_no_dds_participant_behind() -> None:
    """ControllerNode.destroy_node also destroys its lifecycle state machine, so once its context is
    shut down the process holds none of that participant's shared-memory ports; rclpy's
    LifecycleNode alone leaves them (and the participant's threads) to a later garbage collection."""
    import gc
    import os

    import rclpy
    from rosutil import shm_ports

    gc.disable()  # what an uncollected state machine would keep alive must not depend on GC timing
    try:
        before = set(shm_ports(os.getpid()))
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx)
        ctrl = ControllerNode("pd_star", context=ctx)
        during = set(shm_ports(os.getpid())) - before
        ctrl.destroy_node()
        rclpy.shutdown(context=ctx)
        left = set(shm_ports(os.getpid())) & during
        assert during and not left, (during, left)
    finally:
        gc.enable()
