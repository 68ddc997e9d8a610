"""The device's status: jlo/drive/status and diagnostics (real-time factor, jitter, command
counters, and the backend's own values: the plant's limit hits, the bridge's link), and the
logging of drive faults. A part of :class:`jlo_device.shell.DeviceNode` (a mixin over the node's
drive and statistics)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import fields
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from jlo_msgs_py import convert


class StatusMixin:
    """Drive status and diagnostics, mixed into :class:`jlo_device.shell.DeviceNode`."""

    def _device_values(self) -> dict[str, Any]:
        """The backend's own diagnostic values (after the command counters)."""
        return {}

    def _device_summary(self) -> tuple[int, str]:
        """(events that make the status WARN, their text in the message), e.g. the plant's limit hits."""
        return 0, ""

    def _drive_level(self) -> bytes:
        if self.drive.faulted:
            return DiagnosticStatus.ERROR
        return DiagnosticStatus.OK if self.drive.enabled else DiagnosticStatus.WARN

    def drive_status(self) -> DiagnosticStatus:
        d = self.drive
        return DiagnosticStatus(
            level=self._drive_level(), name=f"{self.device_id}/drive", hardware_id=self.device_id,
            message=d.describe(),
            values=[KeyValue(key="state", value=d.state.value),
                    KeyValue(key="fault_reason", value=d.fault_reason.value),
                    KeyValue(key="fault_detail", value=d.fault_detail),
                    KeyValue(key="cycle", value=str(self.device_cycle)),
                    KeyValue(key="auto_enable", value=str(d.params.auto_enable).lower())])

    def _sync_drive(self) -> None:
        """The drive changed: log a new fault (once, at ERROR) or quick stop, publish the status."""
        d = self.drive
        if d.counters.faults != self._faults_logged:
            self._faults_logged = d.counters.faults
            if d.faulted:
                self.get_logger().error(f"drive fault '{d.fault_reason.value}' at cycle {d.fault_cycle}, source "
                                        f"{d.fault_source or '(none)'}: {d.fault_detail}; the motor is stopped "
                                        "until /jlo/drive/reset_fault")
        if d.quick_stopping:
            self.get_logger().warning(f"quick stop at cycle {d.cycle}: no command for more than "
                                      f"{d.max_command_age_cycles} cycle(s), the setpoint ramps to 0 at the "
                                      "acceleration limit", throttle_duration_sec=1.0)
        self._publish_drive_status()

    def _publish_drive_status(self) -> None:
        self._drive_revision = self.drive.revision
        self._pub_drive.publish(self.drive_status())

    def diagnostics(self) -> DiagnosticArray:
        """The diagnostics message: device status (RTF, jitter, commands, the backend's values) and drive status."""
        jitter, jitter_period = self.jitter_us(), self.start_lateness.take_interval_max_us()
        delay, delay_period = self.command_delay.summary_us(), self.command_delay.take_interval_max_us()
        return self._diagnostics_message(jitter, self.publish_lateness.summary_us(), delay, jitter_period,
                                         delay_period)

    def diagnostics_steps(self) -> Iterator[None]:
        """Publish the diagnostics (and the drive status) in slices of at most ~0.1 ms, one per
        ``next()``: the realtime loop runs one slice per cycle, in the cycle's slack right after its
        step (in one piece the whole took 0.35-0.8 ms, and a command arriving meanwhile waited
        for it, late: 1-2 missed cycles per diagnostics period). A plain loop over it publishes
        at once (the timer's way). Each maximum over the period is taken with its summary (the
        same samples: a cycle between two slices cannot make the period's maximum exceed the
        maximum since start)."""
        jitter, jitter_period = self.jitter_us(), self.start_lateness.take_interval_max_us()
        yield
        latency = self.publish_lateness.summary_us()
        yield
        delay, delay_period = self.command_delay.summary_us(), self.command_delay.take_interval_max_us()
        yield
        msg = self._diagnostics_message(jitter, latency, delay, jitter_period, delay_period)
        yield
        self._pub_diag.publish(msg)
        yield
        self._publish_drive_status()

    def _diagnostics_message(self, jitter: tuple[float, float, float], latency: tuple[float, float, float],
                             delay: tuple[float, float, float], jitter_period_max_us: float,
                             delay_period_max_us: float) -> DiagnosticArray:
        now = time.monotonic_ns()
        wall_s = (now - self._diag_wall_ns) * 1e-9
        cycle = self.device_cycle
        sim_s = (cycle - self._diag_cycle) * self.period_ns * 1e-9
        rtf = sim_s / wall_s if wall_s > 0 else math.nan
        self._diag_wall_ns, self._diag_cycle = now, cycle
        cpu = time.process_time_ns()
        cpu_pct = 100.0 * (cpu - self._diag_cpu_ns) * 1e-9 / wall_s if wall_s > 0 else math.nan
        busy_pct = 100.0 * (self._busy_ns - self._diag_busy_ns) * 1e-9 / wall_s if wall_s > 0 else math.nan
        self._diag_cpu_ns, self._diag_busy_ns = cpu, self._busy_ns
        p50, p99, jmax = jitter
        l50, l99, lmax = latency
        d50, d99, dmax = delay
        c = self.drive.counters
        values = {
            "mode": self.node_params.mode,
            "cycle": cycle,
            "real_time_factor": f"{rtf:.3f}",
            "drive_state": self.drive.state.value,
            "fault_reason": self.drive.fault_reason.value,
            "fault_detail": self.drive.fault_detail,
            **{f"commands.{f.name}": getattr(c, f.name) for f in fields(c)},
            **self._device_values(),
            "cpu_percent": f"{cpu_pct:.1f}",
            "jitter_p50_us": f"{p50:.1f}",
            "jitter_p99_us": f"{p99:.1f}",
            "jitter_max_us": f"{jmax:.1f}",
            "jitter_period_max_us": f"{jitter_period_max_us:.1f}",
            "publish_latency_p50_us": f"{l50:.1f}",
            "publish_latency_p99_us": f"{l99:.1f}",
            "publish_latency_max_us": f"{lmax:.1f}",
            "command_delay_p50_us": f"{d50:.1f}",
            "command_delay_p99_us": f"{d99:.1f}",
            "command_delay_max_us": f"{dmax:.1f}",
            "command_delay_period_max_us": f"{delay_period_max_us:.1f}",
            "busy_wait_percent": f"{busy_pct:.1f}",
            "overruns": self.overruns,
            "schedule_resets": self.schedule_resets,
        }
        events, summary = self._device_summary()
        level = DiagnosticStatus.ERROR if self.drive.faulted else (
            DiagnosticStatus.WARN if (events or c.missed_cycles or c.late_commands or self.overruns) else
            DiagnosticStatus.OK)
        device_status = DiagnosticStatus(
            level=level, name=f"{self.device_id}/{self.device_role}", hardware_id=self.device_id,
            message=(f"{self.node_params.mode} cycle {cycle}, rtf {rtf:.2f}, drive {self.drive.describe()}, "
                     f"{summary + ', ' if summary else ''}missed {c.missed_cycles}, late {c.late_commands}"),
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        arr = DiagnosticArray(status=[device_status, self.drive_status()])
        arr.header.stamp = convert.time_from_ns(self.device_stamp_ns)
        return arr

    def publish_diagnostics(self) -> None:
        for _ in self.diagnostics_steps():
            pass

    def publish_diagnostics_if_due(self, now_ns: int, share: float = 1.0) -> bool:
        """Publish the diagnostics when ``share`` of their period has passed since the last ones
        (``now_ns``: CLOCK_MONOTONIC); True if it did. A lock-step device calls it after every
        cycle: with the loop at full speed the diagnostics timer alone fell behind, 2-10 s
        between two calls instead of 1 s (plant + ``pd_star --with-reference`` on the 2-core
        VM, idle CPUs polling), and /diagnostics with it."""
        if now_ns - self._diag_wall_ns < share * self._diag_period_ns:
            return False
        self.publish_diagnostics()
        return True

    def _on_diagnostics_timer(self) -> None:
        # The timer publishes when the cycles do not (a stopped or paced loop); a call less than
        # 90 % of a period after the cycles published leaves it to them (no second message).
        self.publish_diagnostics_if_due(time.monotonic_ns(), 0.9)
