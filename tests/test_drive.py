"""Unit tests of the pure drive state machine (jlo_device.drive), no ROS."""

from __future__ import annotations

import math

import pytest
from jlo_device.drive import Drive, DriveParams, DriveState, FaultReason, Verdict
from jlo_msgs_py.config import ParameterError, load


def run_cycles(drive: Drive, values: list[float], source: str = "c") -> list[float]:
    """One command per cycle, stamped for the cycle; the applied velocities."""
    out = []
    for v in values:
        drive.receive(drive.cycle, v, source)
        out.append(drive.advance())
    return out


def test_starts_disabled_and_auto_enables_on_first_valid_command():
    d = Drive(DriveParams())
    assert d.state is DriveState.DISABLED
    assert d.advance() == 0.0  # nothing applied before a command
    assert d.receive(1, 3.0, "c") is Verdict.ACCEPTED
    assert d.enabled
    assert d.advance() == 3.0  # the enabling command is applied in its own cycle
    assert run_cycles(d, [1.0, -2.0, 0.5]) == [1.0, -2.0, 0.5]
    assert d.counters.enables == 1 and d.counters.accepted_commands == 4


def test_without_auto_enable_it_must_be_enabled_before_it_moves():
    d = Drive(DriveParams(auto_enable=False))
    assert run_cycles(d, [5.0, 5.0]) == [0.0, 0.0]
    assert d.state is DriveState.DISABLED
    assert d.enable() == (True, "drive enabled")
    assert run_cycles(d, [5.0]) == [5.0]
    ok, _ = d.disable()
    assert ok and run_cycles(d, [5.0]) == [0.0]


def test_explicit_disable_is_not_undone_by_auto_enable():
    d = Drive(DriveParams())
    run_cycles(d, [1.0])
    d.disable()
    assert run_cycles(d, [1.0, 1.0]) == [0.0, 0.0] and d.state is DriveState.DISABLED
    d.enable()
    assert run_cycles(d, [2.0]) == [2.0]


def test_watchdog_after_missed_cycles_then_motor_stopped_and_reset():
    d = Drive(DriveParams(watchdog_cycles=3))
    run_cycles(d, [4.0])
    # Missed cycles hold the last command (ZOH) until the watchdog trips on the 3rd.
    assert [d.advance() for _ in range(3)] == [4.0, 4.0, 0.0]
    assert d.faulted and d.fault_reason is FaultReason.WATCHDOG and d.fault_cycle == 3
    assert d.counters.missed_cycles == 3 and d.counters.watchdog_trips == 1
    assert run_cycles(d, [4.0, 4.0]) == [0.0, 0.0]  # commands in FAULT are not applied
    assert d.counters.commands_while_fault == 2
    assert "watchdog" in d.describe()
    ok, msg = d.reset_fault()
    assert ok and "watchdog" in msg and d.state is DriveState.DISABLED
    assert d.fault_reason is FaultReason.NONE
    assert run_cycles(d, [6.0]) == [6.0] and d.enabled  # auto_enable re-armed by the reset


def test_watchdog_is_not_armed_while_disabled():
    d = Drive(DriveParams(watchdog_cycles=2))
    for _ in range(10):
        d.advance()
    assert d.state is DriveState.DISABLED and d.counters.missed_cycles == 0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_faults_with_reason(bad):
    d = Drive(DriveParams())
    run_cycles(d, [2.0, 2.0])
    assert d.receive(d.cycle, bad, "ctrl") is Verdict.FAULT
    assert d.answered  # the cycle has been answered (lock-step may go on), just not with a velocity
    assert d.advance() == 0.0
    assert d.fault_reason is FaultReason.NON_FINITE_COMMAND and d.fault_cycle == 2
    assert repr(bad) in d.fault_detail and "ctrl" in d.fault_detail


def test_two_sources_for_one_cycle_fault():
    d = Drive(DriveParams())
    assert d.receive(0, 1.0, "a") is Verdict.ACCEPTED
    assert d.receive(0, 2.0, "b") is Verdict.FAULT
    assert d.fault_reason is FaultReason.TWO_SOURCES and "a" in d.fault_detail and "b" in d.fault_detail
    assert d.advance() == 0.0


def test_second_source_answering_an_already_applied_cycle_faults():
    # Lock-step: a steps the plant with its answer; b's answer to the same state arrives next cycle.
    d = Drive(DriveParams())
    run_cycles(d, [1.0], source="a")
    assert d.receive(0, 1.5, "b") is Verdict.FAULT
    assert d.fault_reason is FaultReason.TWO_SOURCES


def test_duplicates_late_and_future_commands_are_counted_and_ignored():
    d = Drive(DriveParams())
    run_cycles(d, [1.0, 2.0])  # cycles 0, 1 answered by "c"; now collecting cycle 2
    assert d.receive(1, 9.0, "c") is Verdict.DUPLICATE  # answer to a re-sent state
    assert d.receive(0, 9.0, "c") is Verdict.DUPLICATE
    assert d.receive(5, 9.0, "c") is Verdict.FUTURE
    for _ in range(5):
        d.advance()  # cycles 2..6 missed (held 2.0, watchdog far away)
    assert d.receive(1, 9.0, "c") is Verdict.LATE  # too old to remember: just late
    c = d.counters
    assert (c.duplicate_commands, c.future_commands, c.late_commands) == (2, 1, 1)
    assert c.missed_cycles == 5 and d.enabled
    assert d.receive(d.cycle, 3.0, "c") is Verdict.ACCEPTED and d.advance() == 3.0


def test_realtime_age_tolerance_applies_the_newest_command_counted_late():
    d = Drive(DriveParams(), max_command_age_cycles=2)
    d.receive(0, 1.0, "c")
    d.advance()
    d.advance()  # cycle 1 missed, 1.0 held
    assert d.receive(1, 2.0, "c") is Verdict.ACCEPTED  # one cycle old: still used, counted late
    assert d.receive(0, 7.0, "c") is Verdict.DUPLICATE
    assert d.advance() == 2.0
    assert d.counters.late_commands == 1
    # Older than the tolerance: ignored.
    d.advance()
    d.advance()
    assert d.receive(2, 5.0, "c") is Verdict.LATE and d.advance() == 2.0
    # Within one window, an older stamp after a newer one does not win.
    d.receive(d.cycle, 8.0, "c")
    assert d.receive(d.cycle - 1, 6.0, "c") is Verdict.LATE and d.advance() == 8.0


def test_realtime_handover_with_a_late_last_command_is_no_fault():
    # a drives up to cycle 1, b from cycle 2 (a switch announced for cycle 2). a's command for 1
    # comes late, in the window of cycle 2, where b's first command arrives as well.
    d = Drive(DriveParams(), max_command_age_cycles=2)
    run_cycles(d, [1.0], source="a")
    d.advance()  # cycle 1: a's command has not come yet (missed, 1.0 held)
    assert d.receive(1, 3.0, "a") is Verdict.ACCEPTED  # late, from a
    assert d.receive(2, 5.0, "b") is Verdict.ACCEPTED  # b's first: the newer stamp wins
    assert d.advance() == 5.0 and not d.faulted
    assert d.receive(3, 6.0, "b") is Verdict.ACCEPTED and d.advance() == 6.0
    # a late command of a for a cycle b already answered: b's, a second source.
    assert d.receive(3, 1.0, "a") is Verdict.FAULT and d.fault_reason is FaultReason.TWO_SOURCES


def test_realtime_two_controllers_both_driving_fault():
    d = Drive(DriveParams(), max_command_age_cycles=2)
    run_cycles(d, [1.0, 1.0], source="a")
    assert d.receive(2, 1.0, "a") is Verdict.ACCEPTED
    d.advance()
    assert d.receive(2, 4.0, "b") is Verdict.FAULT  # b answers a state a answered (late or not)
    assert d.fault_reason is FaultReason.TWO_SOURCES and d.advance() == 0.0


def test_first_fault_reason_is_kept_until_reset():
    d = Drive(DriveParams())
    run_cycles(d, [1.0])
    d.receive(d.cycle, math.nan, "c")
    d.receive(d.cycle, 1.0, "other")
    d.trip(FaultReason.WATCHDOG)
    assert d.fault_reason is FaultReason.NON_FINITE_COMMAND and d.counters.faults == 1


def test_enable_is_refused_in_fault_and_reset_without_fault_is_harmless():
    d = Drive(DriveParams())
    assert d.reset_fault() == (True, "no fault to reset (drive disabled)")
    d.trip(FaultReason.WATCHDOG, "test")
    ok, msg = d.enable()
    assert not ok and "reset_fault" in msg and d.faulted
    ok, _ = d.disable()
    assert ok and d.faulted  # disable does not clear a fault


def test_reset_lets_the_same_controller_answer_the_current_cycle_again():
    # In fault, a command for the pending cycle is recorded but not applied; after the reset
    # the same controller's repeat of it must be accepted, not taken as a duplicate.
    d = Drive(DriveParams())
    run_cycles(d, [1.0])
    d.trip(FaultReason.WATCHDOG)
    d.receive(d.cycle, 4.0, "b")
    d.reset_fault()
    assert not d.answered
    assert d.receive(d.cycle, 4.0, "b") is Verdict.ACCEPTED and d.advance() == 4.0


def test_update_params_rearms_auto_enable_and_changes_watchdog():
    d = Drive(DriveParams(auto_enable=False, watchdog_cycles=100))
    d.update_params(DriveParams(auto_enable=True, watchdog_cycles=1))
    assert run_cycles(d, [1.0]) == [1.0]
    assert d.advance() == 0.0 and d.faulted  # one missed cycle is enough now


def test_parameters_are_validated_with_their_name():
    with pytest.raises(ParameterError, match="watchdog_cycles"):
        load(DriveParams, {"watchdog_cycles": 0})
    with pytest.raises(ParameterError, match="auto_enable"):
        load(DriveParams, {"auto_enable": "maybe"})
    with pytest.raises(ValueError):
        Drive(DriveParams(), max_command_age_cycles=-1)
