"""The PLC side of the contract as executable semantics: what ``FB_JloDrive`` (``plc/FB_JloDrive.st``)
does every PLC cycle, in Python, for the emulator (and as the specification the template follows).

Per PLC cycle, with the command the bridge wrote (velocity, heartbeat counter, enable, reset_fault):

1. ``bResetFault`` (rising edge) clears a fault; the drive then comes back disabled.
2. A non-finite velocity command faults the drive (``FAULT_NON_FINITE``).
3. The heartbeat *advances* when it differs from the previous cycle's (counted while enabled). After
   ``heartbeat_stall_cycles`` cycles without an advance the drive quick-stops: the setpoint ramps
   to 0 at the acceleration limit (Sec. 3.2: 24678 rad/s^2), as the simulated plant's drive does
   for a stale command in realtime mode. After ``watchdog_cycles`` cycles without an advance it
   faults (``FAULT_HEARTBEAT``), as the plant's drive watchdog.
4. Enabled = ``bEnable`` and no fault. Disabled or faulted: setpoint 0 (power stage off).
5. Enabled and the heartbeat alive: the command, clamped to +- the velocity limit (628 rad/s,
   Sec. 5.2) and to the software endstops (no velocity further into an endstop the motor is at or
   beyond, Ch. 3 / Sec. 5.2).

Pure: no rclpy, no pyads; one ``cycle`` call per PLC cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from jlo_model.params import MotorParams
from jlo_msgs_py.config import ParameterError, param

_NOMINAL = MotorParams()

FAULT_NONE = 0
FAULT_HEARTBEAT = 1
FAULT_NON_FINITE = 2
FAULT_NAMES = {FAULT_NONE: "none", FAULT_HEARTBEAT: "heartbeat", FAULT_NON_FINITE: "non_finite_command"}


@dataclass(frozen=True)
class PlcParams:
    """The function block's constants (VAR_INPUT of ``FB_JloDrive``)."""

    cycle_time_s: float = param(0.001, lo=0.0001, hi=0.1, doc="PLC task cycle time [s] (1 ms: the JLO's 1 kHz)")
    heartbeat_stall_cycles: int = param(3, lo=1, hi=100000,
                                        doc="quick stop after this many PLC cycles without a heartbeat advance")
    watchdog_cycles: int = param(100, lo=1, hi=1000000,
                                 doc="fault after this many PLC cycles without a heartbeat advance")
    velocity_limit_rad_s: float = param(_NOMINAL.velocity_limit_rad_s, lo=0.0, lo_open=True,
                                        doc="command clamp [rad/s] (6000 rpm, Sec. 5.2)")
    acceleration_limit_rad_s2: float = param(_NOMINAL.acceleration_limit_rad_s2, lo=0.0, lo_open=True,
                                             doc="quick-stop ramp [rad/s^2] (Sec. 3.2)")
    position_min_rad: float = param(_NOMINAL.position_min_rad, doc="software endstop [rad]")
    position_max_rad: float = param(_NOMINAL.position_max_rad, doc="software endstop [rad]")

    def validate(self) -> None:
        if self.position_min_rad >= self.position_max_rad:
            raise ParameterError(f"parameter 'position_min_rad' = {self.position_min_rad} must be below "
                                 f"'position_max_rad' = {self.position_max_rad}")
        if self.watchdog_cycles < self.heartbeat_stall_cycles:
            raise ParameterError(f"parameter 'watchdog_cycles' = {self.watchdog_cycles} must be at least "
                                 f"'heartbeat_stall_cycles' = {self.heartbeat_stall_cycles}")


class PlcDrive:
    """``FB_JloDrive`` (see the module docstring). Start: disabled, setpoint 0, no fault."""

    def __init__(self, params: PlcParams) -> None:
        self.params = params
        self.enabled = False
        self.fault_code = FAULT_NONE
        self.quick_stop = False
        self.setpoint_rad_s = 0.0
        self.stalled_cycles = 0
        self.quick_stops = 0
        self._last_heartbeat: int | None = None
        self._last_reset = False

    @property
    def faulted(self) -> bool:
        return self.fault_code != FAULT_NONE

    def cycle(self, velocity_rad_s: float, heartbeat: int, enable: bool, reset_fault: bool,
              motor_position_rad: float) -> float:
        """One PLC cycle: returns the velocity setpoint handed to the drive [rad/s]."""
        p = self.params
        if reset_fault and not self._last_reset and self.faulted:
            self.fault_code = FAULT_NONE
            self.stalled_cycles = 0
        self._last_reset = reset_fault
        if heartbeat != self._last_heartbeat or not self.enabled:
            self._last_heartbeat = heartbeat  # counted while enabled only: enabling starts it afresh
            self.stalled_cycles = 0
        else:
            self.stalled_cycles += 1
        if not math.isfinite(velocity_rad_s) and not self.faulted:
            self.fault_code = FAULT_NON_FINITE
        if self.stalled_cycles >= p.watchdog_cycles and self.enabled and not self.faulted:
            self.fault_code = FAULT_HEARTBEAT
        self.enabled = enable and not self.faulted
        if not self.enabled:
            self.quick_stop = False
            self.setpoint_rad_s = 0.0
            return 0.0
        if self.stalled_cycles >= p.heartbeat_stall_cycles:
            if not self.quick_stop:
                self.quick_stop = True
                self.quick_stops += 1
            step = p.acceleration_limit_rad_s2 * p.cycle_time_s
            v = self.setpoint_rad_s
            self.setpoint_rad_s = 0.0 if abs(v) <= step else v - math.copysign(step, v)
            return self.setpoint_rad_s
        self.quick_stop = False
        u = min(max(velocity_rad_s, -p.velocity_limit_rad_s), p.velocity_limit_rad_s)
        if (motor_position_rad >= p.position_max_rad and u > 0.0) or \
                (motor_position_rad <= p.position_min_rad and u < 0.0):
            u = 0.0
        self.setpoint_rad_s = u
        return u
