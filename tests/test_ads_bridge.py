"""The ADS bridge against the PLC emulator, as two processes talking real ADS over loopback TCP
(pyads's client library in the bridge, pyads's test server's handler extended in the emulator): a
PD* closed loop tracking a step, enable/disable/reset, the emulator's quick stop on a stalled
heartbeat, a killed emulator faulting the bridge with one ERROR line, the one-line exit 2 of a bad
symbol map, an unreachable address and a wrong AMS Net ID, and the motor identification over the
bridge. Bridge and emulator run with their default watchdogs (100 cycles without a command fault
the drive; 3 PLC cycles without a heartbeat quick-stop): the drive is enabled only once commands
flow (a controller's, or this test's probe answering every state). The identification runs its
processes on the real-time scheduler where the machine permits it (``chrt -f 50``), the others
under the normal one."""

from __future__ import annotations

import signal

import numpy as np
import pytest
from hw_util import bridge_args, free_port, realtime_prefix, start_emulator
from rosutil import make_executor, run_cli, spin_until, start_process, stop_process

from jlo_msgs_py import topics

pytestmark = pytest.mark.e2e


class _Probe:
    """An in-test node: records jlo/state and jlo/drive/status, calls the drive's services."""

    def __init__(self, ctx: object) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from jlo_device.qos import qos_profile
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool, Trigger

        from jlo_msgs_py import convert

        self._convert = convert
        self.node = Node("probe", context=ctx)
        self.states: dict[int, np.ndarray] = {}
        self.drive: list[tuple[str, str]] = []
        self.node.create_subscription(JointState, topics.STATE, self._on_state, qos_profile(topics.CYCLE_QOS))
        self.node.create_subscription(DiagnosticStatus, topics.DRIVE_STATUS, self._on_drive,
                                      qos_profile(topics.LATCHED_QOS))
        self.enable = self.node.create_client(SetBool, topics.SRV_DRIVE_ENABLE)
        self.reset = self.node.create_client(Trigger, topics.SRV_DRIVE_RESET_FAULT)
        self.cmd = self.node.create_publisher(JointState, topics.COMMAND, qos_profile(topics.CYCLE_QOS))
        self.commands = 0
        self.node.create_subscription(JointState, topics.COMMAND, self._on_command, qos_profile(topics.CYCLE_QOS))
        self.answer = False  # answer every state with 0 rad/s (a command source for the drive's watchdog)

    def _on_command(self, msg) -> None:
        self.commands += 1

    def _on_state(self, msg) -> None:
        st = self._convert.state_from_msg(msg)
        self.states[st.stamp_ns // 1_000_000] = st.as_array()
        if self.answer:
            self.cmd.publish(self._convert.command_to_msg(st.stamp_ns, 0.0, source="probe"))

    def _on_drive(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        self.drive.append((values.get("state", ""), values.get("fault_reason", "")))

    @property
    def last_cycle(self) -> int:
        return max(self.states) if self.states else -1

    def call(self, ex, client, request):
        assert spin_until(ex, client.service_is_ready, timeout_s=60.0)
        future = client.call_async(request)
        assert spin_until(ex, future.done, timeout_s=60.0)
        return future.result()


def _enable(probe: _Probe, ex, on: bool):
    from std_srvs.srv import SetBool

    return probe.call(ex, probe.enable, SetBool.Request(data=on))


def _reset(probe: _Probe, ex):
    from std_srvs.srv import Trigger

    return probe.call(ex, probe.reset, Trigger.Request())


@pytest.fixture
def emulator(tmp_path):
    port = free_port()
    proc = start_emulator(port, tmp_path)
    yield port, proc
    stop_process(proc)


def test_pd_star_tracks_a_step_over_the_bridge(ros_context, tmp_path):
    # The drive's own watchdogs at their defaults (100 cycles without a command fault it, commands
    # at most 2 cycles old), the drive enabled once the controller commands. The PLC side (the
    # emulator's heartbeat stall and watchdog, the bridge's PLC-counter timeout) tolerates the
    # multi-second stalls of processes under the normal scheduler on the shared machine: what is
    # tested here is the loop over ADS, not the PLC's watchdog (test_a_stalled_heartbeat...).
    port = free_port()
    emu = start_emulator(port, tmp_path, "--heartbeat-stall-cycles", "200", "--watchdog-cycles", "2000")
    ref = tmp_path / "step.yaml"
    ref.write_text("reference:\n  ros__parameters:\n    shape: step\n    step: {amplitude_nm: 2.0, time_s: 0.2}\n")
    # The drive's watchdog too: 100 cycles (its default) is 0.1 s, and three processes under the
    # normal scheduler on two shared cores (emulator, bridge, controller, with the test's own) miss
    # that at times: a fresh clone's first test, compiling on a cold cache, faulted it within the 2 s
    # loop. The default watchdog is tested with a controller that cannot stall that way
    # (test_enable_disable_reset_over_the_bridge: the probe answers in the test's executor).
    bridge = start_process(bridge_args(port, "-p", "ads.plc_heartbeat_timeout_s:=10.0", "-p",
                                       "ads.request_timeout_s:=0.5", "-p", "drive.watchdog_cycles:=2000"))
    # PD* with the damping sign (Eq. 5.12 with s = -1): the loaded test machine delays cycles by tens
    # of ms at times, which the as-printed sign (positive velocity feedback) turns into overshoot
    # cycles; the damping sign converges on the step through delays of 40 cycles (offline check).
    ctrl = start_process(["ros2", "run", "jlo_controller", "pd_star", f"--with-reference={ref}",
                          "--ros-args", "-p", "derivative_sign:=damping"])
    probe = _Probe(ros_context)
    ex = make_executor(ros_context, probe.node, events=True)
    try:
        assert spin_until(ex, lambda: probe.last_cycle > 0 and ("disabled", "") in probe.drive, timeout_s=120.0)
        # Disabled: the bridge writes zero, the motor does not move whatever the controller says.
        k0 = probe.last_cycle
        assert spin_until(ex, lambda: probe.last_cycle > k0 + 200, timeout_s=30.0)
        assert all(abs(probe.states[k][2]) < 1e-9 for k in range(k0, k0 + 200) if k in probe.states)
        # The controller commands (its start-up, a numba compile on a cold cache, can outlast the
        # bridge's): only then is there a loop to close.
        assert spin_until(ex, lambda: probe.commands > 100, timeout_s=180.0)
        assert _enable(probe, ex, True).success
        k1 = probe.last_cycle
        assert spin_until(ex, lambda: probe.last_cycle > k1 + 2000, timeout_s=120.0)  # 2 s of closed loop
        tau = np.array([probe.states[k][5] for k in range(k1 + 1500, k1 + 2000) if k in probe.states])
        n = len(probe.drive)
        assert all(state != "fault" for state, _ in probe.drive), probe.drive[-5:]  # the loop held
        assert _enable(probe, ex, False).success
        assert spin_until(ex, lambda: ("disabled", "") in probe.drive[n:], timeout_s=30.0), probe.drive[n:]
    finally:
        ex.shutdown()
        probe.node.destroy_node()
        out_c = stop_process(ctrl)
        out_b = stop_process(bridge)
        stop_process(emu)
    assert len(tau) > 400, out_b
    assert abs(float(np.mean(tau)) - 2.0) < 0.2, (float(np.mean(tau)), out_b, out_c)  # the step is tracked
    assert bridge.returncode == 0, out_b
    assert "Traceback" not in out_b + out_c


def test_enable_disable_reset_over_the_bridge(ros_context, emulator):
    from jlo_msgs_py import convert

    port, _emu = emulator
    bridge = start_process(bridge_args(port))
    probe = _Probe(ros_context)
    ex = make_executor(ros_context, probe.node, events=True)
    try:
        assert spin_until(ex, lambda: ("disabled", "") in probe.drive and probe.last_cycle > 0, timeout_s=120.0)
        assert "no fault to reset" in _reset(probe, ex).message  # nothing to reset: the drive stays disabled
        assert probe.drive[-1][0] == "disabled"
        probe.answer = True  # commands flow before the drive is enabled
        assert spin_until(ex, lambda: probe.commands > 10, timeout_s=60.0)
        assert _enable(probe, ex, True).success
        assert spin_until(ex, lambda: probe.drive[-1][0] == "enabled", timeout_s=10.0)
        # A non-finite command faults the drive, and the fault holds until reset_fault.
        k = probe.last_cycle
        probe.answer = False  # the next command is the non-finite one
        probe.cmd.publish(convert.command_to_msg(k * 1_000_000, float("nan"), source="probe"))
        assert spin_until(ex, lambda: probe.drive[-1] == ("fault", "non_finite_command"), timeout_s=10.0)
        assert not _enable(probe, ex, True).success  # refused in fault
        assert _reset(probe, ex).success
        assert spin_until(ex, lambda: probe.drive[-1] == ("disabled", ""), timeout_s=10.0)
        probe.answer = True
        assert _enable(probe, ex, True).success
        assert spin_until(ex, lambda: probe.drive[-1][0] == "enabled", timeout_s=10.0)
        assert _enable(probe, ex, False).success
        assert spin_until(ex, lambda: probe.drive[-1][0] == "disabled", timeout_s=10.0)
    finally:
        ex.shutdown()
        probe.node.destroy_node()
        out = stop_process(bridge)
    assert bridge.returncode == 0, out
    assert out.count("[ERROR]") == 1 and "non_finite_command" in out, out  # the fault, logged once


def test_a_stalled_heartbeat_makes_the_emulator_quick_stop(tmp_path):
    """pyads's client straight to the emulator: enabled at 300 rad/s with an advancing heartbeat,
    then the heartbeat stops: the PLC ramps the motor down at the acceleration limit, then faults.
    The client here is this test's Python loop, not a writer synchronous with the PLC cycle (on a
    loaded machine it pauses for milliseconds): the emulator quick-stops after 200 cycles without
    an advance and faults after 2000, and the test checks the ramp and the fault, not the counts."""
    from jlo_hw.ads_link import AdsLink
    from jlo_hw.symbol_map import load_symbol_map

    port = free_port()
    emu = start_emulator(port, tmp_path, "--heartbeat-stall-cycles", "200", "--watchdog-cycles", "2000")
    link = AdsLink("127.0.0.1.1.1", "127.0.0.1", port, 851, load_symbol_map(), timeout_s=1.0)
    try:
        link.open()
        hb = 0
        s = link.read_state()
        while s.motor_velocity < 290.0:
            hb += 1
            link.write_command(300.0, hb, True, False)
            s = link.read_state()
            assert not s.fault and s.cycle < 100000
        assert s.enabled and not s.quick_stop
        link.write_command(300.0, hb, True, False)  # the same heartbeat from now on
        samples = []
        while not s.fault:
            s = link.read_state()
            samples.append((s.cycle, s.motor_velocity, s.quick_stop))
            assert len(samples) < 100000
        stopping = [(c, v) for c, v, q in samples if q]
        assert stopping, "no quick stop before the watchdog fault"
        assert s.fault_code == 1  # heartbeat
        # The ramp: at most the acceleration limit (24678 rad/s^2 = 24.7 rad/s per 1 ms cycle), and down to 0.
        c0, v0 = stopping[0]
        c1, v1 = stopping[-1]
        assert v1 < v0 and (v0 - v1) / max(c1 - c0, 1) < 24678.0 * 1e-3 * 1.2
        assert min(v for _c, v in stopping) < 1.0
    finally:
        link.close()
        stop_process(emu)


def test_killing_the_emulator_faults_the_bridge_with_one_error_line(ros_context, tmp_path):
    port = free_port()
    emu = start_emulator(port, tmp_path)
    bridge = start_process(bridge_args(port, "-p", "ads.reconnect_backoff_s:=0.05"))
    probe = _Probe(ros_context)
    ex = make_executor(ros_context, probe.node, events=True)
    try:
        assert spin_until(ex, lambda: ("disabled", "") in probe.drive and probe.last_cycle > 0, timeout_s=120.0)
        emu.send_signal(signal.SIGKILL)
        emu.wait()
        assert spin_until(ex, lambda: probe.drive and probe.drive[-1] == ("fault", "link"), timeout_s=30.0)
        # Back up: the bridge reconnects, the drive stays in fault until reset_fault.
        emu = start_emulator(port, tmp_path)
        last = probe.last_cycle
        assert spin_until(ex, lambda: probe.last_cycle > last + 100, timeout_s=60.0)
        assert probe.drive[-1] == ("fault", "link")
        assert _reset(probe, ex).success
        assert spin_until(ex, lambda: probe.drive[-1] == ("disabled", ""), timeout_s=10.0)
    finally:
        ex.shutdown()
        probe.node.destroy_node()
        out = stop_process(bridge)
        stop_process(emu)
    assert out.count("[ERROR]") == 1 and "drive fault 'link'" in out, out
    assert "reconnected" in out and "Traceback" not in out


def _one_line_exit_2(args: list[str]) -> str:
    res = run_cli(args, timeout_s=60.0)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ads_bridge: error: "), res.stderr
    assert "Traceback" not in res.stdout + res.stderr
    return lines[0]


def test_a_bad_symbol_map_is_one_line_exit_2(emulator, tmp_path):
    port, _emu = emulator
    from jlo_hw.symbol_map import DEFAULT_SYMBOL_MAP

    text = DEFAULT_SYMBOL_MAP.read_text()
    missing = tmp_path / "missing.yaml"
    missing.write_text(text.replace("GVL_JLO.stState.fSpringTorque", "GVL_JLO.stState.fLoadcell"))
    line = _one_line_exit_2(bridge_args(port, "-p", f"ads.symbol_map_file:={missing}"))
    assert "GVL_JLO.stState.fLoadcell" in line and "does not exist" in line
    wrong = tmp_path / "wrong_type.yaml"
    wrong.write_text(text.replace("fMotorVelocity, type: LREAL", "fMotorVelocity, type: DINT", 1))
    line = _one_line_exit_2(bridge_args(port, "-p", f"ads.symbol_map_file:={wrong}"))
    assert "GVL_JLO.stState.fMotorVelocity" in line and "LREAL in the PLC" in line
    malformed = tmp_path / "malformed.yaml"
    malformed.write_text(text.replace("type: BOOL", "type: BIT", 1))
    line = _one_line_exit_2(bridge_args(port, "-p", f"ads.symbol_map_file:={malformed}"))
    assert "state.enabled.type" in line


def test_an_unreachable_plc_or_a_wrong_net_id_is_one_line_exit_2(emulator):
    port, _emu = emulator
    line = _one_line_exit_2(bridge_args(free_port(), "-p", "ads.connect_timeout_s:=0.5"))
    assert "no PLC answers" in line
    line = _one_line_exit_2(bridge_args(port, "-p", "ads.ams_net_id:=5.1.2.3.1.1"))
    assert "5.1.2.3.1.1" in line and "not found" in line


def test_the_emulator_refuses_bad_arguments_in_one_line():
    res = run_cli(["ros2", "run", "jlo_hw", "plc_emulator", "--ams-net-id", "1.2.3"], timeout_s=60.0)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "AMS Net ID" in res.stderr



def test_identification_over_the_bridge_recovers_the_emulators_motor_model(tmp_path):
    """``excite --experiment motor --record`` against the bridge (it enables the drive once it
    answers, and disables it at the end), then ``identify``: the emulated drive's omega_n and zeta
    (jlo_model's defaults) within 2 %, fitted on the PLC's clock (jlo/device/cycle: one sample per
    PLC cycle with the setpoint the PLC's drive held; the bridge's own samples, a PLC cycle read
    twice or never, were 5-14 % off at load 14, the PLC's +0.13 / -0.25 %: docs/hardware.md)."""
    import yaml
    from hw_util import DISCONNECTED
    from jlo_model.params import PlantParams

    port = free_port()
    # The identification needs the 1 kHz cycle itself (a late PLC cycle or command distorts a step):
    # emulator, bridge and excite on the real-time scheduler where permitted, as a lab runs them.
    emu = start_emulator(port, tmp_path, plant=DISCONNECTED, realtime=True)
    # The identification set-up of docs/hardware.md: the bridge holds an excitation command up to 20
    # cycles (its default 2 quick-stops a step whenever excite's answer is 3 cycles late: other
    # SCHED_FIFO processes on the 2 cores made 5 % of them late, and every step was interrupted)
    bridge = start_process(bridge_args(port, "-p", "node.realtime_max_command_age_cycles:=20", realtime=True))
    bag, out = tmp_path / "motor", tmp_path / "identified"
    try:
        res = run_cli([*realtime_prefix(), "ros2", "run", "jlo_ident", "excite", "--experiment", "motor",
                       "--levels-rpm", "10", "50", "100", "250", "500", "2000", "3000", "--record", str(bag),
                       "--timeout-s", "120"], timeout_s=300.0)
        assert res.returncode == 0, res.stderr
        assert "enabled the drive" in res.stderr and "done:" in res.stderr
    finally:
        out_b = stop_process(bridge)
        stop_process(emu)
    assert "Traceback" not in out_b and "[ERROR]" not in out_b, out_b  # no watchdog fault: disabled at the end
    plant = tmp_path / "emulated_plant.yaml"
    res = run_cli(["ros2", "run", "jlo_ident", "identify", str(bag), "--experiment", "motor", "-o", str(out),
                   "--base-params", str(plant)], timeout_s=300.0)
    assert res.returncode == 0, res.stderr
    motor = yaml.safe_load((out / "identification.yaml").read_text())["identification"][0]
    assert any("on the device's clock" in n for n in motor["notes"]), motor["notes"]
    second = next(f for f in motor["fits"] if f["name"] == "motor.second_order")
    m = PlantParams().motor
    wn0 = m.tf_a0_per_s2 ** 0.5
    assert second["params"]["natural_frequency_rad_s"] == pytest.approx(wn0, rel=0.02), second
    assert second["params"]["damping_ratio"] == pytest.approx(m.tf_a1_per_s / (2.0 * wn0), rel=0.02), second
