"""The motor drive as the controller sees it over EtherCAT: a velocity-mode drive state machine.

Pure Python (no rclpy), so the ROS node and the offline tools share it. The JLO's Moog drive is
run in velocity mode (thesis Ch. 3: "only velocity commands could be sent to the motor"); this
module models the drive's *supervision* of those commands, not its dynamics (the closed-loop
velocity dynamics, Eq. 3.4/3.11, are the plant kernel's). It follows the spirit of a CiA 402
drive in cyclic synchronous velocity mode, reduced to three states:

* ``DISABLED``  power stage off: the applied velocity command is 0. The start state.
* ``ENABLED``   the commanded velocity is applied (zero-order hold over the control cycle).
* ``FAULT``     something went wrong; the applied velocity command is 0 and the reason is kept
  until :meth:`Drive.reset_fault`. Faults: the watchdog (no command for ``watchdog_cycles``
  cycles while enabled, or a wall-clock silence the ROS node reports via :meth:`Drive.trip`),
  a non-finite (NaN/inf) command, and commands from two sources for one cycle; on hardware also
  the link to the PLC lost and a fault the PLC reports (the ADS bridge trips those).

Commands are collected per control cycle ("window"): :meth:`Drive.receive` for every command
that arrives, then :meth:`Drive.advance` closes the window and returns the velocity applied over
that cycle. A command carries the cycle it answers (``stamp_cycle``, the stamp of the /jlo/state
it was computed from), a ``source`` that identifies the sender (any hashable; the ROS node passes
the publishing endpoint's GID, which another process cannot copy) and a ``label`` to
show in messages (/jlo/command's ``header.frame_id``).

With ``max_command_age_cycles = 0`` (lock-step) only a command stamped for the window's own cycle
is used; in real-time mode a command up to that many cycles old is still applied (it is the
newest the drive has, as on a real bus) but counted late.

Quick stop (an assumption beyond the thesis, modelled on a CiA 402 drive's quick-stop
ramp): while enabled, a window closed without a command holds the previous command (ZOH) for at
most ``max_command_age_cycles`` cycles; from the next missed cycle on, the applied setpoint ramps
towards 0 by ``quick_stop_step_rad_s`` per cycle (the node passes the motor's acceleration limit
times the control period, Sec. 5.2: 24678 rad/s^2 * 1 ms), so a frozen controller does not leave
the motor running at its last speed until the watchdog. A fresh command ends the ramp; the
watchdog still faults after ``watchdog_cycles``. With ``quick_stop_step_rad_s = inf`` the setpoint
drops to 0 at once; with None (the default of the pure core) there is no quick stop: the last
command is held until the watchdog.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Hashable
from dataclasses import dataclass

from jlo_msgs_py.config import param


class DriveState(enum.StrEnum):
    DISABLED = "disabled"
    ENABLED = "enabled"
    FAULT = "fault"


class FaultReason(enum.StrEnum):
    NONE = ""
    WATCHDOG = "watchdog"
    NON_FINITE_COMMAND = "non_finite_command"
    TWO_SOURCES = "two_sources"
    LINK = "link"  # the link to a real drive's controller (the ADS bridge's PLC) is lost
    DEVICE = "device"  # the device itself reports a fault or stopped cycling


class Verdict(enum.StrEnum):
    """What :meth:`Drive.receive` did with a command."""

    ACCEPTED = "accepted"  # the command of this window (applied if the drive is enabled)
    DUPLICATE = "duplicate"  # the same source answered the same cycle again: ignored
    LATE = "late"  # stamped for a cycle the drive has already passed: ignored
    FUTURE = "future"  # stamped for a cycle that has not been published yet: ignored
    FAULT = "fault"  # the command put the drive into FAULT (non-finite, second source)


@dataclass(frozen=True)
class DriveParams:
    """Drive supervision parameters (ROS parameters ``drive.*`` of the plant node)."""

    auto_enable: bool = param(True, doc="enable the drive on the first valid command (at start and after a "
                                        "fault reset), so a plain `ros2 run` works with any controller")
    watchdog_cycles: int = param(100, lo=1, hi=1_000_000,
                                 doc="FAULT after this many consecutive control cycles without a command "
                                     "while enabled (100 = 100 ms at 1 kHz, a typical EtherCAT watchdog)")


@dataclass
class DriveCounters:
    """Running totals since start (never reset; they go into /diagnostics)."""

    accepted_commands: int = 0
    missed_cycles: int = 0  # cycles closed while enabled without a command for them
    late_commands: int = 0  # stamped for an earlier cycle (ignored, or applied late in real time)
    future_commands: int = 0  # stamped for a cycle not yet published (ignored)
    duplicate_commands: int = 0  # same source, same cycle again (e.g. the answer to a re-sent state)
    malformed_commands: int = 0  # not a velocity command at all (counted by the caller via reject())
    commands_while_fault: int = 0  # received while in FAULT (not applied)
    faults: int = 0
    watchdog_trips: int = 0
    enables: int = 0
    quick_stops: int = 0  # stale-command ramps to 0 started


class Drive:
    """Velocity-mode drive supervision; see the module docstring.

    >>> d = Drive(DriveParams())
    >>> d.receive(0, 1.5, "ctrl")
    <Verdict.ACCEPTED: 'accepted'>
    >>> d.advance()   # auto-enabled by the first valid command, which is applied
    1.5
    """

    def __init__(self, params: DriveParams, max_command_age_cycles: int = 0,
                 quick_stop_step_rad_s: float | None = None) -> None:
        if max_command_age_cycles < 0:
            raise ValueError("max_command_age_cycles must be >= 0")
        if quick_stop_step_rad_s is not None and not quick_stop_step_rad_s > 0.0:
            raise ValueError("quick_stop_step_rad_s must be > 0 (or None: no quick stop)")
        self.params = params
        self.max_command_age_cycles = int(max_command_age_cycles)
        self.quick_stop_step_rad_s = quick_stop_step_rad_s
        self.fault_source = ""  # label of the source whose command caused the fault ("" = none)
        self.quick_stopping = False  # the applied setpoint is ramping to 0 (stale command)
        self.counters = DriveCounters()
        self.state = DriveState.DISABLED
        self.fault_reason = FaultReason.NONE
        self.fault_detail = ""
        self.fault_cycle = -1
        self.cycle = 0  # the cycle whose command is being collected
        self.revision = 0  # bumped on every state change (publish-on-change)
        self._auto_enable_armed = params.auto_enable
        self._held_value = 0.0  # last accepted finite command (ZOH across missed cycles)
        self._window_value = 0.0
        self._window_stamp = -1  # stamp of the window's accepted command, -1 = none
        self._window_answered = False  # any command for this cycle, valid or not
        self._consecutive_missed = 0
        # stamp -> (source, label) of the command that answered it, for the last few cycles
        # (two-source check)
        self._answered_by: dict[int, tuple[Hashable, str]] = {}

    # ---- state ----------------------------------------------------------------------------
    @property
    def enabled(self) -> bool:
        return self.state is DriveState.ENABLED

    @property
    def faulted(self) -> bool:
        return self.state is DriveState.FAULT

    @property
    def answered(self) -> bool:
        """True once a command (valid or not) for the current window has arrived."""
        return self._window_answered

    def describe(self) -> str:
        if self.faulted:
            detail = f" ({self.fault_detail})" if self.fault_detail else ""
            return f"fault: {self.fault_reason.value} at cycle {self.fault_cycle}{detail}"
        if self.quick_stopping:
            return f"{self.state.value} (quick stop: no command for {self._consecutive_missed} cycles)"
        return self.state.value

    def _set_state(self, state: DriveState) -> None:
        if state is not self.state:
            self.state = state
            self.revision += 1

    # ---- commands -------------------------------------------------------------------------
    def receive(self, stamp_cycle: int, value: float, source: Hashable = "", label: str | None = None) -> Verdict:
        """Register a command for cycle ``stamp_cycle`` from ``source`` (see the module docstring);
        ``label`` names the source in messages (default: ``str(source)``)."""
        c = self.counters
        name = (str(source) if label is None else label) or "unnamed source"
        if not math.isfinite(value):
            if self.faulted:
                c.commands_while_fault += 1
                return Verdict.FAULT
            self.trip(FaultReason.NON_FINITE_COMMAND, f"{value!r} from {name} for cycle {stamp_cycle}", name)
            if stamp_cycle == self.cycle:
                self._window_answered = True
            return Verdict.FAULT
        if stamp_cycle > self.cycle:
            c.future_commands += 1
            return Verdict.FUTURE
        previous = self._answered_by.get(stamp_cycle)
        if previous is not None:
            if previous[0] == source:
                c.duplicate_commands += 1
                return Verdict.DUPLICATE
            if not self.faulted:
                prev_name = previous[1] or "unnamed source"
                same = " (two endpoints with the same name)" if prev_name == name else ""
                self.trip(FaultReason.TWO_SOURCES, f"{prev_name} and {name} both commanded cycle {stamp_cycle}{same}",
                          name)
            else:
                c.commands_while_fault += 1
            return Verdict.FAULT
        age = self.cycle - stamp_cycle
        if age > 0:
            c.late_commands += 1
            if age > self.max_command_age_cycles or stamp_cycle < self._window_stamp:
                return Verdict.LATE
        # A different source with a *newer* stamp than the window's command is a handover, not a
        # second source (real time: the outgoing controller's last command, for k-1, came late,
        # in the window of k, where the incoming controller's first command for k arrives too).
        # Two controllers that both drive answer the same states, which the check above catches.
        self._answered_by[stamp_cycle] = (source, name)
        if stamp_cycle == self.cycle:
            self._window_answered = True
        if self.faulted:
            c.commands_while_fault += 1
            return Verdict.ACCEPTED
        c.accepted_commands += 1
        self._window_value = float(value)
        self._window_stamp = stamp_cycle
        if self.state is DriveState.DISABLED and self._auto_enable_armed:
            self._enable()
        return Verdict.ACCEPTED

    def reject(self) -> None:
        """Count a malformed command (the caller could not even read a velocity from it)."""
        self.counters.malformed_commands += 1

    def advance(self) -> float:
        """Close the current window; return the velocity command applied over it [rad/s]."""
        if self._window_stamp >= 0:
            self._held_value = self._window_value
            self._consecutive_missed = 0
            self.quick_stopping = False
        elif self.enabled:
            self.counters.missed_cycles += 1
            self._consecutive_missed += 1
            if self._consecutive_missed >= self.params.watchdog_cycles:
                self.trip(FaultReason.WATCHDOG, f"no command for {self._consecutive_missed} cycles")
            elif self.quick_stop_step_rad_s is not None and \
                    self._consecutive_missed > self.max_command_age_cycles:
                # Quick stop (module docstring): the stale command is no longer held.
                if not self.quick_stopping:
                    self.quick_stopping = True
                    self.counters.quick_stops += 1
                    self.revision += 1
                v, step = self._held_value, self.quick_stop_step_rad_s
                self._held_value = 0.0 if abs(v) <= step else v - math.copysign(step, v)
        applied = self._held_value if self.enabled else 0.0
        self.cycle += 1
        self._window_stamp = -1
        self._window_answered = False
        # Stamps older than the acceptance horizon can only be LATE now: forget who answered them.
        # Keys are added for stamps >= cycle - age only, so popping one per cycle removes them all.
        self._answered_by.pop(self.cycle - self.max_command_age_cycles - 3, None)
        return applied

    def update_params(self, params: DriveParams) -> None:
        """New supervision parameters at run time (``ros2 param set /plant drive.*``)."""
        if params.auto_enable and not self.params.auto_enable:
            self._auto_enable_armed = True
        elif not params.auto_enable:
            self._auto_enable_armed = False
        self.params = params

    # ---- control word ---------------------------------------------------------------------
    def _enable(self) -> None:
        self.counters.enables += 1
        self._consecutive_missed = 0
        self._held_value = 0.0
        self.quick_stopping = False
        self._set_state(DriveState.ENABLED)

    def enable(self) -> tuple[bool, str]:
        """Switch on (the enable service with data=true). Refused in FAULT: reset the fault first."""
        if self.faulted:
            return False, f"drive is in fault ({self.fault_reason.value}); call reset_fault first"
        if not self.enabled:
            self._enable()
        return True, "drive enabled"

    def disable(self) -> tuple[bool, str]:
        """Switch off; ``auto_enable`` stays disarmed until the next enable() or reset_fault()."""
        self._auto_enable_armed = False
        if self.faulted:
            return True, "drive is in fault; it stays in fault until reset_fault"
        self.quick_stopping = False
        self._set_state(DriveState.DISABLED)
        return True, "drive disabled"

    def trip(self, reason: FaultReason, detail: str = "", source: str = "") -> None:
        """Enter FAULT (first reason wins until reset). The node uses it for its wall-clock watchdog.
        ``source`` names the command source that caused it ("" = none, e.g. the watchdog)."""
        if self.faulted:
            return
        self.fault_source = source
        self.quick_stopping = False
        self.counters.faults += 1
        if reason is FaultReason.WATCHDOG:
            self.counters.watchdog_trips += 1
        self.fault_reason = reason
        self.fault_detail = detail
        self.fault_cycle = self.cycle
        self._held_value = 0.0
        self._set_state(DriveState.FAULT)

    def reset_fault(self) -> tuple[bool, str]:
        """Clear a fault. The drive comes back DISABLED; ``auto_enable`` re-arms, so the next valid
        command enables it again."""
        if not self.faulted:
            return True, f"no fault to reset (drive {self.state.value})"
        reason = self.fault_reason.value
        self.fault_reason = FaultReason.NONE
        self.fault_detail = ""
        self.fault_source = ""
        self._consecutive_missed = 0
        self._held_value = 0.0
        self._auto_enable_armed = self.params.auto_enable
        # A command that arrived for the current cycle while in fault was not applied: the cycle
        # needs a fresh one (the same controller answering again is then no duplicate).
        self._answered_by.pop(self.cycle, None)
        self._window_answered = False
        self._window_stamp = -1
        self._set_state(DriveState.DISABLED)
        return True, f"fault '{reason}' cleared; drive disabled" + (" (auto_enable armed)"
                                                                    if self._auto_enable_armed else "")
