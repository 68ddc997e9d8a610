"""In-process integration tests of the plant node (jlo_sim.node.PlantNode).

Each test: a fresh Context (``ros_context``), the plant node and test controllers in one
executor, spun until a condition holds (the timeouts only bound a hung test). The reference for
every trajectory is the offline core, ``Plant.step``, with the same commands: the ROS path must
reproduce it bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_device.drive import DriveState, FaultReason
from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError
from jlo_sim.core.plant import Plant
from jlo_sim.node import PlantNode, load_config
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosutil import RecordingController, make_executor, spin_until
from std_msgs.msg import Float64MultiArray

from jlo_msgs_py import topics

PERIOD_NS = 1_000_000


def pulse_law(stamp_ns: int, m: np.ndarray) -> float:
    """PD*-like law (Eq. 5.12 without the D term): 100 rad/s/Nm times the torque error of a pulse
    train (3 Nm for 0.1 s every 0.2 s), so the motor accelerates, hits limits and reverses."""
    t = stamp_ns * 1e-9
    tau_des = 3.0 if (t % 0.2) < 0.1 else 0.0
    return 100.0 * (tau_des - m[5])


def offline(params: PlantParams, commands: list[float]) -> np.ndarray:
    """Measurements of cycles 0..len(commands) of the offline core under the given commands."""
    plant = Plant(params)
    out = [plant.reset().measurement.copy()]
    for u in commands:
        out.append(plant.step(u).measurement.copy())
    return np.array(out)


def offline_closed_loop(params: PlantParams, law, n: int, zero_from: int | None = None) -> np.ndarray:
    plant = Plant(params)
    meas = [plant.reset().measurement.copy()]
    for k in range(n):
        u = law(plant.stamp_ns, meas[-1])
        if zero_from is not None and k >= zero_from:
            u = 0.0
        meas.append(plant.step(u).measurement.copy())
    return np.array(meas)


def overrides(**kw) -> list[Parameter]:
    return [Parameter(k.replace("__", "."), value=v) for k, v in kw.items()]


class InternalsLog:
    """Records /jlo/plant/internals: cycle -> the velocity command the drive applied over the
    previous cycle (to replay a whole run offline, faults and free-running included)."""

    def __init__(self, node) -> None:
        self.applied: dict[int, float] = {}
        q = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(Float64MultiArray, topics.PLANT_INTERNALS, self._on, q)

    def _on(self, msg) -> None:
        self.applied[int(msg.data[0])] = msg.data[1]

    def commands(self, n: int) -> list[float]:
        return [self.applied[k + 1] for k in range(n)]


@pytest.fixture
def plant_params() -> PlantParams:
    return PlantParams()


def test_lockstep_trajectory_equals_offline_core(ros_context, plant_params):
    n = 300
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(node__max_cycles=n))
    ctrl = RecordingController(ros_context, "ctrl", pulse_law)
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    assert spin_until(ex, lambda: n in ctrl.states)
    ros = ctrl.trajectory(0, n)
    ref = offline_closed_loop(plant_params, pulse_law, n)
    assert np.array_equal(ros, ref)  # bit-identical
    assert plant.plant.cycle == n and plant.finished
    assert plant.drive.state is DriveState.ENABLED  # auto_enable on the first command
    c = plant.drive.counters
    assert c.accepted_commands == n and c.late_commands == 0 and c.future_commands == 0
    assert sum(plant.limit_hits.values()) > 0  # the pulses drive the motor into its limits
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_late_joining_controller_starts_from_cycle_zero(ros_context, plant_params):
    n = 100
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(
        node__max_cycles=n, node__lockstep_resend_timeout_s=0.01))
    ex = make_executor(ros_context, plant, events=True)
    # Nobody listens: the plant re-sends state 0 and never steps or faults.
    assert spin_until(ex, lambda: plant.resends >= 3)
    assert plant.plant.cycle == 0 and plant.drive.state is DriveState.DISABLED
    ctrl = RecordingController(ros_context, "late", pulse_law)
    ex.add_node(ctrl.node)
    assert spin_until(ex, lambda: n in ctrl.states)
    assert np.array_equal(ctrl.trajectory(0, n), offline_closed_loop(plant_params, pulse_law, n))
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_lost_states_are_resent_and_duplicates_ignored(ros_context, plant_params):
    n = 150
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(
        node__max_cycles=n, node__lockstep_resend_timeout_s=0.01))
    # The first delivery of three states is "lost"; every answer is sent twice.
    ctrl = RecordingController(ros_context, "lossy", pulse_law, drop_first=(0, 40, 41, 120), answer_twice=True)
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    assert spin_until(ex, lambda: n in ctrl.states)
    assert spin_until(ex, lambda: plant.drive.counters.duplicate_commands >= n)
    assert np.array_equal(ctrl.trajectory(0, n), offline_closed_loop(plant_params, pulse_law, n))
    assert plant.resends >= 4
    assert plant.drive.state is DriveState.ENABLED  # duplicates from one source are no fault
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_watchdog_trips_motor_stops_and_another_controller_takes_over(ros_context, plant_params):
    from std_srvs.srv import Trigger

    silent_from = 80
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(
        node__lockstep_watchdog_timeout_s=0.2, node__lockstep_resend_timeout_s=0.02))
    a = RecordingController(ros_context, "ctrl_a", pulse_law, answers=lambda k: k < silent_from)
    log_node = RecordingController(ros_context, "observer", pulse_law, answers=lambda k: False)
    log = InternalsLog(log_node.node)
    ex = make_executor(ros_context, plant, a.node, log_node.node, events=True)
    assert spin_until(ex, lambda: plant.free_running and plant.plant.cycle >= silent_from + 60)
    d = plant.drive
    assert d.state is DriveState.FAULT and d.fault_reason is FaultReason.WATCHDOG
    assert d.fault_cycle == silent_from
    status = plant.drive_status()
    assert status.level == status.ERROR and "watchdog" in status.message
    # Free-running: the plant keeps stepping with the motor velocity command at 0.
    fault_cycles = range(silent_from + 1, plant.plant.cycle + 1)
    assert spin_until(ex, lambda: all(k in log.applied for k in fault_cycles))
    assert all(log.applied[k] == 0.0 for k in fault_cycles)
    assert abs(plant.plant.y[2]) < 1e-3  # motor velocity has settled to rest

    # Controller B comes up; its commands are ignored while the drive is in fault ...
    b = RecordingController(ros_context, "ctrl_b", pulse_law)
    ex.add_node(b.node)
    assert spin_until(ex, lambda: d.counters.commands_while_fault >= 5)
    assert d.faulted and plant.free_running
    # ... until reset_fault: lock-step resumes, driven by B, and the drive re-enables (auto_enable).
    client = b.node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)
    assert spin_until(ex, lambda: client.service_is_ready())
    future = client.call_async(Trigger.Request())
    assert spin_until(ex, future.done)
    assert future.result().success
    resumed_at = plant.plant.cycle
    assert spin_until(ex, lambda: plant.plant.cycle >= resumed_at + 100)
    assert d.state is DriveState.ENABLED and not plant.free_running
    assert all(b.sent[k] == log.applied[k + 1] for k in range(resumed_at, resumed_at + 100)
               if k + 1 in log.applied)
    # The whole run, watchdog and free-running included, is the offline core under the applied commands.
    n = resumed_at + 100
    assert spin_until(ex, lambda: all(k in log.applied for k in range(1, n + 1)))
    ref = offline(plant_params, log.commands(n))
    assert np.array_equal(a.trajectory(0, silent_from), ref[: silent_from + 1])
    assert np.array_equal(b.trajectory(resumed_at, n - 1), ref[resumed_at:n])
    ex.shutdown()
    for c in (a, b, log_node):
        c.destroy()
    plant.destroy_node()


def test_nan_command_faults_and_motor_is_stopped(ros_context, plant_params):
    n, bad = 120, 30

    def law(stamp_ns, m):
        return math.nan if stamp_ns == bad * PERIOD_NS else pulse_law(stamp_ns, m)

    plant = PlantNode(context=ros_context, parameter_overrides=overrides(node__max_cycles=n))
    ctrl = RecordingController(ros_context, "nan", law)
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    assert spin_until(ex, lambda: n in ctrl.states)
    d = plant.drive
    assert d.faulted and d.fault_reason is FaultReason.NON_FINITE_COMMAND and d.fault_cycle == bad
    assert "nan" in d.fault_detail
    # Lock-step went on (the controller kept answering) with the motor command at 0 from cycle 30.
    assert np.array_equal(ctrl.trajectory(0, n), offline_closed_loop(plant_params, pulse_law, n, zero_from=bad))
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_two_sources_fault(ros_context, plant_params):
    n = 60
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(node__max_cycles=n))
    a = RecordingController(ros_context, "ctrl_a", pulse_law)
    b = RecordingController(ros_context, "ctrl_b", lambda s, m: 0.5 * pulse_law(s, m))
    ex = make_executor(ros_context, plant, a.node, b.node, events=True)
    assert spin_until(ex, lambda: plant.finished and n in a.states and n in b.states)
    d = plant.drive
    assert d.faulted and d.fault_reason is FaultReason.TWO_SOURCES
    assert "ctrl_a" in d.fault_detail and "ctrl_b" in d.fault_detail
    assert plant.plant.y[6] == 0.0  # applied velocity command of the last cycle
    ex.shutdown()
    for c in (a, b):
        c.destroy()
    plant.destroy_node()


@pytest.mark.parametrize("name, value, match", [
    ("motor.acceleration_limit_rad_s2", -1.0, "motor.acceleration_limit_rad_s2"),
    ("node.mode", "fast", "node.mode"),
    ("drive.watchdog_cycles", 0, "drive.watchdog_cycles"),
    ("node.lockstep_resend_timeout_s", 5.0, "node.lockstep_watchdog_timeout_s"),
    ("motor.not_a_parameter", 1.0, "motor.not_a_parameter"),
    ("gait.mode", "csv", "gait.csv_path"),
])
def test_invalid_parameter_stops_start_up(ros_context, name, value, match):
    with pytest.raises(ParameterError, match=match.replace(".", r"\.")):
        PlantNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_params_file_and_overrides_become_ros_parameters(ros_context, tmp_path):
    f = tmp_path / "plant.yaml"
    f.write_text("plant:\n  ros__parameters:\n    motor:\n      velocity_limit_rad_s: 300.0\n"
                 "      acceleration_limit_rad_s2: 20000\n    gait:\n      mode: locked\n"
                 "    drive:\n      watchdog_cycles: 7\n")
    plant = PlantNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(f),
                                                     "-p", "motor.velocity_limit_rad_s:=250.0"])
    assert plant.plant_params.motor.velocity_limit_rad_s == 250.0  # -p wins over the file
    assert plant.plant_params.motor.acceleration_limit_rad_s2 == 20000.0
    assert plant.get_parameter("motor.acceleration_limit_rad_s2").value == 20000.0
    assert plant.get_parameter("gait.mode").value == "locked"
    assert plant.get_parameter("drive.watchdog_cycles").value == 7
    assert plant.get_parameter("spring.polynomial_k").value == list(PlantParams().spring.polynomial_k)
    assert plant.drive.params.watchdog_cycles == 7
    # node.*/drive.* can be changed at run time (validated); the plant's physics cannot.
    ok = plant.set_parameters([Parameter("drive.watchdog_cycles", value=50)])[0]
    assert ok.successful and plant.drive.params.watchdog_cycles == 50
    bad = plant.set_parameters([Parameter("drive.watchdog_cycles", value=0)])[0]
    assert not bad.successful and "drive.watchdog_cycles" in bad.reason
    assert plant.drive.params.watchdog_cycles == 50
    fixed = plant.set_parameters([Parameter("motor.velocity_limit_rad_s", value=100.0)])[0]
    assert not fixed.successful and plant.plant_params.motor.velocity_limit_rad_s == 250.0
    plant.destroy_node()


def test_default_params_file_holds_core_and_node_groups():
    from jlo_sim.core.plant import DEFAULT_PARAMS_FILE

    plant_params, shell = load_config(DEFAULT_PARAMS_FILE)
    assert plant_params == PlantParams()
    assert shell.node.mode == "lockstep" and shell.drive.auto_enable


def test_enable_and_reset_services(ros_context):
    from std_srvs.srv import SetBool, Trigger

    plant = PlantNode(context=ros_context, parameter_overrides=overrides(drive__auto_enable=False))
    ctrl = RecordingController(ros_context, "ctrl", lambda s, m: 10.0)
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    enable = ctrl.node.create_client(SetBool, topics.SRV_DRIVE_ENABLE)
    reset = ctrl.node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)

    def call(client, request):
        assert spin_until(ex, client.service_is_ready)
        fut = client.call_async(request)
        assert spin_until(ex, fut.done)
        return fut.result()

    # Disabled (no auto_enable): lock-step runs, the motor does not move.
    assert spin_until(ex, lambda: plant.plant.cycle >= 20)
    assert plant.drive.state is DriveState.DISABLED and plant.plant.y[6] == 0.0
    assert call(enable, SetBool.Request(data=True)).success
    k = plant.plant.cycle
    assert spin_until(ex, lambda: plant.plant.cycle >= k + 5)
    assert plant.drive.enabled and plant.plant.y[6] == 10.0
    assert call(enable, SetBool.Request(data=False)).success
    k = plant.plant.cycle
    assert spin_until(ex, lambda: plant.plant.cycle >= k + 5)
    assert plant.drive.state is DriveState.DISABLED and plant.plant.y[6] == 0.0
    r = call(reset, Trigger.Request())
    assert r.success and "no fault" in r.message
    plant.drive.trip(FaultReason.WATCHDOG, "test")
    refused = call(enable, SetBool.Request(data=True))
    assert not refused.success and "reset_fault" in refused.message
    assert call(reset, Trigger.Request()).success
    assert plant.drive.state is DriveState.DISABLED  # comes back disabled (auto_enable is off)
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_diagnostics_and_drive_status_are_published(ros_context):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from jlo_sim.node import qos_profile

    plant = PlantNode(context=ros_context, parameter_overrides=overrides(node__diagnostics_period_s=0.05))
    ctrl = RecordingController(ros_context, "ctrl", pulse_law)
    got: list = []
    status: list = []
    ctrl.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, got.append, qos_profile(topics.CYCLE_QOS))
    ctrl.node.create_subscription(DiagnosticStatus, topics.DRIVE_STATUS, status.append,
                                  qos_profile(topics.LATCHED_QOS))
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    assert spin_until(ex, lambda: plant.plant.cycle > 300 and len(got) >= 2 and status)
    values = {kv.key: kv.value for kv in got[-1].status[0].values}
    for key in ("real_time_factor", "drive_state", "fault_reason", "commands.missed_cycles",
                "commands.late_commands", "commands.duplicate_commands", "limit_hits.acceleration",
                "limit_hits.velocity", "limit_hits.position", "limit_hits.torque", "jitter_p99_us"):
        assert key in values
    assert values["drive_state"] == "enabled" and int(values["cycle"]) > 0
    assert status[-1].values[0].value == "enabled"
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_lockstep_cycles_publish_the_diagnostics_when_due_without_the_timer(ros_context):
    """At full lock-step speed the diagnostics timer alone fell seconds behind; the cycles
    publish them once a period has passed since the last ones. Here the timer is cancelled: the
    cycles alone publish them, each at least one period after the one before."""
    import time

    from diagnostic_msgs.msg import DiagnosticArray
    from jlo_sim.node import qos_profile

    period_s = 0.1
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(node__diagnostics_period_s=period_s))
    plant._diag_timer.cancel()
    calls: list[int] = []
    publish = plant.publish_diagnostics

    def counted() -> None:
        calls.append(time.monotonic_ns())
        publish()

    plant.publish_diagnostics = counted  # type: ignore[method-assign]
    ctrl = RecordingController(ros_context, "ctrl", pulse_law)
    got: list = []
    ctrl.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, got.append, qos_profile(topics.CYCLE_QOS))
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    try:
        assert spin_until(ex, lambda: len(got) >= 5, timeout_s=60.0), (plant.plant.cycle, len(calls))
    finally:
        ex.shutdown()
        ctrl.destroy()
        plant.destroy_node()
    gaps = np.diff(calls)
    assert len(calls) >= 5 and gaps.min() >= period_s * 1e9, gaps
    cycles = [int({kv.key: kv.value for kv in m.status[0].values}["cycle"]) for m in got]
    assert cycles == sorted(cycles) and cycles[0] > 0


def test_realtime_takes_commands_in_during_the_busy_part_and_publishes_diagnostics_in_slices(ros_context):
    """The busy part before each deadline still takes the cycle's command in (a non-blocking turn
    of the executor): with the whole period busy (busy wait >= period) commands are accepted all
    the same (none would be otherwise). The loop publishes /diagnostics a slice per cycle, with
    the per-period maxima."""
    from diagnostic_msgs.msg import DiagnosticArray
    from jlo_sim.node import qos_profile

    plant = PlantNode(context=ros_context, parameter_overrides=overrides(
        node__mode="realtime", node__realtime_busy_wait_s=0.002, node__diagnostics_period_s=0.05,
        node__realtime_priority=0, drive__watchdog_cycles=1_000_000))
    ctrl = RecordingController(ros_context, "rt", lambda s, m: 1.0)
    got: list = []
    ctrl.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, got.append, qos_profile(topics.CYCLE_QOS))
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    c = plant.drive.counters
    running_before = [t for t in plant.timers if not t.is_canceled()]
    live_in_loop: list[int] = []

    def until() -> bool:
        live_in_loop.append(sum(not t.is_canceled() for t in plant.timers))
        return (c.accepted_commands >= 5 and len(got) >= 2) or plant.plant.cycle > 120_000  # the bound: a hung test

    plant.spin_realtime(ex, until=until)
    # Taken in at all (on time, or late on a loaded machine): never without the busy part's turns.
    assert c.accepted_commands + c.late_commands >= 1 and len(got) >= 2
    # No timer runs inside the loop (the supervisor's, the diagnostics' own); all run again after it.
    assert running_before and max(live_in_loop[1:]) == 0
    assert all(not t.is_canceled() for t in running_before)
    values = {kv.key: kv.value for kv in got[-1].status[0].values}
    assert values["mode"] == "realtime" and int(values["cycle"]) > 0
    assert float(values["jitter_period_max_us"]) <= float(values["jitter_max_us"])
    steps = list(plant.diagnostics_steps())
    assert len(steps) >= 5  # the slices the loop spreads over as many cycles
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()


def test_realtime_mode_holds_the_last_command_and_measures_jitter(ros_context):
    plant = PlantNode(context=ros_context, parameter_overrides=overrides(
        node__mode="realtime", drive__watchdog_cycles=30))
    # Answers until 100 commands were applied, then falls silent (counted in applied commands, not
    # cycles: on a loaded machine early answers can come too late to count).
    ctrl = RecordingController(ros_context, "rt", lambda s, m: 20.0,
                               answers=lambda k: plant.drive.counters.accepted_commands < 100)
    ex = make_executor(ros_context, plant, ctrl.node, events=True)
    # Ends at the watchdog fault; the cycle bound is only a timeout (10 min of wall clock): the drive
    # stays disabled, without a watchdog, until the controller's first command arrives, however
    # long discovery takes on a loaded machine.
    plant.spin_realtime(ex, until=lambda: plant.drive.faulted or plant.plant.cycle > 600_000)
    d = plant.drive
    assert d.faulted and d.fault_reason is FaultReason.WATCHDOG  # silent controller, real-time watchdog
    assert d.counters.accepted_commands >= 1 and d.counters.missed_cycles >= 30
    p50, p99, jmax = plant.jitter_us()
    assert plant.start_lateness.n == plant.plant.cycle and 0.0 <= p50 <= p99 <= jmax
    # Per cycle: the state goes out after the step began (both against the same deadline). A cycle
    # that started more than 100 periods late (a stall of the loaded machine) restarts the schedule
    # (schedule_resets): its state is measured against the new deadline, so it is left out.
    n = plant.plant.cycle
    assert plant.publish_lateness.n == n
    start, publish = plant.start_lateness.values[:n], plant.publish_lateness.values[:n]
    same_deadline = start <= 100 * plant.period_ns
    assert np.count_nonzero(~same_deadline) <= plant.schedule_resets
    assert np.all(publish[same_deadline] >= start[same_deadline])
    # The controller's round trip: once per answered cycle (late answers included).
    assert 1 <= plant.command_delay.n <= len(ctrl.sent)
    assert np.all(plant.command_delay.values[:plant.command_delay.n] > 0)
    values = {kv.key: kv.value for kv in plant.diagnostics().status[0].values}
    assert values["mode"] == "realtime"
    for key in ("overruns", "schedule_resets", "cpu_percent", "busy_wait_percent", "jitter_p50_us",
                "publish_latency_p99_us", "command_delay_p99_us"):
        assert key in values
    ex.shutdown()
    ctrl.destroy()
    plant.destroy_node()
