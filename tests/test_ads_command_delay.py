"""The bridge's command delay, pinned without timing: the emulator runs in this process with its
PLC task not started, so the test steps the PLC cycles itself (a thread only answers ADS between
them), and the bridge runs in this process too, its cycles stepped by the test. A command that
answers state k, handed to the bridge between two PLC cycles, is on the PLC at once: the next PLC
cycle applies it, and the state the bridge reads at its next deadline was reached with it (state
k + 1, as on the simulated plant), with no write at that deadline. A window without a command is
written at its deadline (the held command, with the next heartbeat); a disable writes zero at once."""

from __future__ import annotations

import threading
import time

import pytest
from hw_util import free_port

pytestmark = pytest.mark.e2e


@pytest.fixture
def stepped_emulator():
    from jlo_hw.emulator import PlcEmulator
    from jlo_hw.plc_logic import PlcParams
    from jlo_model.params import load_plant_params

    port = free_port()
    plant = load_plant_params({"gait": {"mode": "locked"}, "load": {"model": "none"}}, node_name=None)
    emu = PlcEmulator(tcp_port=port, plant=plant, plc=PlcParams())
    emu.handler.running = True  # the ADS state RUN: this test is the PLC task
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            emu.server.serve_until(time.monotonic_ns() + 2_000_000)

    server = threading.Thread(target=serve, name="ads_server", daemon=True)
    server.start()

    def halt() -> None:
        """The PLC gone: its ADS server stops and closes every connection."""
        stop.set()
        server.join(timeout=5.0)
        emu.server.close()

    emu.halt = halt
    yield port, emu
    halt()


@pytest.fixture
def enabled_bridge(ros_context, stepped_emulator):
    """The bridge in this process against the stepped emulator, its drive enabled; (bridge, emu)."""
    from jlo_hw.bridge_node import AdsBridgeNode
    from rclpy.parameter import Parameter
    from std_srvs.srv import SetBool

    port, emu = stepped_emulator
    bridge = AdsBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("ads.tcp_port", value=port), Parameter("node.realtime_priority", value=0)])
    try:
        assert bridge._on_enable(SetBool.Request(data=True), SetBool.Response()).success
        yield bridge, emu
    finally:
        bridge.destroy_node()


def test_a_command_is_applied_at_the_plc_cycle_after_its_arrival(enabled_bridge):
    from std_srvs.srv import SetBool

    bridge, emu = enabled_bridge
    period = bridge.period_ns
    emu.step()
    bridge.step()  # cycle 1: no command for cycle 0, so its deadline writes (0, enabled)
    assert bridge.cycle == 1 and bridge.deadline_writes == 1
    assert bridge.last_state is not None and bridge.last_state.setpoint == 0.0
    requests = bridge.link.requests
    bridge._on_command(1 * period, 100.0, "test", "test")  # the answer to state 1 arrives
    assert bridge.link.requests == requests + 1 and bridge.arrival_writes == 1  # written at once
    emu.step()  # the PLC's next cycle
    bridge.step()  # cycle 2: the state read was reached with the command; nothing written
    s = bridge.last_state
    assert s.setpoint == 100.0 and s.motor_velocity > 0.0 and s.setpoint_cycle == s.cycle - 1
    assert bridge.link.requests == requests + 2 and bridge.deadline_writes == 1
    assert bridge.applied_next_cycle == 1 and bridge.applied_cycle_later == 0
    # No answer to state 2: its deadline writes the held command with the next heartbeat
    # (the PLC's heartbeat advances: no quick stop of its own)
    emu.step()
    bridge.step()
    assert bridge.deadline_writes == 2 and bridge.last_state.setpoint == 100.0
    for _ in range(emu.plc_params.heartbeat_stall_cycles + 1):
        bridge._on_command(bridge.cycle * period, 50.0, "test", "test")
        emu.step()
        bridge.step()
        assert bridge.last_state.setpoint == 50.0 and not bridge.last_state.quick_stop
    assert bridge.deadline_writes == 2 and emu.drive.quick_stops == 0
    # A disable writes zero at once: the next PLC cycle stops the motor's setpoint
    assert bridge._on_enable(SetBool.Request(data=False), SetBool.Response()).success
    emu.step()
    bridge.step()
    assert bridge.last_state.setpoint == 0.0 and not bridge.last_state.enabled


def test_a_command_too_late_in_its_cycle_is_written_at_the_next_deadline(enabled_bridge):
    """The realtime loop's next deadline is set to now, so every arrival is past its cutoff (one
    write before the PLC cycle ahead of that deadline): the command is left to the deadline, which
    writes it after its read, the newest one even when an older command of the same window (a late
    answer to the previous state) was already written on its arrival."""
    bridge, emu = enabled_bridge
    period = bridge.period_ns
    emu.step()
    bridge.step()
    emu.step()
    bridge.step()  # cycle 2, no command for cycle 1 yet
    bridge._on_command(1 * period, 30.0, "test", "test")  # the late answer to state 1: on time in the cycle
    assert bridge.arrival_writes == 1 and bridge.arrivals_deferred == 0
    requests = bridge.link.requests
    bridge._due_ns = time.monotonic_ns()  # the loop's next deadline: now
    bridge._on_command(2 * period, 70.0, "test", "test")  # the answer to state 2, too late
    assert bridge.arrivals_deferred == 1 and bridge.arrival_writes == 1
    assert bridge.link.requests == requests  # not written on arrival
    writes = bridge.deadline_writes
    emu.step()  # the PLC cycle before the deadline applies the older command
    bridge.step()  # the deadline: read, then the newest command written
    assert bridge.last_state.setpoint == 30.0
    assert bridge.deadline_writes == writes + 1 and bridge.link.requests == requests + 2
    emu.step()  # the next PLC cycle applies the command left to the deadline
    bridge.step()
    assert bridge.last_state.setpoint == 70.0


def test_a_failed_write_on_arrival_leaves_the_writes_to_the_deadline(enabled_bridge):
    """The PLC gone (its server closed): the first write on arrival fails, the window counts as not
    written, and later arrivals are not written either until a cycle's requests succeed again:
    the deadline's read fails and counts for the link, one failed request per cycle."""
    bridge, emu = enabled_bridge
    period = bridge.period_ns
    emu.step()
    bridge.step()
    bridge._on_command(1 * period, 20.0, "test", "test")
    assert bridge.arrival_writes == 1 and bridge.arrival_write_failures == 0
    emu.step()
    bridge.step()  # cycle 2
    emu.halt()
    bridge._on_command(2 * period, 30.0, "test", "test")
    assert bridge.arrival_write_failures == 1 and bridge.arrival_writes == 1
    assert bridge._written_window == -1  # the deadline writes this window
    bridge.step()  # cycle 3: the read fails
    assert bridge.link_failures == 1
    bridge._on_command(3 * period, 40.0, "test", "test")  # not tried: the link failed since
    assert bridge.arrival_write_failures == 1 and bridge.arrival_writes == 1
    for _ in range(bridge.params.ads.link_fault_cycles - 1):
        bridge.step()
    assert not bridge.link_up and bridge.drive.faulted
