"""A controller core as a ROS 2 lifecycle node (``ros2 run jlo_controller pd_star`` etc.).

The node translates messages into calls of the core (:class:`jlo_controller.core.Controller`)
and nothing else. Per control cycle it needs two messages with the same stamp: /jlo/state k and
/jlo/reference k (in either order); then it calls ``core.update(t_k, dt, measurement_k,
reference_k)`` -- the same compiled law the offline loop runs -- and, while it drives, publishes
the command on /jlo/command stamped with the state's stamp (``header.frame_id`` = the node's
name, which the plant's drive uses to tell sources apart).

Lifecycle (rclpy.lifecycle): *unconfigured* -> configure (parameters validated, core built,
topics created) -> *inactive*: the core runs in the background on every state (``node.shadow``)
but nothing is published -> activate -> *active*: /jlo/command is published. deactivate and
cleanup go back. ``node.autostart`` (default ``active``) makes a plain ``ros2 run`` drive at once.

Cycle-exact handover (used by the manager, :mod:`jlo_controller.manager_node`): the runtime
parameters ``handover.drive_from_cycle`` and ``handover.drive_until_cycle`` restrict the cycles
an *active* node commands to ``[from, until)`` (until -1 = open). Setting ``drive_until_cycle``
to k is refused once the node has commanded a cycle >= k, so a manager that got the acceptance
knows the node's last command is for k - 1. The first command after an activation (or after
``drive_from_cycle`` opened the window) is preceded by ``core.reset(measurement)`` when
``node.reset_on_takeover`` is true (bumpless start).
"""

from __future__ import annotations

import math
import struct
import time
from typing import Any

import numpy as np
from jlo_msgs_py.backpressure import publish_acked
from jlo_msgs_py.callbacks import shutdown_safe
from jlo_msgs_py.config import ParameterError
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle import Node as LifecycleNode
from sensor_msgs.msg import JointState

from jlo_msgs_py import topics

from .cdr import CommandWriter, decode_joint_state
from .controller_params import ControllerParameters
from .core.base import Controller, get
from .ros_common import NODE_KWARGS, qos_profile

NO_CYCLE = -1
DIAGNOSTICS_PERIOD_S = 1.0  # /diagnostics of a core with counters (Controller.counters), wall time
# Warn when a state has waited this long for its reference. At a start-up the plant's first states
# precede the reference node, whose process takes 20-35 s to come up on a loaded 2-core machine
# (measured at load 17-18; a 10 s bound warned in healthy launches at load 20+); a missing
# reference node waits for ever.
NO_REFERENCE_WARNING_S = 60.0
HORIZON_RECHECK_S = 0.5  # how often a missing horizon makes the node ask the graph for its publishers


class ControllerNode(ControllerParameters, LifecycleNode):
    """Lifecycle node around one controller core; see the module docstring (its parameters:
    :mod:`jlo_controller.controller_params`).

    ``controller`` is a registered name (``pd_star``) or a :class:`Controller` subclass. Raises
    :class:`ParameterError` naming the parameter when an override is invalid.
    """

    #: set by :func:`jlo_controller.scheduling.follow_plant` in an executable: states are held
    #: until the process's real-time set-up is done
    scheduling: Any = None

    def __init__(self, controller: str | type[Controller], *, node_name: str | None = None, context: Any = None,
                 cli_args: list[str] | None = None, parameter_overrides: list[Any] | None = None,
                 namespace: str | None = None, use_global_arguments: bool = True) -> None:
        self.controller_class: type[Controller] = get(controller) if isinstance(controller, str) else controller
        super().__init__(node_name or self.controller_class.name, context=context, cli_args=cli_args,
                         namespace=namespace, parameter_overrides=parameter_overrides,
                         use_global_arguments=use_global_arguments, **NODE_KWARGS)
        try:
            self._declare(cli_args, use_global_arguments)
        except BaseException:
            self.destroy_node()
            raise
        self.core: Controller | None = None
        self.active = False
        self.last_error = ""
        # Counters (read by tests and benchmarks).
        self.commands_sent = 0
        self.states_received = 0
        self.shadow_updates = 0
        self.skipped_cycles = 0  # states superseded before their reference arrived
        self._subs: list[Any] = []
        self._pub: Any = None
        self._pub_diag: Any = None
        self._diag_timer: Any = None
        self._window_from = self.shell.handover.drive_from_cycle
        self._window_until = self.shell.handover.drive_until_cycle
        self._reset_state()
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # ---- lifecycle --------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._read_parameters()
            self.core = self.controller_class(self.core_params)
        except (ParameterError, ValueError, TypeError) as exc:
            self.last_error = str(exc)
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        sh = self.shell.node
        self.period_ns = sh.period_ns
        self.dt_s = self.period_ns * 1e-9
        self.source = sh.source or self.get_fully_qualified_name()
        q = qos_profile(topics.CYCLE_SUB_QOS)
        # keep-all: a recorder beside a lock-step run misses no command
        self._pub = self.create_lifecycle_publisher(JointState, topics.COMMAND,
                                                    qos_profile(topics.spec(topics.COMMAND).qos))
        # raw: the few numbers are read from the serialized bytes (see cdr.py: ~20 us less per message).
        ctx = self.context
        # The references come ahead of their states, several at once (node.lead_cycles; at once
        # when the reference node runs in the same process): keep-all like their publisher, so a
        # burst never overflows a depth-10 history before this node takes it.
        rq = qos_profile(topics.spec(topics.REFERENCE).qos)
        self._subs = [self.create_subscription(JointState, topics.STATE, shutdown_safe(ctx, self._on_state), q,
                                               raw=True),
                      self.create_subscription(JointState, topics.REFERENCE, shutdown_safe(ctx, self._on_reference),
                                               rq, raw=True)]
        if self.controller_class.uses_horizon:
            from std_msgs.msg import Float64MultiArray

            self._subs.append(self.create_subscription(Float64MultiArray, topics.REFERENCE_HORIZON,
                                                       shutdown_safe(ctx, self._on_horizon),
                                                       qos_profile(topics.spec(topics.REFERENCE_HORIZON).qos),
                                                       raw=True))
        self._cmd = CommandWriter(self.source)
        self._reset_state()
        if self.core.counters():
            # a core with event counters (preview's late plans) reports them, once a second and
            # when it stops driving (so a recorder has the final count)
            from diagnostic_msgs.msg import DiagnosticArray

            self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                   qos_profile(topics.spec(topics.DIAGNOSTICS).qos))
            self._diag_timer = self.create_timer(DIAGNOSTICS_PERIOD_S,
                                                 shutdown_safe(ctx, self.publish_diagnostics))
        # Compile (or load from the cache) before the first cycle, so no cycle waits for numba.
        if self.core.compiled:
            self.core.update(0.0, self.dt_s, np.zeros(6), np.zeros(2))
            self.core.reset(np.zeros(6))
        warm_up = getattr(self.core, "warm_up", None)  # a core compiling more than its law
        if warm_up is not None:
            warm_up()
        self.get_logger().info(f"configured {self.controller_class.name} ({self.controller_class.__name__}); "
                               f"commands as '{self.source}'")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        ret = super().on_activate(state)
        self.active = True
        self.get_logger().info(f"active: commanding cycles from {self._window_from}"
                               + (f" until {self._window_until}" if self._window_until >= 0 else ""))
        self._take_over_processed()
        return ret

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.publish_diagnostics()
        # Back to an open window, so a later plain activation drives at once.
        self._window_from, self._window_until = 0, NO_CYCLE
        self.set_parameters_quietly()
        self.get_logger().info("inactive")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        for s in self._subs:
            self.destroy_subscription(s)
        self._subs = []
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self.destroy_publisher(self._pub_diag)
            self._diag_timer = self._pub_diag = None
        if self._pub is not None:
            self.destroy_lifecycle_publisher(self._pub)
            self._pub = None
        self.core = None

    def destroy_node(self) -> None:
        """Destroy the node and its lifecycle state machine. rclpy 7.1.6's LifecycleNode leaves the
        state machine (its five lifecycle services) to the garbage collector, and it holds the node's
        handle, so the process's DDS participant outlived the node and its context's shutdown until a
        collection, maybe much later (in a test process: during another test, where Fast DDS 2.14 can
        deadlock finalizing it while discovery removes a remote endpoint, eProsima/Fast-DDS#6502)."""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def autostart(self) -> bool:
        """Bring the node to ``node.autostart``; False (and ``last_error``) if configure failed."""
        target = self.shell.node.autostart
        if target == "unconfigured":
            return True
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return False
        if target == "active":
            return self.trigger_activate() == TransitionCallbackReturn.SUCCESS
        return True

    def diagnostics(self) -> Any:
        """/diagnostics of the node: the core's counters (``jlo_controller/<kind>``, values = the
        counters and the node's own: commands sent, skipped cycles)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        counters = self.core.counters() if self.core is not None else {}
        values = {**counters, "commands_sent": self.commands_sent, "skipped_cycles": self.skipped_cycles}
        late = counters.get("late_plans", 0)
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if late else DiagnosticStatus.OK,
            name=f"jlo_controller/{self.controller_class.name}", hardware_id=self.get_fully_qualified_name(),
            message=("active" if self.active else "inactive") + (f", {late} late plan(s) run as FL+FF" if late else ""),
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        return arr

    def publish_diagnostics(self) -> None:
        if self._pub_diag is not None:
            self._pub_diag.publish(self.diagnostics())

    # ---- per cycle --------------------------------------------------------------------------
    def _reset_state(self) -> None:
        self._meas = np.zeros(6)
        self._ref = np.zeros(2)
        self._refs: dict[int, tuple[float, float]] = {}
        self._waiting_since: float | None = None  # wall time a state began to wait for its reference
        self._pending_stamp = NO_CYCLE  # stamp of the newest state not processed yet (no reference)
        self._processed_stamp = NO_CYCLE  # stamp of the newest state the core has processed
        self._processed_meas = np.zeros(6)
        self._processed_ref = np.zeros(2)
        self._processed_u = math.nan  # the core's command for it (also computed in the background)
        self._processed_commanded = False  # published?
        self._last_commanded = NO_CYCLE  # newest cycle this node published a command for
        self._quiet = False
        self._horizons: dict[int, Any] = {}  # stamp -> horizon (cores with uses_horizon)
        self._processed_horizon: Any = None
        self._horizon_publishers = -1  # last count of /jlo/reference/horizon publishers (-1 = not asked)
        self._horizon_count_wall = -math.inf
        self.horizon_missing = 0  # cycles processed without a horizon (the core degrades)

    def _continues(self, cycle: int) -> bool:
        """True if this node commanded the cycle before ``cycle`` (no takeover, no reset)."""
        return self._last_commanded >= 0 and self._last_commanded == cycle - 1

    def in_window(self, cycle: int) -> bool:
        return cycle >= self._window_from and (self._window_until < 0 or cycle < self._window_until)

    @property
    def last_commanded_cycle(self) -> int:
        return self._last_commanded

    def _on_state(self, raw: bytes) -> None:
        if self.scheduling is not None and self.scheduling.hold(self._on_state, raw):
            return  # the process's real-time set-up is not done (jlo_controller/scheduling.py)
        self.states_received += 1
        try:
            stamp, p, v, e = decode_joint_state(raw)
            m = self._meas
            m[0] = p[0]
            m[1] = p[1]
            m[2] = v[0]
            m[3] = v[1]
            m[4] = e[0]
            m[5] = e[1]
        except (IndexError, ValueError, TypeError):
            self.get_logger().error(f"malformed {topics.STATE} (needs 2 positions, velocities and efforts); "
                                    "ignored", throttle_duration_sec=5.0)
            return
        if stamp == self._processed_stamp:
            # The plant re-sent a state we handled (our command was lost, or we could not command
            # it then): answer it (again); the drive ignores a duplicate from the same source.
            self._take_over_processed(resend=True)
            return
        if self._processed_stamp != NO_CYCLE and stamp < self._processed_stamp:
            # The plant started over (reset): a new run, the old cycle numbers mean nothing.
            self._last_commanded = NO_CYCLE
            self._processed_stamp = NO_CYCLE
        if self._pending_stamp != NO_CYCLE and self._pending_stamp != stamp:
            self.skipped_cycles += 1  # real time: the previous state's reference never came
        self._pending_stamp = stamp
        self._try_process()

    def _on_reference(self, raw: bytes) -> None:
        try:
            stamp, p, v, _e = decode_joint_state(raw)
            self._refs[stamp] = (p[0], v[0])
            self._waiting_since = None
        except (IndexError, ValueError, TypeError):
            self.get_logger().error(f"malformed {topics.REFERENCE} (needs one position and one velocity); "
                                    "ignored", throttle_duration_sec=5.0)
            return
        if len(self._refs) > self.shell.node.reference_buffer:
            del self._refs[min(self._refs)]
        if stamp == self._pending_stamp:
            self._try_process()

    def _on_horizon(self, raw: bytes) -> None:
        from .horizon_io import decode_horizon

        try:
            stamp, data = decode_horizon(raw)
        except (IndexError, ValueError, TypeError, struct.error):
            stamp = None
        if stamp is None:
            self.get_logger().error(f"malformed {topics.REFERENCE_HORIZON} (layout.dim[0].label must be "
                                    "'stamp_ns=<stamp>'); ignored", throttle_duration_sec=5.0)
            return
        self._horizons[stamp] = data
        if len(self._horizons) > self.shell.node.reference_buffer:
            del self._horizons[min(self._horizons)]
        if stamp == self._pending_stamp:
            self._try_process()

    def _horizon_for(self, stamp: int) -> tuple[bool, Any]:
        """(ready, horizon) of a cycle: wait for it while a horizon publisher is known; without one
        the core runs without (it degrades to FL+FF) and the node warns."""
        h = self._horizons.pop(stamp, None)
        if h is not None:
            return True, h
        now = time.monotonic()
        if now - self._horizon_count_wall > HORIZON_RECHECK_S:
            self._horizon_count_wall = now
            self._horizon_publishers = self.count_publishers(topics.REFERENCE_HORIZON)
        if self._horizon_publishers > 0:
            return False, None  # lock-step: it comes with the reference of this cycle
        self.horizon_missing += 1
        self.get_logger().warning(f"no {topics.REFERENCE_HORIZON} publisher: {self.controller_class.name} runs "
                                  "without the reference's future (FL+FF); start the reference node with "
                                  "node.horizon_cycles > 0", throttle_duration_sec=10.0)
        return True, None

    def _try_process(self) -> None:
        """Run the core on the pending state once its reference is here."""
        stamp = self._pending_stamp
        if stamp == NO_CYCLE or self.core is None:
            return
        if self.controller_class.uses_horizon and stamp in self._refs:
            ready, horizon = self._horizon_for(stamp)
            if not ready:
                return
            self._processed_horizon = horizon
            self.core.set_horizon(stamp, horizon)
            for s in [s for s in self._horizons if s < stamp]:
                del self._horizons[s]
        ref = self._refs.pop(stamp, None)
        if ref is None:  # wait for /jlo/reference of this cycle
            now = time.monotonic()
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > NO_REFERENCE_WARNING_S:
                self.get_logger().warning(
                    f"state for cycle {stamp // self.period_ns} but no {topics.REFERENCE} for it: the controller "
                    "needs reference k with state k (start `ros2 run jlo_controller reference`)",
                    throttle_duration_sec=10.0)
            return
        for s in [s for s in self._refs if s < stamp]:
            del self._refs[s]  # references of cycles that are gone
        self._pending_stamp = NO_CYCLE
        self._ref[0] = ref[0]
        self._ref[1] = ref[1]
        cycle = stamp // self.period_ns
        self._processed_stamp = stamp
        self._processed_commanded = False
        if self.active and self.in_window(cycle):
            if not self._continues(cycle) and self.shell.node.reset_on_takeover:
                self.core.reset(self._meas)  # taking over (first command, or after a gap)
            u = self.core.update(stamp * 1e-9, self.dt_s, self._meas, self._ref)
            self._processed_u = u
            self._publish(stamp, cycle, u)
            return
        self._processed_meas[:] = self._meas
        self._processed_ref[:] = self._ref
        if self.shell.node.shadow:
            self._processed_u = self.core.update(stamp * 1e-9, self.dt_s, self._meas, self._ref)
            self.shadow_updates += 1
        else:
            self._processed_u = math.nan

    def _take_over_processed(self, resend: bool = False) -> None:
        """Command the newest processed state if it is (now) ours: a window that opened or an
        activation that came after the state, or the plant re-sending it."""
        stamp = self._processed_stamp
        if stamp == NO_CYCLE or not self.active or self.core is None or self._pub is None:
            self._try_process()
            return
        cycle = stamp // self.period_ns
        if not self.in_window(cycle):
            return
        if self._processed_commanded:
            if resend:
                self._publish(stamp, cycle, self._processed_u)
            return
        if self.controller_class.uses_horizon:
            self.core.set_horizon(stamp, self._processed_horizon)
        if not self._continues(cycle) and self.shell.node.reset_on_takeover:
            self.core.reset(self._processed_meas)
            self._processed_u = self.core.update(stamp * 1e-9, self.dt_s, self._processed_meas,
                                                 self._processed_ref)
        elif math.isnan(self._processed_u):
            self._processed_u = self.core.update(stamp * 1e-9, self.dt_s, self._processed_meas,
                                                 self._processed_ref)
        self._publish(stamp, cycle, self._processed_u)

    def _publish(self, stamp: int, cycle: int, u: float) -> None:
        publish_acked(self, self._pub, self._cmd.serialize(stamp, u))
        self.commands_sent += 1
        self._processed_commanded = True
        if cycle > self._last_commanded:
            self._last_commanded = cycle
