"""The plant as a ROS 2 node: the simulated backend of the device shell
(:class:`jlo_device.shell.DeviceNode`: drive supervision, command arbitration by publisher GID,
the enable/reset services, realtime pacing, drive status and diagnostics), stepping
:class:`jlo_sim.core.plant.Plant`.

The node translates messages and parameters into calls of those two cores and nothing else: the
physics is ``Plant.step`` (the same call the offline runners make), the command supervision is
``Drive.receive``/``Drive.advance``. So in lock-step the ROS trajectory is bit-identical to
``Plant.step`` driven offline with the same commands.

Modes (``node.mode``):

* ``lockstep`` (default): publish /jlo/state for cycle k, wait for the /jlo/command stamped k,
  step once, publish cycle k+1. The pending state is re-sent every ``lockstep_resend_timeout_s``
  until answered (late-joining controller, lost message). A controller silent for
  ``lockstep_watchdog_timeout_s`` while the drive is enabled trips the drive's watchdog; the plant
  then keeps stepping at the control rate in wall time with the motor stopped ("free-running"),
  so another controller can take over; ``/jlo/drive/reset_fault`` returns to lock-step.
* ``realtime``: a wall-clock cycle at the control rate (:meth:`PlantNode.spin_realtime`); the
  newest command is held (ZOH) for at most ``realtime_max_command_age_cycles``, then the drive
  ramps the setpoint to 0 at the motor's acceleration limit (quick stop); cycle start jitter,
  state publish latency, the controller's command delay, overruns and the CPU cost of the busy
  wait are measured and published.

Command sources are told apart by the publishing endpoint's GID (:mod:`jlo_msgs_py.endpoint`),
not by ``header.frame_id`` (kept for display): two controllers under one name fault
``two_sources``. Every drive fault is logged once, at ERROR, when it happens (reason, cycle,
source); its reset at INFO.

Lossless observation: in lock-step the per-cycle publishers keep their whole history
until every matched reliable subscriber acknowledged it (keep-all; a publish that finds the
history full waits for acknowledgements: back-pressure), so a recorder beside the loop loses
nothing, and ``start_after_subscribers`` holds cycle 0 until /jlo/state has that many matched
subscribers, so a recorder started first records from cycle 0.

Topics, types and QoS are those of :mod:`jlo_msgs_py.topics`; messages are built with
:mod:`jlo_msgs_py.convert`.

Split by idea: the shell's parameters and the params-file split (:mod:`jlo_sim.node_config`); the
device shell's QoS profiles (:mod:`jlo_device.qos`), realtime loop (:mod:`jlo_device.realtime`)
and drive status / diagnostics (:mod:`jlo_device.status`) are shared with the ADS bridge
(``jlo_hw``); their public names stay importable from here.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from jlo_device.drive import DriveParams, DriveState, FaultReason
from jlo_device.qos import qos_profile
from jlo_device.realtime import GC_EVERY_CYCLES, STATS_WINDOW
from jlo_device.shell import DeviceNode
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.backpressure import publish_acked
from jlo_msgs_py.callbacks import shutdown_safe
from jlo_msgs_py.config import ParameterError, field_docs, flatten, load
from jlo_msgs_py.dds_profile import LEASE_S
from jlo_msgs_py.ros_params import NODE_KWARGS, declare_schema, schema_names, take_overrides
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header

from jlo_msgs_py import convert, topics
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant
from jlo_sim.node_config import (
    NODE_GROUPS,
    NODE_NAME,
    NodeParams,
    ShellParams,
    _plain,
    load_config,
    split_parameters,
)

__all__ = ["NODE_NAME", "NODE_GROUPS", "NodeParams", "ShellParams", "split_parameters", "load_config",
           "qos_profile", "STATS_WINDOW", "GC_EVERY_CYCLES", "PlantNode"]

_LIMIT_ITEMS = tuple(topics.LIMIT_BITS.items())
_RUNTIME_SETTABLE = ("node.", "drive.")  # plant parameters are fixed at start (kernel data is built once)


class PlantNode(DeviceNode):
    """``ros2 run jlo_sim plant``: see the module docstring. Construct, add to an executor, spin.

    Raises :class:`ParameterError` (naming the parameter) on an invalid parameter value.
    """

    def __init__(self, *, node_name: str = NODE_NAME, context: Any = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Any] | None = None, namespace: str | None = None) -> None:
        super().__init__(node_name, context=context, cli_args=cli_args, namespace=namespace,
                         parameter_overrides=parameter_overrides, **NODE_KWARGS)
        try:
            self._configure(cli_args)
        except BaseException:
            self.destroy_node()
            raise

    # ---- set-up ---------------------------------------------------------------------------
    def _configure(self, cli_args: list[str] | None) -> None:
        known = schema_names(PlantParams) | schema_names(NodeParams, "node.") | schema_names(DriveParams, "drive.")
        overrides = take_overrides(self, known, cli_args=cli_args)  # rclpy's public API
        plant_part, shell_part = split_parameters(overrides)
        self.plant_params: PlantParams = load_plant_params(plant_part, node_name=None)
        shell: ShellParams = load(ShellParams, shell_part)
        self.node_params: NodeParams = shell.node
        self.drive_params: DriveParams = shell.drive
        self._declare_all()

        p = self.plant_params
        self.period_ns = p.control_period_ns
        # Warm-up: the first step JIT-compiles (or loads) the numba kernel; do it before serving,
        # so that no controller ever waits seconds for cycle 1 (and the wall watchdog stays quiet).
        Plant(p).step(0.0)
        self.plant = Plant(p)
        age = self.node_params.realtime_max_command_age_cycles if self.node_params.mode == "realtime" else 0
        # The device shell: drive, its status and services, jlo/command by GID, diagnostics.
        # Quick stop: a stale setpoint ramps to 0 at the motor's acceleration limit (Sec. 5.2).
        self._setup_device(self.drive_params, period_ns=self.period_ns, realtime=self.node_params.mode == "realtime",
                           max_command_age_cycles=age,
                           quick_stop_step_rad_s=p.motor.acceleration_limit_rad_s2 * p.control_period_ns * 1e-9,
                           diagnostics_period_s=self.node_params.diagnostics_period_s)
        self._locked = p.gait.mode == "locked"

        lossless = self.node_params.mode == "lockstep" and self.node_params.lockstep_keep_all
        pq = qos_profile(topics.PLANT_CYCLE_QOS, lockstep=lossless)  # keep-all in lock-step
        self._cycle_qos = pq
        self._pub_state = self.create_publisher(JointState, topics.STATE, pq)
        # /clock is global (topics.CLOCK is absolute): a plant with publish_clock off does not even
        # advertise it, so a second (namespaced) plant is no second /clock publisher.
        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, pq) if self.node_params.publish_clock \
            else None
        self._pub_phase = self.create_publisher(Vector3Stamped, topics.GAIT_PHASE, pq)
        self._pub_heel = self.create_publisher(Header, topics.HEEL_STRIKE, qos_profile(topics.EVENT_QOS))
        self._pub_internals = self.create_publisher(Float64MultiArray, topics.PLANT_INTERNALS, pq)
        ctx = self.context  # every callback is quiet once Ctrl-C shut the context down (shutdown_safe)

        # Reused messages (no per-cycle message allocation for the per-cycle topics).
        self._state_msg = JointState()
        self._state_msg.name = list(topics.STATE_JOINT_NAMES)
        self._internals_msg = convert.internals_to_msg(np.zeros(len(topics.INTERNALS_FIELDS)))
        self._internals = np.zeros(len(topics.INTERNALS_FIELDS))
        self._phase_msg = Vector3Stamped()
        self._clock_msg = ClockMsg()

        # Counters and statistics (diagnostics).
        self.limit_hits = {name: 0 for name in topics.LIMIT_BITS}
        self.resends = 0
        self.free_run_cycles = 0
        self._last_stride = None
        self.backpressure_waits = 0  # publishes that found a keep-all history full and waited
        # /jlo/state's subscribers as last seen (endpoint GID -> node), to name one that goes away
        self._subscribers: dict[bytes, tuple[str, bool]] = {}  # endpoint gid -> (node, reliable)
        self._subscribers_seen_ns = 0
        self.departed_subscribers: list[str] = []  # nodes whose /jlo/state subscription went away mid-run
        self._gated = self.node_params.start_after_subscribers > 0
        self._gate_state_since = 0  # when /jlo/state got its subscribers (monotonic ns; 0 = not yet)

        # Lock-step supervision (wall clock).
        self._free_running = False
        self._free_run_t0 = 0
        self._free_run_done = 0
        now = time.monotonic_ns()
        self._last_progress_ns = now
        self._last_send_ns = now
        np_ = self.node_params
        sup = min(np_.lockstep_resend_timeout_s, np_.lockstep_watchdog_timeout_s) / 4.0
        self._supervisor = self.create_timer(min(max(sup, 0.001), 0.05), shutdown_safe(ctx, self._supervise),
                                             clock=self._steady)
        self._free_timer = self.create_timer(self.period_ns * 1e-9, shutdown_safe(ctx, self._free_run_tick),
                                             clock=self._steady, autostart=False)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.plant.reset()
        if not self._gated:
            self._publish_cycle()
        self._publish_drive_status()
        if self._gated:
            self.get_logger().info(f"holding cycle 0 until {topics.STATE} has "
                                   f"{np_.start_after_subscribers} matched subscriber(s)")
        self.get_logger().info(
            f"plant ready: {np_.mode}, {p.control_rate_hz:g} Hz control, {p.physics_rate_hz:g} Hz physics, "
            f"configuration {p.configuration}, gait {p.gait.mode}; drive {self.drive.describe()} "
            f"(auto_enable {self.drive_params.auto_enable})")

    def _declare_all(self) -> None:
        """Every parameter with its validated value and a descriptor carrying the schema's range
        (``ros2 param describe``; rclpy refuses an out-of-range set before our callback runs)."""
        def read_only(name: str) -> bool:
            return not name.startswith(_RUNTIME_SETTABLE) or name == "node.mode"

        for obj, prefix in ((self.plant_params, ""), (self.node_params, "node."), (self.drive_params, "drive.")):
            declare_schema(self, obj, prefix, read_only=read_only, docs=field_docs(type(obj)))

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        node_over: dict[str, Any] = {}
        for prm in params:
            if prm.name.startswith(_RUNTIME_SETTABLE):
                node_over[prm.name] = _plain(prm.value)
        if not node_over:
            return SetParametersResult(successful=True)
        current = {**flatten(self.node_params, "node."), **flatten(self.drive_params, "drive.")}
        current.update(node_over)
        try:
            shell = load(ShellParams, current)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.node_params, self.drive_params = shell.node, shell.drive
        self.drive.update_params(shell.drive)
        return SetParametersResult(successful=True)

    # ---- per cycle ------------------------------------------------------------------------
    @property
    def device_cycle(self) -> int:
        return self.plant.cycle

    @property
    def device_stamp_ns(self) -> int:
        return self.plant.stamp_ns

    def _on_answered(self) -> None:
        if self.drive.answered and self.node_params.mode == "lockstep" and not self._free_running \
                and not self.finished:
            self.step()
            now = time.monotonic_ns()
            self._last_progress_ns = now
            self.publish_diagnostics_if_due(now)

    def step(self) -> None:
        """Close the drive's window, advance the plant one control cycle, publish the new cycle."""
        u = self.drive.advance()
        self.plant.step(u)
        y = self.plant.y
        flags = int(y[K.Y_FLAGS])
        if flags:
            for name, bit in _LIMIT_ITEMS:
                if flags & bit:
                    self.limit_hits[name] += 1
        self._publish_cycle()
        if self.drive.revision != self._drive_revision:
            self._sync_drive()
        mc = self.node_params.max_cycles
        if mc and self.plant.cycle >= mc:
            self.finished = True

    def _publish_cycle(self) -> None:
        """Publish /jlo/state first (the controller starts on it), then the rest of the cycle."""
        y = self.plant.y
        stamp_ns = self.plant.stamp_ns
        publish = self._publish
        publish(self._pub_state, convert.state_to_msg(stamp_ns, y, self._state_msg))
        self._note_sent(self.plant.cycle)
        np_ = self.node_params
        if np_.publish_clock:
            self._clock_msg.clock = self._state_msg.header.stamp
            publish(self._pub_clock or self._make_clock_publisher(), self._clock_msg)
        if np_.publish_gait:
            m = self._phase_msg
            m.header.stamp = self._state_msg.header.stamp
            m.vector.x = float(y[K.Y_PHASE])
            m.vector.y = float(y[K.Y_STRIDE])
            m.vector.z = float(y[K.Y_STRIDE_PERIOD])  # nan when locked; the oscillator's
            publish(self._pub_phase, m)
            stride = int(y[K.Y_STRIDE])
            if (self._last_stride is None and y[K.Y_PHASE] == 0.0) or \
                    (self._last_stride is not None and stride != self._last_stride):
                self._pub_heel.publish(Header(stamp=self._state_msg.header.stamp, frame_id=str(stride)))
            self._last_stride = stride
        if np_.publish_internals:
            v = self._internals
            v[0] = self.plant.cycle
            v[1] = y[K.Y_U_APPLIED]
            v[2] = y[K.Y_ACCEL]
            v[3] = y[K.Y_CURRENT]
            v[4] = y[K.Y_TAU_M]
            v[5] = y[K.Y_TAU_SM]
            v[6] = y[K.Y_TAU_SE]
            v[7] = y[K.Y_R]
            v[8] = y[K.Y_FRICTION]
            v[9] = y[K.Y_PHASE]
            v[10] = y[K.Y_FLAGS]
            publish(self._pub_internals, convert.internals_to_msg(v, self._internals_msg))

    def _make_clock_publisher(self) -> Any:
        """node.publish_clock was switched on at run time: advertise /clock now."""
        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, self._cycle_qos)
        return self._pub_clock

    def _publish(self, pub: Any, msg: Any) -> None:
        """Publish with back-pressure (a subscriber behind: wait for it, lose nothing)."""
        self.backpressure_waits += publish_acked(self, pub, msg)

    def resend_state(self) -> None:
        """Publish the pending /jlo/state again (it was not answered)."""
        self.resends += 1
        self._publish(self._pub_state, self._state_msg)
        self._last_send_ns = time.monotonic_ns()
        # The rest of the pending cycle too (the reused messages still hold it): a subscriber that
        # joined late -- a recorder, a gait-triggered reference node -- gets cycle k complete.
        np_ = self.node_params
        if np_.publish_clock:
            self._publish(self._pub_clock or self._make_clock_publisher(), self._clock_msg)
        if np_.publish_gait:
            self._publish(self._pub_phase, self._phase_msg)
        if np_.publish_internals:
            self._publish(self._pub_internals, self._internals_msg)

    # ---- lock-step supervision ------------------------------------------------------------
    @property
    def free_running(self) -> bool:
        return self._free_running

    def _check_gate(self) -> None:
        """Open the start gate (``start_after_subscribers``): /jlo/state has that many matched
        subscribers, and every other per-cycle topic has matched each subscriber the graph shows
        for it (a recorder subscribes to all of them; waited for at most 1 s beyond /jlo/state)."""
        np_ = self.node_params
        now = time.monotonic_ns()
        if self._pub_state.get_subscription_count() < np_.start_after_subscribers:
            self._gate_state_since = 0
            return
        if self._gate_state_since == 0:
            self._gate_state_since = now
        others = [(self._pub_clock, np_.publish_clock and self._pub_clock is not None),
                  (self._pub_phase, np_.publish_gait), (self._pub_internals, np_.publish_internals)]
        pending = [pub.topic_name for pub, on in others
                   if on and pub.get_subscription_count() < self.count_subscribers(pub.topic_name)]
        if pending and now - self._gate_state_since < 1_000_000_000:
            return
        self._gated = False
        self.get_logger().info(f"{topics.STATE} has {self._pub_state.get_subscription_count()} matched "
                               f"subscriber(s): starting at cycle 0"
                               + (f" ({', '.join(pending)} not matched to every subscriber)" if pending else ""))
        self._publish_cycle()
        self._last_progress_ns = time.monotonic_ns()

    @property
    def gated(self) -> bool:
        """True while cycle 0 is held back (``start_after_subscribers``)."""
        return self._gated

    def _supervise(self) -> None:
        if self._gated:
            self._check_gate()
            return
        if self.node_params.mode != "lockstep" or self.finished:
            return
        now = time.monotonic_ns()
        np_ = self.node_params
        self._watch_subscribers(now)
        if self._free_running:
            return
        silent_s = (now - self._last_progress_ns) * 1e-9
        if silent_s > np_.lockstep_watchdog_timeout_s and self.drive.state is not DriveState.DISABLED:
            if self.drive.enabled:
                self.drive.trip(FaultReason.WATCHDOG,
                                f"no /jlo/command for cycle {self.plant.cycle} within {silent_s:.2f} s (lockstep)")
            self._sync_drive()
            self.get_logger().info("free-running with the motor stopped until /jlo/drive/reset_fault")
            self._start_free_run()
        elif (now - self._last_send_ns) * 1e-9 > np_.lockstep_resend_timeout_s:
            self.resend_state()

    def _watch_subscribers(self, now_ns: int) -> None:
        """Every 0.5 s: name, once at WARN (INFO for a hidden tool node or a best-effort reader), a
        /jlo/state subscriber that went away while the loop runs. A reader that stopped
        acknowledging because its process died (SIGKILL) holds the keep-all writers' history until
        its participant's lease runs out (``LEASE_S``, the stack's Fast DDS profile,
        :mod:`jlo_msgs_py.dds_profile`); then Fast DDS drops it and the loop goes on."""
        if now_ns - self._subscribers_seen_ns < 500_000_000:
            return
        self._subscribers_seen_ns = now_ns
        current = {bytes(i.endpoint_gid): (f"{i.node_namespace.rstrip('/')}/{i.node_name}",
                                            i.qos_profile.reliability == ReliabilityPolicy.RELIABLE)
                   for i in self.get_subscriptions_info_by_topic(self._pub_state.topic_name)}
        for gid, (node, reliable) in self._subscribers.items():
            if gid not in current:
                self.departed_subscribers.append(node)
                # a hidden node (`ros2 topic echo`'s _ros2cli_..., a tool) leaving is a user's own
                # doing, and a best-effort reader (the live view's, while nobody watches) never held
                # the loop's history: INFO; any other reader leaving may be a crash: WARN
                # (two call sites: rclpy refuses one call site logging at two severities)
                text = (f"{self._pub_state.topic_name}: subscriber {node} went away at cycle {self.plant.cycle} "
                        f"(stopped, or its process died and was dropped after its {LEASE_S:g} s lease); "
                        "the loop goes on without it")
                if node.rsplit("/", 1)[-1].startswith("_") or not reliable:
                    self.get_logger().info(text)
                else:
                    self.get_logger().warning(text)
        self._subscribers = current

    def _start_free_run(self) -> None:
        self._free_running = True
        self._free_run_t0 = time.monotonic_ns()
        self._free_run_done = 0
        self._free_timer.reset()

    def _stop_free_run(self) -> None:
        self._free_running = False
        self._free_timer.cancel()
        self._last_progress_ns = time.monotonic_ns()

    def _free_run_tick(self) -> None:
        if not self._free_running or self.finished:
            return
        due = (time.monotonic_ns() - self._free_run_t0) // self.period_ns - self._free_run_done
        for _ in range(int(min(due, 10))):  # catch up a little after a hiccup, never a burst
            self.step()
            self.free_run_cycles += 1
            self._free_run_done += 1
            if self.finished:
                break
        if due > 10:
            self._free_run_done += int(due) - 10

    # ---- device shell hooks -----------------------------------------------------------------
    def _after_enable(self) -> None:
        self._last_progress_ns = time.monotonic_ns()

    def _after_reset_fault(self) -> None:
        if self._free_running:
            self._stop_free_run()
            if self.node_params.mode == "lockstep":
                self.resend_state()

    def _device_values(self) -> dict[str, Any]:
        return {"sim_time_s": f"{self.plant.stamp_ns * 1e-9:.6f}",
                "free_running": self._free_running,
                "resends": self.resends,
                "free_run_cycles": self.free_run_cycles,
                **{f"limit_hits.{name}": n for name, n in self.limit_hits.items()},
                "backpressure_waits": self.backpressure_waits,
                "gated": self._gated}

    def _device_summary(self) -> tuple[int, str]:
        hits = sum(self.limit_hits.values())
        return hits, f"limit hits {hits}"

    # ---- realtime mode --------------------------------------------------------------------
    def flush(self, timeout_s: float = 2.0) -> bool:
        """Block until every subscriber acknowledged what the plant published (reliable QoS), at
        most ``timeout_s`` in all. Called before a normal exit (``max_cycles``): without it the
        last cycles' messages die with the process, and a recorder misses them."""
        deadline = time.monotonic() + timeout_s
        ok = True
        for pub in (self._pub_state, self._pub_clock, self._pub_phase, self._pub_heel, self._pub_internals,
                    self._pub_drive, self._pub_diag):
            if pub is None:
                continue
            left = max(0.0, deadline - time.monotonic())
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok
