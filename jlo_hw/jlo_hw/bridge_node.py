"""``ros2 run jlo_hw ads_bridge``: to the graph it *is* the plant, backed by a TwinCAT PLC over ADS.

The ADS backend of the device shell (:class:`jlo_device.shell.DeviceNode`): the same drive
supervision, command arbitration by publisher GID, ``jlo/drive/enable`` and
``jlo/drive/reset_fault``, realtime pacing, ``jlo/drive/status`` and ``diagnostics`` as the
simulated plant, and ``jlo/state`` with the same layout and stamps (cycle k at k * period). It
does not publish what only a simulator knows (``jlo/plant/internals``, the true gait phase,
``/clock``): :data:`jlo_msgs_py.topics.SIM_ONLY`.

Every cycle: at the cycle's deadline (:meth:`AdsBridgeNode.step`) the drive closes its window
and the bridge reads the PLC's state in **one ADS sum-read** and publishes it as ``jlo/state`` of
the new cycle (and, as ``jlo/device/cycle``, which PLC cycle that state is and the setpoint the
PLC's drive held while it was reached: the bridge's clock is not the PLC's, so a PLC cycle may be
read twice or not at all, counted in the diagnostics). The command is written in **one ADS
sum-write** (the command clamped to the contract's velocity limit, the cycle's heartbeat count,
the enable bit, the reset pulse) **as soon as the controller's answer arrives**
(:meth:`AdsBridgeNode._on_window_command`, the device shell's hook for a command the drive accepted
for its window): the PLC applies it at its next task cycle, so with the bridge's deadline just
after a PLC cycle the command for state k shows in state k + 1, as on the simulated plant. A
command that arrives too late in the realtime loop's cycle to reach the PLC before the PLC cycle
ahead of the next deadline (:meth:`AdsBridgeNode._arrival_cutoff_ns`) is left to that deadline,
after its read: it reaches the same PLC cycle either way, and the next read is not held up
(``arrivals_deferred`` in the diagnostics). The deadline writes only when no command of the
closed window was written (the drive's held command or its quick stop, 0 while disabled or in
fault, a command left to the deadline), when the drive stopped at the deadline (a fault the PLC
reports, the watchdog), or for a reset pulse not yet out: two ADS transactions per
cycle in the normal case, and the heartbeat advances once per bridge cycle either way. A command
that faults the drive (non-finite, a second source) or a disable writes zero at once.

Safety: the drive starts disabled and the bridge writes zero; only a ``jlo/drive/enable`` call
enables it (``drive.auto_enable`` is refused). A non-finite command faults the drive. A fault the
PLC reports, or its cycle counter standing still for ``ads.plc_heartbeat_timeout_s``, faults the
drive. ``ads.link_fault_cycles`` consecutive cycles with a failed ADS request fault it
(``link``, logged once at ERROR); the bridge then reconnects with a doubling backoff, logs the
reconnection at INFO, and the drive stays in fault (writing zero, disabled) until
``jlo/drive/reset_fault``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from jlo_device.drive import DriveState, FaultReason
from jlo_device.qos import qos_profile
from jlo_device.realtime import _Window
from jlo_device.shell import DeviceNode
from jlo_msgs_py.config import field_docs
from jlo_msgs_py.ros_params import NODE_KWARGS, declare_schema, schema_names, take_overrides
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from jlo_msgs_py import convert, topics

from .ads_link import AdsLink, LinkError, PlcState, SymbolError
from .bridge_params import NODE_NAME, BridgeParams, load_bridge_params
from .plc_counter import PlcCounter
from .plc_logic import FAULT_NAMES
from .plc_phase import PhaseLock, boundary_interval
from .symbol_map import load_symbol_map


class AdsBridgeNode(DeviceNode):
    """See the module docstring. Raises ParameterError (bad parameter or symbol map) or LinkError
    (PLC unreachable, wrong AMS Net ID, a symbol missing or of the wrong type) at construction."""

    device_id = "jlo_hw"
    device_role = "ads_bridge"

    def __init__(self, *, node_name: str = NODE_NAME, context: Any = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Any] | None = None, namespace: str | None = None) -> None:
        super().__init__(node_name, context=context, cli_args=cli_args, namespace=namespace,
                         parameter_overrides=parameter_overrides, **NODE_KWARGS)
        self.link: AdsLink | None = None
        try:
            self._configure(cli_args)
        except BaseException:
            if self.link is not None:
                self.link.close()
            self.destroy_node()
            raise

    def _configure(self, cli_args: list[str] | None) -> None:
        known = schema_names(BridgeParams)
        overrides = take_overrides(self, known, cli_args=cli_args)
        self.params: BridgeParams = load_bridge_params(overrides, node_name=None)
        p = self.params
        self.node_params = p.node
        for obj, prefix in ((p.ads, "ads."), (p.node, "node."), (p.limits, "limits."), (p.drive, "drive.")):
            declare_schema(self, obj, prefix, read_only=True, docs=field_docs(type(obj)))
        symbols = load_symbol_map(p.ads.symbol_map_file or None)
        self.link = AdsLink(p.ads.ams_net_id, p.ads.ip_address, p.ads.tcp_port, p.ads.ams_port, symbols,
                            p.ads.request_timeout_s)
        self._open_link(p.ads.connect_timeout_s)  # LinkError: one line, the caller exits 2
        period_ns = p.node.period_ns
        self._setup_device(p.drive, period_ns=period_ns, realtime=True,
                           max_command_age_cycles=p.node.realtime_max_command_age_cycles,
                           quick_stop_step_rad_s=p.limits.acceleration_rad_s2 * period_ns * 1e-9,
                           diagnostics_period_s=p.node.diagnostics_period_s)
        self._pub_state = self.create_publisher(JointState, topics.STATE, qos_profile(topics.PLANT_CYCLE_QOS))
        self._state_msg = JointState()
        self._state_msg.name = list(topics.STATE_JOINT_NAMES)
        self._pub_device = self.create_publisher(Float64MultiArray, topics.DEVICE_CYCLE,
                                                 qos_profile(topics.PLANT_CYCLE_QOS))
        self._device_msg = Float64MultiArray()
        n_fields = len(topics.DEVICE_CYCLE_FIELDS)
        self._device_msg.layout.dim = [MultiArrayDimension(label=",".join(topics.DEVICE_CYCLE_FIELDS),
                                                           size=n_fields, stride=n_fields)]
        # the PLC's cycle counter, unwrapped, and how the bridge's reads fell on the PLC's cycles
        self.plc_counter = PlcCounter(self.link.cycle_modulus)
        self._meas = np.zeros(6)
        self.cycle = 0
        self.heartbeat = 0
        self._reset_pulse = False
        self._reset_cycle = -1  # the bridge cycle the reset pulse was first written in
        # the writes: the drive window whose command was written on its arrival, what was written
        self._written_window = -1
        self._written_value = 0.0
        self._previous_value = 0.0
        self._written_enable = False
        self._check: tuple[float, float, int] | None = None  # (written, before it, when) for the next read
        self._deadline_ns = time.monotonic_ns()
        self.arrival_writes = 0
        self.arrivals_deferred = 0  # commands that came too late in their cycle: written at the deadline
        self.arrival_write_failures = 0  # writes on arrival that failed (left to the deadline)
        self._arrival_failed = False  # since the last cycle whose requests all succeeded
        self._write_ns = 0.0  # a running mean of one sum-write [ns], from the start-up write on
        self.deadline_writes = 0
        self.applied_next_cycle = 0  # fresh commands the next state was reached with
        self.applied_cycle_later = 0  # ... a PLC cycle later
        self.applied_undecided = 0
        self.command_on_plc = _Window()  # a fresh command's write done - its window's deadline [ns]
        self.phase = PhaseLock(period_ns, int(round(p.ads.read_phase_s * 1e9)),
                               int(round(p.ads.phase_step_s * 1e9)), locked=p.ads.phase_lock)
        self._read_sent_ns = 0  # the last sum-read: sent, answered (CLOCK_MONOTONIC)
        self._read_answered_ns = 0
        self._due_ns = 0  # the realtime loop's deadline of the current cycle (CLOCK_MONOTONIC)
        self._prev_read_late_ns = 0  # the read before it: answered - its deadline
        self.last_state: PlcState | None = None
        self._plc_cycle = -1
        self._plc_cycle_since_ns = time.monotonic_ns()
        # link supervision
        self.link_failures = 0  # consecutive cycles with a failed request
        self.link_losses = 0
        self.reconnects = 0
        self.clamped_commands = 0
        self.link_up = True
        self._backoff_s = p.ads.reconnect_backoff_s
        self._next_attempt_ns = 0
        self._executor: Any = None
        self.cycle_cost = _Window()  # step(): the two ADS transactions and the publish [ns]
        self.read_cost = _Window()  # the sum-read alone [ns]
        self.write_cost = _Window()  # the sum-write alone [ns]
        # Start: disabled, zero written, the state of cycle 0 published.
        t0 = time.perf_counter_ns()
        self.link.write_command(0.0, self.heartbeat, False, False)
        self._write_ns = float(time.perf_counter_ns() - t0)
        self._read_and_publish()
        self._publish_device_cycle()
        self._publish_drive_status()
        self.get_logger().info(
            f"ads_bridge ready: PLC {self.link.where}, {p.node.control_rate_hz:g} Hz, symbol map "
            f"{p.ads.symbol_map_file or 'default'}; drive {self.drive.describe()} (enable with jlo/drive/enable)")

    def _open_link(self, timeout_s: float) -> None:
        """Open the link, retrying a PLC that does not answer (yet) for ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.link.open()  # type: ignore[union-attr]
                return
            except SymbolError:
                raise
            except LinkError:
                if time.monotonic() >= deadline or not self.context.ok():
                    raise
                time.sleep(0.1)

    # ---- the device shell's backend -------------------------------------------------------
    @property
    def device_cycle(self) -> int:
        return self.cycle

    @property
    def device_stamp_ns(self) -> int:
        return self.cycle * self.period_ns

    def step(self) -> None:
        """One cycle, at its deadline: close the drive's window, read the PLC (one sum-read) and
        publish the new cycle's state; write the command (one sum-write) only if no command of the
        closed window was written on its arrival (:meth:`_on_window_command`), or the drive stopped
        at this deadline (a fault the PLC reports, the watchdog), or a reset pulse is not out yet."""
        t0 = time.perf_counter_ns()
        closed = self.drive.cycle
        u = self.drive.advance()
        written = self._written_window == closed
        check, self._check = (self._check if written else None), None
        self.cycle += 1
        self.heartbeat = (self.heartbeat + 1) & 0xFFFFFFFF
        now = time.monotonic_ns()
        # the cycle's deadline (the realtime loop's; a step called by hand: now)
        self._deadline_ns = self._due_ns if 0 < self._due_ns <= now else now
        self._due_ns = 0  # until the loop sets the next one (:meth:`_next_deadline`)
        if self.link_up:
            try:
                read_twice = self.plc_counter.read_twice
                self._read_and_publish()
                late = self._read_answered_ns - self._deadline_ns
                if self.plc_counter.read_twice != read_twice \
                        and max(late, self._prev_read_late_ns) < self.period_ns // 2:
                    self.phase.read_before_boundary()  # both reads on time: this one came before the boundary
                self._prev_read_late_ns = late
                if check is not None:
                    self._count_applied(*check)
                if not written or self._written_enable != self.drive.enabled \
                        or (self._reset_pulse and self._reset_cycle < 0):
                    self._write(u)
                    self.deadline_writes += 1
                self._publish_device_cycle()  # after the write: off the command's way to the PLC
                self.link_failures = 0
                self._arrival_failed = False
            except LinkError as exc:
                self._link_failed(str(exc))
        else:
            self._try_reconnect()
        if self.drive.revision != self._drive_revision:
            self._sync_drive()
        self.cycle_cost.record(time.perf_counter_ns() - t0)
        if self._executor is not None:
            self._executor.spin_once(timeout_sec=0.0)
        mc = self.node_params.max_cycles
        if mc and self.cycle >= mc:
            self.finished = True

    def _write(self, u: float) -> None:
        """One ADS sum-write: ``u`` clamped to the contract's velocity limit while the drive is
        enabled, else 0; the cycle's heartbeat, the enable bit, the reset pulse. Raises LinkError."""
        enabled = self.drive.enabled
        limit = self.params.limits.velocity_rad_s
        if abs(u) > limit:
            u = math.copysign(limit, u)
            self.clamped_commands += 1
        v = u if enabled else 0.0
        if self._reset_pulse and 0 <= self._reset_cycle < self.cycle:
            self._reset_pulse = False  # out for a whole bridge cycle: the PLC has seen its rising edge
        t1 = time.perf_counter_ns()
        self.link.write_command(v, self.heartbeat, enabled, self._reset_pulse)  # type: ignore[union-attr]
        took = time.perf_counter_ns() - t1
        self.write_cost.record(took)
        self._write_ns += (took - self._write_ns) / 64.0  # a running estimate of one write
        if self._reset_pulse and self._reset_cycle < 0:
            self._reset_cycle = self.cycle
        self._previous_value, self._written_value, self._written_enable = self._written_value, v, enabled

    def _on_window_command(self, stamp_cycle: int, value: float) -> None:
        """The device shell's hook: a command became the drive's command of the open window. It is
        written to the PLC now (the PLC applies it at its next task cycle), not at the deadline."""
        if not self.link_up:
            return
        if self._arrival_failed:
            # A write on arrival failed since the last cycle whose requests all succeeded: the
            # deadline writes (and its failures count for the link), so that a PLC that stopped
            # answering costs one request timeout per cycle, not two.
            self._written_window = -1
            return
        if self._due_ns and time.monotonic_ns() > self._arrival_cutoff_ns():
            # Too late in the cycle: written at the next deadline, after its read (the drive's
            # window command, :meth:`step`), which reaches the same PLC cycle without holding up
            # that read. A command of this window written earlier does not count as its write.
            self._written_window = -1
            self.arrivals_deferred += 1
            return
        try:
            self._write(value)
        except LinkError:
            # not written: the deadline writes it, and counts a failed cycle if that fails too
            self._written_window = -1
            self._arrival_failed = True
            self.arrival_write_failures += 1
            return
        self._written_window = self.drive.cycle
        self.arrival_writes += 1
        if stamp_cycle == self.drive.cycle and self._written_enable:
            # the newest state's answer: the state read at the next deadline shows whether the PLC applied it
            after = time.monotonic_ns() - self._deadline_ns
            self._check = (self._written_value, self._previous_value, after)
            self.command_on_plc.record(after)

    def _arrival_cutoff_ns(self) -> int:
        """The latest start of a write on arrival [ns, CLOCK_MONOTONIC]: one write (its running
        mean) before the PLC's cycle boundary before the next deadline (phase-locked: the
        deadline less ``read_phase_ns``), else before the next deadline itself. A write started
        later would reach the PLC after that boundary (applied a PLC cycle later, as the
        deadline's write is) and could hold up the next read."""
        cutoff = self._due_ns - int(self._write_ns)
        if self.phase.locked and self.phase.boundary_ns is not None:
            cutoff -= self.phase.read_phase_ns
        return cutoff

    def _count_applied(self, value: float, previous: float, written_after_ns: int) -> None:
        """The state just read was reached with the setpoint ``value`` (written on arrival in the
        closed window: applied at the PLC cycle before this read, as on the simulated plant) or with
        ``previous`` (applied a PLC cycle later); undecided if both are equal or the PLC's drive
        changed it (its quick stop, an endstop)."""
        sp = self.last_state.setpoint  # type: ignore[union-attr]
        if value == previous:
            self.applied_undecided += 1
        elif sp == value:
            self.applied_next_cycle += 1
        elif sp == previous:
            self.applied_cycle_later += 1
            self.phase.applied_late(written_after_ns)
        else:
            self.applied_undecided += 1

    def _on_answered(self) -> None:
        self._write_zero_if_stopped()  # a non-finite command, a second source: the PLC stops at its next cycle

    def _after_enable(self) -> None:
        self._write_zero_if_stopped()

    def _write_zero_if_stopped(self) -> None:
        if self.link_up and self._written_enable and not self.drive.enabled:
            try:
                self._write(0.0)
            except LinkError:
                pass  # the deadline writes it again

    def spin_realtime(self, executor: Any, until: Any = None) -> None:
        """The device shell's realtime loop; the bridge also hands the executor one turn per cycle
        right after its two ADS transactions (:meth:`step`): a cycle whose transactions took longer
        than the period would otherwise leave no time for commands and service calls."""
        self._executor = executor
        try:
            self._probe_phase()
            super().spin_realtime(executor, until)
        finally:
            self._executor = None
            self._due_ns = 0  # steps called by hand from now on: no deadline to keep

    def _next_deadline(self, deadline_ns: int) -> int:
        self._due_ns = self.phase.next_deadline(deadline_ns)
        return self._due_ns

    def _probe_phase(self) -> None:
        """Measure the PLC's cycle boundary (:mod:`jlo_hw.plc_phase`) with back-to-back sum-reads
        for ``ads.phase_probe_s``, before the loop (the drive not enabled). After a reconnect the lock
        keeps its estimate and corrects it by its events (a PLC restarted on another phase)."""
        if not self.link_up or self.drive.enabled:
            return
        samples = []
        end = time.monotonic_ns() + int(self.params.ads.phase_probe_s * 1e9)
        try:
            while time.monotonic_ns() < end:
                t0 = time.monotonic_ns()
                c = self.link.read_state().cycle  # type: ignore[union-attr]
                samples.append((t0, time.monotonic_ns(), int(c)))
        except LinkError:
            return  # the loop's own reads find out
        modulus = self.link.cycle_modulus  # type: ignore[union-attr]
        advance = (samples[-1][2] - samples[0][2]) % modulus
        span = samples[-1][0] - samples[0][0]
        if advance < 5 or abs(span / advance - self.period_ns) > 0.1 * self.period_ns:
            self.get_logger().warning(
                f"phase lock off: the PLC's counter advanced {advance} in {span * 1e-6:.1f} ms of reads, not "
                f"once per {self.period_ns * 1e-6:g} ms (the lock needs the PLC's task cycle = the bridge's period)")
            self.phase.boundary_ns = None
            return
        b = boundary_interval(samples, self.period_ns, modulus)
        self.phase.start(b)
        self.get_logger().info(f"PLC cycle boundary measured from {len(samples)} reads to within "
                               f"{b.width_ns * 1e-3:.0f} us; phase lock "
                               + (f"on: the bridge reads {self.phase.read_phase_ns * 1e-3:.0f} us after it"
                                  if self.phase.locked else "off (ads.phase_lock false): measured only"))

    def _read_and_publish(self) -> None:
        t0 = time.monotonic_ns()
        s = self.link.read_state()  # type: ignore[union-attr]
        self._read_sent_ns, self._read_answered_ns = t0, time.monotonic_ns()
        self.read_cost.record(self._read_answered_ns - t0)
        self.last_state = s
        m = self._meas
        m[0], m[1], m[2], m[3], m[4], m[5] = (s.motor_position, s.ankle_position, s.motor_velocity,
                                              s.ankle_velocity, s.motor_torque, s.spring_torque)
        self._pub_state.publish(convert.state_to_msg(self.cycle * self.period_ns, m, self._state_msg))
        self._note_sent(self.cycle)
        self.plc_counter.update(s.cycle)
        now = time.monotonic_ns()
        if s.cycle != self._plc_cycle:
            self._plc_cycle, self._plc_cycle_since_ns = s.cycle, now
        elif (now - self._plc_cycle_since_ns) * 1e-9 > self.params.ads.plc_heartbeat_timeout_s \
                and not self.drive.faulted:
            self.drive.trip(FaultReason.DEVICE, f"the PLC's cycle counter stood at {s.cycle} for more than "
                                                f"{self.params.ads.plc_heartbeat_timeout_s} s (PLC task stopped?)")
        if s.fault and not self.drive.faulted and self.drive.state is not DriveState.DISABLED:
            self.drive.trip(FaultReason.DEVICE, f"the PLC reports fault {s.fault_code} "
                                                f"({FAULT_NAMES.get(s.fault_code, 'unknown')})")

    def _publish_device_cycle(self) -> None:
        """``jlo/device/cycle`` of the state just read: the PLC's cycle, its setpoint and since when."""
        s = self.last_state
        assert s is not None and self.link is not None
        since = self.plc_counter.count - (int(s.cycle) - int(s.setpoint_cycle)) % self.link.cycle_modulus
        self._device_msg.data = [float(self.cycle), float(self.plc_counter.count), s.setpoint, float(since)]
        self._pub_device.publish(self._device_msg)

    # ---- link supervision -----------------------------------------------------------------
    def _link_failed(self, detail: str) -> None:
        self.link_failures += 1
        if self.link_failures < self.params.ads.link_fault_cycles:
            return
        self.link_up = False
        self.link_losses += 1
        self.drive.trip(FaultReason.LINK, f"{self.link_failures} cycles without an answer: {detail}")
        self.link.close()  # type: ignore[union-attr]
        self._backoff_s = self.params.ads.reconnect_backoff_s
        self._next_attempt_ns = time.monotonic_ns() + int(self._backoff_s * 1e9)

    def _try_reconnect(self) -> None:
        now = time.monotonic_ns()
        if now < self._next_attempt_ns:
            return
        try:
            self.link.open()  # type: ignore[union-attr]
            self.link.write_command(0.0, self.heartbeat, False, False)  # type: ignore[union-attr]
            self._written_value, self._written_enable = 0.0, False
        except LinkError:
            self.link.close()  # type: ignore[union-attr]
            self._backoff_s = min(2.0 * self._backoff_s, self.params.ads.reconnect_backoff_max_s)
            self._next_attempt_ns = now + int(self._backoff_s * 1e9)
            return
        self.link_up = True
        self.link_failures = 0
        self.reconnects += 1
        self._plc_cycle = -1
        self.get_logger().info(f"reconnected to the PLC at {self.link.where}; the drive stays in fault "  # type: ignore
                               "until jlo/drive/reset_fault")

    def _after_reset_fault(self) -> None:
        self._reset_pulse = True  # the PLC's fault is cleared by the rising edge of the next write
        self._reset_cycle = -1

    def _device_values(self) -> dict[str, Any]:
        p50, p99, cmax = self.cycle_cost.summary_us()
        r50, r99, rmax = self.read_cost.summary_us()
        w50, w99, wmax = self.write_cost.summary_us()
        o50, o99, _omax = self.command_on_plc.summary_us()
        s = self.last_state
        return {"device_time_s": f"{self.device_stamp_ns * 1e-9:.6f}",
                "plc": self.link.where if self.link is not None else "",
                "link_up": self.link_up,
                "link_losses": self.link_losses,
                "reconnects": self.reconnects,
                "ads_requests": self.link.requests if self.link is not None else 0,
                "clamped_commands": self.clamped_commands,
                "arrival_writes": self.arrival_writes, "deadline_writes": self.deadline_writes,
                "arrivals_deferred": self.arrivals_deferred,
                "arrival_write_failures": self.arrival_write_failures,
                "commands_applied_next_plc_cycle": self.applied_next_cycle,
                "commands_applied_a_plc_cycle_later": self.applied_cycle_later,
                "commands_applied_undecided": self.applied_undecided,
                "command_on_plc_p50_us": f"{o50:.1f}", "command_on_plc_p99_us": f"{o99:.1f}",
                "phase_lock": self.phase.locked and self.phase.boundary_ns is not None,
                "plc_phase_us": f"{self.phase.phase_ns * 1e-3:.1f}",
                "plc_phase_at_start_us": f"{self.phase.measured_phase_ns * 1e-3:.1f}",
                "plc_boundary_uncertainty_us": f"{self.phase.uncertainty_ns * 1e-3:.1f}",
                "phase_moved_later": self.phase.moved_later, "phase_moved_earlier": self.phase.moved_earlier,
                "plc_cycle": s.cycle if s is not None else -1,
                "plc_cycles_read_twice": self.plc_counter.read_twice,
                "plc_cycles_skipped": self.plc_counter.skipped,
                "plc_cycle_gaps": self.plc_counter.gaps,
                "plc_counter_resets": self.plc_counter.resets,
                "plc_enabled": s.enabled if s is not None else False,
                "plc_quick_stop": s.quick_stop if s is not None else False,
                "cycle_cost_p50_us": f"{p50:.1f}", "cycle_cost_p99_us": f"{p99:.1f}",
                "cycle_cost_max_us": f"{cmax:.1f}",
                "ads_read_p50_us": f"{r50:.1f}", "ads_read_p99_us": f"{r99:.1f}", "ads_read_max_us": f"{rmax:.1f}",
                "ads_write_p50_us": f"{w50:.1f}", "ads_write_p99_us": f"{w99:.1f}",
                "ads_write_max_us": f"{wmax:.1f}"}

    def _device_summary(self) -> tuple[int, str]:
        return (0 if self.link_up else 1), ("link up" if self.link_up else "link DOWN")

    def destroy_node(self) -> None:
        if self.link is not None and self.link.is_open:
            try:
                self.link.write_command(0.0, self.heartbeat + 1, False, False)  # leave the PLC disabled at zero
            except LinkError:
                pass
            self.link.close()
        super().destroy_node()
