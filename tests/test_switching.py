"""Live controller switching: the manager, the switch CLI, a killed controller (real plant node)."""

from __future__ import annotations

import collections
import signal

import numpy as np
import pytest
from controller_util import CycleRecorder, overrides, plant_node, running
from jlo_controller.controller_node import ControllerNode
from jlo_controller.core import FeedbackLinearizing, PDStar, make_reference, simulate, simulate_switched
from jlo_controller.manager_node import ManagerNode
from jlo_controller.reference_node import ReferenceNode
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosutil import spin_until, start_process, stop_process

NO_WEARER = {"load.model": "none", "gait.mode": "locked"}
SINE = {"shape": "sine", "sine.amplitude_nm": 3.0, "sine.frequency_hz": 1.0, "offset_nm": 5.0}


def _sine():
    return make_reference("sine", amplitude_nm=3.0, frequency_hz=1.0, offset_nm=5.0)


def test_offline_switched_run_hands_over_at_the_cycle() -> None:
    pp = load_plant_params({"load": {"model": "none"}, "gait": {"mode": "locked"}})
    run = simulate_switched(Plant(pp), [PDStar(), FeedbackLinearizing()], _sine(), 1500, [(600, 1), (1100, 0)])
    assert list(np.flatnonzero(np.diff(run.active)) + 1) == [600, 1100]
    alone = simulate(Plant(pp), PDStar(), _sine(), 600)
    assert np.array_equal(run.commands[:600], alone.commands)
    fl = FeedbackLinearizing()
    for k in (600, 601, 900):  # FL's own law on the recorded states from its takeover on
        assert run.commands[k] == fl.update(k * 1e-3, 1e-3, run.outputs[k, :K.N_MEAS].copy(), run.references[k])


def _graph(ctx, n: int, plant_params: dict, reference: dict, manager: dict | None = None, rate_hz: float = 1000.0):
    plant = plant_node(ctx, {"node.max_cycles": n, "control_rate_hz": rate_hz, **plant_params})
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides({**reference, "node.control_rate_hz": rate_hz}))
    shell = {"node.autostart": "unconfigured", "node.control_rate_hz": rate_hz}
    a = ControllerNode("pd_star", context=ctx, parameter_overrides=overrides(shell))
    b = ControllerNode("feedback_linearizing", context=ctx, parameter_overrides=overrides(shell))
    man = ManagerNode(context=ctx, parameter_overrides=overrides({**(manager or {}), "control_rate_hz": rate_hz}))
    rec = CycleRecorder(ctx, period_ns=int(round(1e9 / rate_hz)))
    return plant, ref, a, b, man, rec


def test_switch_pd_star_to_fl_mid_run_is_gapless_bumpless_and_equals_offline(ros_context) -> None:
    ctx = ros_context
    n = 2400
    plant, ref, a, b, man, rec = _graph(ctx, n, NO_WEARER, SINE)
    with running(ctx, plant, ref, a, b, man, rec.node) as run:
        ex = run.ex
        assert spin_until(ex, lambda: man.ready, 20.0) and man.active == "pd_star"
        requests = (("feedback_linearizing", 700), ("pd_star", 1400), ("feedback_linearizing", 1800))
        for target, at in requests:
            assert spin_until(ex, lambda at=at: plant.plant.cycle >= at, 30.0)
            res = man.set_parameters([Parameter("active_controller", value=target)])[0]
            assert res.successful, res.reason
            # A second request while this one runs is refused (one switch at a time).
            busy = man.set_parameters([Parameter("active_controller", value="pd_star")])[0]
            assert not busy.successful and "in progress" in busy.reason
            assert spin_until(ex, lambda t=target: man.active == t and man._proc is None, 30.0)
        refused = man.set_parameters([Parameter("active_controller", value="lqr")])[0]
        assert not refused.successful and "unknown controller 'lqr'" in refused.reason
        assert spin_until(ex, lambda: plant.finished, 60.0)
        assert spin_until(ex, lambda: rec.has_cycles(n) and len(rec.events) == len(requests), 20.0)
        # The manager's /diagnostics status says who drives and what the others are doing.
        diag = man.diagnostics().status[0]
    values = {kv.key: kv.value for kv in diag.values}
    assert diag.name == "jlo_controller/manager" and diag.level == b"\x00", diag
    assert values["active_controller"] == "feedback_linearizing" and values["switches"] == "3"
    assert values["state.pd_star"] == "inactive" and values["state.feedback_linearizing"] == "active"
    assert values["failed_switches"] == "0"
    assert plant.drive.counters.faults == 0 and plant.drive.counters.missed_cycles == 0
    # Exactly one command per cycle throughout, from the controller the announced switches name.
    sources, commands = rec.single_commands(n)
    cycles = [int(e["cycle"]) for e in rec.events]
    assert [e["to"] for e in rec.events] == [t for t, _ in requests] and rec.event_levels == [0, 0, 0]
    assert all(int(e["cycle"]) > int(e["requested_at_cycle"]) for e in rec.events)  # announced in advance
    owner = np.zeros(n, dtype=int)
    for c, (target, _) in zip(cycles, requests, strict=True):
        owner[c:] = 0 if target == "pd_star" else 1
    assert sources == [("/pd_star", "/feedback_linearizing")[i] for i in owner]
    assert rec.active[-1] == "feedback_linearizing"
    # No torque spike above what the reference asks for, once past the start-up from 0 Nm (where
    # PD* as printed, Eq. 5.12's positive velocity feedback, overshoots the 5 Nm offset by itself).
    tau = rec.state_array(n + 1)[:, K.Y_TAU_S]
    assert tau[500:].max() < 8.0 + 0.1
    # The same switched run offline (same switch cycles, shadows on, reset on takeover): bit for bit.
    pp = load_plant_params({"load": {"model": "none"}, "gait": {"mode": "locked"}})
    offline = simulate_switched(Plant(pp), [PDStar(), FeedbackLinearizing()], _sine(), n,
                                [(c, owner[c]) for c in cycles])
    assert np.array_equal(commands, offline.commands)
    assert np.array_equal(rec.state_array(n + 1), offline.outputs[:, :K.N_MEAS])
    assert b.shadow_updates > 0 and a.shadow_updates > 0  # the inactive one ran in the background


def test_switch_in_realtime_mode_hands_over_at_the_announced_cycle(ros_context) -> None:
    ctx = ros_context
    n = 600
    # 250 Hz: the whole graph shares this process's one executor in real time (on a shared
    # machine); the handover logic is the same at any rate.
    plant, ref, a, b, man, rec = _graph(ctx, n, {**NO_WEARER, "node.mode": "realtime"}, SINE,
                                        {"switch_lead_cycles": 100}, rate_hz=250.0)
    with running(ctx, plant, ref, a, b, man, rec.node) as run:
        ex = run.ex
        assert spin_until(ex, lambda: man.ready, 20.0)
        requested = []

        def until() -> bool:
            if not requested and plant.plant.cycle >= 150:
                requested.append(man.set_parameters([Parameter("active_controller",
                                                               value="feedback_linearizing")])[0])
            return False

        plant.spin_realtime(ex, until=until)

        def fl_drove_after_the_switch() -> bool:  # what the assertions below look at has arrived
            if not rec.events:
                return False
            k = int(rec.events[0]["cycle"])
            return any(c >= k + 100 and cmds[0][0] == "/feedback_linearizing" for c, cmds in rec.commands.items())

        assert spin_until(ex, fl_drove_after_the_switch, 20.0), (rec.events, max(rec.commands, default=None))
    assert requested and requested[0].successful
    assert man.active == "feedback_linearizing" and len(rec.events) == 1
    k = int(rec.events[0]["cycle"])
    by_source = collections.defaultdict(set)
    for cycle, cmds in rec.commands.items():
        assert len({src for src, _ in cmds}) == 1, (cycle, cmds)  # never two controllers for one cycle
        by_source[cmds[0][0]].add(cycle)
    # PD* never commands a cycle from k on, FL none before k. (Exactly k - 1 and k unless the
    # machine is so loaded that a controller skipped the state: in real time the plant moves on.)
    assert max(by_source["/pd_star"]) < k <= min(by_source["/feedback_linearizing"])
    assert max(by_source["/feedback_linearizing"]) >= k + 100  # FL really drove after the switch
    assert plant.drive.fault_reason.value != "two_sources"


@pytest.mark.e2e
def test_switch_cli_with_a_manager_hosting_both_controllers(ros_context) -> None:
    """``ros2 run jlo_controller manager -p load:=[...]`` + ``ros2 run jlo_controller switch <name>``."""
    ctx = ros_context
    plant = plant_node(ctx, NO_WEARER)
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides(SINE))
    rec = CycleRecorder(ctx)
    manager = start_process(["ros2", "run", "jlo_controller", "manager", "--ros-args", "-p",
                             "load:=[pd_star, feedback_linearizing]"])
    procs = [manager]
    with running(ctx, plant, ref, rec.node) as run:
        ex = run.ex
        try:
            assert spin_until(ex, lambda: plant.plant.cycle >= 300, 60.0), "the manager's pd_star never drove"
            bad = start_process(["ros2", "run", "jlo_controller", "switch", "lqr"])
            good = start_process(["ros2", "run", "jlo_controller", "switch", "feedback_linearizing"])
            procs += [bad, good]
            assert spin_until(ex, lambda: bad.poll() is not None and good.poll() is not None, 60.0)

            def handover_recorded() -> bool:  # the switch event and the commands on both sides of it
                k = int(rec.events[-1]["cycle"]) if rec.events else -1
                return k > 0 and bool(rec.commands.get(k - 1)) and bool(rec.commands.get(k))

            assert spin_until(ex, handover_recorded, 20.0), rec.events
        finally:
            outs = [stop_process(p) for p in procs]
    assert bad.returncode == 2 and "unknown controller 'lqr'" in outs[1] and len(outs[1].strip().splitlines()) == 1
    assert good.returncode == 0, outs[2]
    k = int(rec.events[-1]["cycle"])
    assert f"first command for cycle {k}" in outs[2]
    assert rec.commands[k - 1][0][0] == "/pd_star" and rec.commands[k][0][0] == "/feedback_linearizing"
    assert plant.drive.counters.faults == 0


def test_switch_cli_usage_is_printed_once_on_bad_arguments_and_on_help(capsys) -> None:
    """argparse writes its own ``usage:``: the switch's usage line must not say it twice."""
    from jlo_controller import switch_cli

    assert switch_cli.main(["switch"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: ros2 run jlo_controller switch <controller>"), err
    assert "usage: usage:" not in err and "required: controller" in err
    assert switch_cli.main(["switch", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ros2 run jlo_controller switch <controller>") and "usage: usage:" not in out, out


@pytest.mark.e2e
def test_killed_controller_trips_the_watchdog_and_another_takes_over(ros_context) -> None:
    from std_srvs.srv import Trigger

    from jlo_msgs_py import topics

    ctx = ros_context
    plant = plant_node(ctx, {"node.lockstep_watchdog_timeout_s": 0.5})
    ref = ReferenceNode(context=ctx)
    rec = CycleRecorder(ctx)
    reset = rec.node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)
    proc = start_process(["ros2", "run", "jlo_controller", "pd_star"])
    with running(ctx, plant, ref, rec.node) as run:
        ex = run.ex
        try:
            assert spin_until(ex, lambda: plant.plant.cycle >= 300, 60.0), "pd_star (subprocess) never drove"
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
            killed_at = plant.plant.cycle
            assert spin_until(ex, lambda: plant.drive.faulted, 20.0)
            assert plant.drive.fault_reason.value == "watchdog"
            assert spin_until(ex, lambda: ("fault", "watchdog") in rec.drive, 5.0)  # published on /jlo/drive/status
            # The drive stopped the motor; the plant free-runs in wall time.
            assert spin_until(ex, lambda: plant.plant.cycle > killed_at + 50, 10.0)
            assert plant.plant.y[K.Y_U_APPLIED] == 0.0
            # Another controller, then a drive reset: operation resumes in lock-step.
            fl = ControllerNode("feedback_linearizing", context=ctx)
            assert fl.autostart()
            run.add(fl)
            assert spin_until(ex, reset.service_is_ready, 10.0)
            fut = reset.call_async(Trigger.Request())
            assert spin_until(ex, fut.done, 10.0) and fut.result().success
            resumed_at = plant.plant.cycle
            assert spin_until(ex, lambda: plant.plant.cycle >= resumed_at + 300 and plant.drive.enabled, 30.0)
        finally:
            stop_process(proc)
    late = [c for c in range(resumed_at + 1, resumed_at + 300) if rec.commands.get(c)]
    assert late and all(rec.commands[c][0][0] == "/feedback_linearizing" for c in late)


def test_a_manager_call_waits_for_a_service_that_is_not_matched_yet(ros_context) -> None:
    """The manager's service calls wait for a service that is not matched at this moment (a node
    that has just started; the graph still holding an ended one) instead of failing at once
    (``service_is_ready()`` is False for a moment under load even though the server runs)."""
    from lifecycle_msgs.msg import State
    from lifecycle_msgs.srv import GetState

    ctx = ros_context
    man = ManagerNode(context=ctx, parameter_overrides=overrides({"service_timeout_s": 60.0}))
    client = man.create_client(GetState, "/jlo_later/get_state")
    with running(ctx, man) as run:
        fut = man._call(client, GetState.Request())
        spin_until(run.ex, fut.done, 0.3)  # the server is not there yet: the call waits
        assert not fut.done()
        server = Node("jlo_later", context=ctx)

        def answer(_req, res):
            res.current_state.label = "later"
            res.current_state.id = State.PRIMARY_STATE_INACTIVE
            return res

        server.create_service(GetState, "/jlo_later/get_state", answer)
        run.add(server)
        assert spin_until(run.ex, fut.done, 30.0)
        assert fut.result().current_state.label == "later"


def test_a_manager_call_to_a_service_that_never_comes_fails_naming_it(ros_context) -> None:
    from jlo_controller.errors import SwitchError
    from lifecycle_msgs.srv import GetState

    ctx = ros_context
    man = ManagerNode(context=ctx, parameter_overrides=overrides({"service_timeout_s": 0.5}))
    client = man.create_client(GetState, "/jlo_never/get_state")
    with running(ctx, man) as run:
        fut = man._call(client, GetState.Request())
        assert spin_until(run.ex, fut.done, 30.0)
        with pytest.raises(SwitchError, match=r"service /jlo_never/get_state is not available \(waited 0.5 s\)"):
            fut.result()


def test_a_switch_waits_for_the_first_state_of_a_plant_the_manager_has_not_heard_yet(ros_context) -> None:
    """A plant publishes /jlo/state, a controller drives, but no state has reached the manager yet
    (its subscription still matching: a fresh-clone CI run under load hit this). The handover
    needs a cycle number: the manager waits for the first state instead of letting the new
    controller drive from cycle 0 at once (which handed over at no cycle at all)."""
    from jlo_controller.ros_common import qos_profile
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import convert, topics

    ctx = ros_context
    shell = {"node.autostart": "unconfigured"}
    a = ControllerNode("pd_star", context=ctx, parameter_overrides=overrides(shell))
    b = ControllerNode("feedback_linearizing", context=ctx, parameter_overrides=overrides(shell))
    man = ManagerNode(context=ctx, parameter_overrides=overrides({"switch_lead_cycles": 50}))
    silent_plant = Node("plant", context=ctx)
    pub = silent_plant.create_publisher(JointState, topics.STATE, qos_profile(topics.PLANT_CYCLE_QOS))
    with running(ctx, a, b, man, silent_plant) as run:
        ex = run.ex
        assert spin_until(ex, lambda: man.ready, 20.0) and man.active == "pd_star"
        assert spin_until(ex, lambda: man.count_publishers(topics.STATE) > 0, 10.0)
        res = man.set_parameters([Parameter("active_controller", value="feedback_linearizing")])[0]
        assert res.successful, res.reason
        assert spin_until(ex, lambda: man.states.get("feedback_linearizing") == "inactive", 20.0)  # B configured
        spin_until(ex, lambda: b.active, 1.0)  # what the manager does next while no state comes
        assert not b.active and a.active and man._proc is not None and man.last_cycle == -1
        pub.publish(convert.state_to_msg(100 * 1_000_000, np.zeros(K.N_MEAS)))
        # the handover is announced at the first state seen + the lead, not at cycle 0
        assert spin_until(ex, lambda: b._window_from == 150, 10.0), b._window_from
        assert a._window_until == 150
