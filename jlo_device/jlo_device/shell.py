"""The device shell: what every node that *is* the plant on the graph does, whatever drives the motor.

Two backends use it: the simulated plant (``jlo_sim.node.PlantNode``, the plant kernel) and the
ADS bridge (``jlo_hw.bridge_node.AdsBridgeNode``, a TwinCAT PLC). Both are a :class:`DeviceNode`:

* the drive supervision (:class:`jlo_device.drive.Drive`: enable/disable, faults, watchdog, quick
  stop) and its status on ``jlo/drive/status`` (on change and with every diagnostics message);
* ``jlo/command`` taken with the publisher's GID (:mod:`jlo_msgs_py.endpoint`), so command sources
  are told apart by endpoint, not by name (two controllers under one name fault ``two_sources``);
* the services ``jlo/drive/enable`` and ``jlo/drive/reset_fault``;
* the realtime pacing (:class:`jlo_device.realtime.RealtimeMixin`: a wall-clock cycle calling
  :meth:`step`) and its timing statistics;
* ``diagnostics`` (:class:`jlo_device.status.StatusMixin`), with the backend's own values added.

A backend implements :meth:`step` (close the drive's window, apply the command, publish the new
cycle), :attr:`device_cycle` / :attr:`device_stamp_ns`, and optionally the hooks
``_on_window_command`` (a command was accepted as the drive's command of its window: the value
:meth:`Drive.advance` applies unless a newer one comes; the ADS bridge writes it to the PLC at
once), ``_on_answered`` (a command answered the current cycle: lock-step stepping), ``_after_enable``,
``_after_reset_fault``, ``_device_values`` and ``_device_summary``. Every drive fault is logged
once, at ERROR, when it happens; its reset at INFO.
"""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from jlo_msgs_py.callbacks import shutdown_safe
from jlo_msgs_py.endpoint import GidSubscription
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from jlo_msgs_py import convert, topics

from .drive import Drive, DriveParams, Verdict
from .qos import qos_profile
from .realtime import RealtimeMixin, _Window
from .status import StatusMixin

SENT_RING = 64  # send times of the last cycles' states (the command delay of late answers)


class DeviceNode(RealtimeMixin, StatusMixin, Node):
    """A node that is the plant on the graph (see the module docstring). Subclasses call
    :meth:`_setup_device` from their constructor, after their parameters are loaded."""

    #: ``hardware_id`` and prefix of the diagnostic status names (``<device_id>/drive``).
    device_id = "jlo_device"
    #: the device status's name is ``<device_id>/<device_role>``.
    device_role = "device"

    def _setup_device(self, drive_params: DriveParams, *, period_ns: int, realtime: bool,
                      max_command_age_cycles: int, quick_stop_step_rad_s: float | None,
                      diagnostics_period_s: float) -> None:
        """The drive, its topics and services, the command subscription and the statistics."""
        self.period_ns = period_ns
        self.drive = Drive(drive_params, max_command_age_cycles=max_command_age_cycles,
                           quick_stop_step_rad_s=quick_stop_step_rad_s)
        self._realtime = realtime
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        cq = qos_profile(topics.CYCLE_QOS)
        self._pub_drive = self.create_publisher(DiagnosticStatus, topics.DRIVE_STATUS,
                                                qos_profile(topics.LATCHED_QOS))
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, cq)
        ctx = self.context  # every callback is quiet once Ctrl-C shut the context down (shutdown_safe)
        # The command subscription hands the publisher's GID with each message.
        self._sub_cmd = GidSubscription(self, JointState, topics.COMMAND, cq, shutdown_safe(ctx, self._on_command_raw))
        self.create_service(SetBool, topics.SRV_DRIVE_ENABLE, self._on_enable)
        self.create_service(Trigger, topics.SRV_DRIVE_RESET_FAULT, self._on_reset_fault)
        # Realtime statistics (see spin_realtime), over the last STATS_WINDOW cycles.
        self.overruns = 0
        self.schedule_resets = 0
        self.start_lateness = _Window()  # cycle start (step() begins) - its deadline
        self.publish_lateness = _Window()  # jlo/state of the new cycle sent - the deadline
        self.command_delay = _Window()  # jlo/command k processed - jlo/state k sent
        self._sent_ns = [0] * SENT_RING  # when jlo/state of cycle k was sent, at k % SENT_RING
        self._delay_cycle = -1  # newest cycle whose command delay was recorded
        self._busy_ns = 0  # spent polling the clock (realtime)
        self._diag_busy_ns = 0
        self._diag_cpu_ns = time.process_time_ns()
        self._drive_revision = -1
        self._faults_logged = 0  # drive.counters.faults already logged (each fault once, at ERROR)
        self._diag_wall_ns = time.monotonic_ns()
        self._diag_cycle = 0
        self._last_send_ns = time.monotonic_ns()
        self._gated = False  # a backend may hold its first cycle back (the plant's start_after_subscribers)
        self.finished = False
        self._diag_period_ns = int(diagnostics_period_s * 1e9)
        self._diag_timer = self.create_timer(diagnostics_period_s, shutdown_safe(ctx, self._on_diagnostics_timer),
                                             clock=self._steady)

    # ---- what a backend provides ----------------------------------------------------------
    @property
    def device_cycle(self) -> int:
        """The cycle whose state was published last."""
        raise NotImplementedError

    @property
    def device_stamp_ns(self) -> int:
        """The stamp of that state [ns]."""
        raise NotImplementedError

    def step(self) -> None:
        """Close the drive's window, apply the command, publish the next cycle."""
        raise NotImplementedError

    def _on_window_command(self, stamp_cycle: int, value: float) -> None:
        """A command for ``stamp_cycle`` was accepted as the window's command (the drive is not in
        fault; it may be disabled): what :meth:`Drive.advance` applies at the window's end unless a
        newer command comes first. Called before the drive status is published."""

    def _on_answered(self) -> None:
        """A command (valid or not) answered the current cycle."""

    def _after_enable(self) -> None:
        """The enable service ran."""

    def _after_reset_fault(self) -> None:
        """The reset_fault service ran."""

    def _note_sent(self, cycle: int) -> None:
        """Record when jlo/state of ``cycle`` went out (the command delay is measured from it)."""
        self._last_send_ns = time.monotonic_ns()
        self._sent_ns[cycle % SENT_RING] = self._last_send_ns

    # ---- commands -------------------------------------------------------------------------
    def _on_command_raw(self, raw: bytes, gid: bytes) -> None:
        """A jlo/command as CDR bytes with its publisher's GID (:mod:`jlo_msgs_py.endpoint`): the
        GID identifies the source, ``header.frame_id`` names it."""
        if self._gated:
            return  # cycle 0 is not out yet: nothing can answer it
        try:
            stamp_ns, value, label = convert.command_from_cdr(raw)
        except convert.ContractError:
            self.drive.reject()
            return
        self._on_command(stamp_ns, value, label, gid)

    def _on_command(self, stamp_ns: int, value: float, label: str, source: Any) -> None:
        cycle, rest = divmod(stamp_ns, self.period_ns)
        if rest:  # not a cycle stamp: it cannot answer any published state
            self.drive.reject()
            return
        if self._realtime and self._delay_cycle < cycle <= self.drive.cycle \
                and self.drive.cycle - cycle < SENT_RING:  # the first answer per cycle, late ones too
            self._delay_cycle = cycle
            self.command_delay.record(time.monotonic_ns() - self._sent_ns[cycle % SENT_RING])
        if self.drive.receive(cycle, value, source, label) is Verdict.ACCEPTED and not self.drive.faulted:
            self._on_window_command(cycle, value)
        if self.drive.revision != self._drive_revision:
            self._sync_drive()
        self._on_answered()

    # ---- services -------------------------------------------------------------------------
    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        ok, message = self.drive.enable() if request.data else self.drive.disable()
        response.success, response.message = ok, message
        self._after_enable()
        self._publish_drive_status()
        return response

    def _on_reset_fault(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was_faulted = self.drive.faulted
        ok, message = self.drive.reset_fault()
        response.success, response.message = ok, message
        if was_faulted:
            self.get_logger().info(f"drive fault reset at cycle {self.device_cycle}: {message}")
        self._after_reset_fault()
        self._publish_drive_status()
        return response

    def destroy_node(self) -> None:
        sub = getattr(self, "_sub_cmd", None)
        if sub is not None:
            sub.destroy()
        super().destroy_node()
