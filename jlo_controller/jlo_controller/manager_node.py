"""``ros2 run jlo_controller manager``: several controllers, exactly one drives /jlo/command.

The manager orchestrates controller lifecycle nodes (:mod:`jlo_controller.controller_node`) by
their standard services (``<name>/get_state``, ``<name>/change_state``, ``<name>/set_parameters``);
the controllers may live in other processes or in the manager's own (parameter ``load``).

Switch request: set the manager's parameter ``active_controller`` (``ros2 run jlo_controller
switch <name>``, or ``ros2 param set /jlo_manager active_controller <name>``, or any
SetParameters client). Why a parameter: it is a standard, typed request/response with a reason on
refusal (unknown name, switch in progress) that every ROS tool already speaks, and reading it back
tells which controller drives; the outcome is published as an event.

Cycle-exact, gapless handover from A to B (lock-step or real time):

1. B is configured (inactive, running in the background if its ``node.shadow``).
2. k = newest cycle seen on /jlo/state + ``switch_lead_cycles``. A is asked to stop before k
   (``handover.drive_until_cycle = k``); A refuses if it has already commanded a cycle >= k
   (then a later k is tried), so after the acceptance A's last command is for k - 1.
3. B gets ``handover.drive_from_cycle = k`` and is activated: its first command, after
   ``reset(state_k)`` (bumpless), is for cycle k. If this step fails, A's end is revoked (and A
   answers a state it held back), so the plant is never left without a controller by the manager.
4. The switch is announced on /jlo/controller/switch_events (before cycle k: who, which cycle).
5. When B's command for k is seen, /jlo/controller/active changes and A is deactivated.

In lock-step the plant waits for command k, so a B that is late only delays the run; in real time
a lead longer than the three service round trips (default 50 cycles = 50 ms) keeps the handover
on time. Plain lifecycle transitions of the controllers are seen through their transition events
and reflected on /jlo/controller/active (without the gapless guarantee).

The parameters are in :mod:`jlo_controller.manager_params`, the service procedures in
:mod:`jlo_controller.manager_procedure`.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Generator
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from jlo_msgs_py.callbacks import shutdown_safe
from jlo_msgs_py.config import ParameterError, load
from jlo_msgs_py.endpoint import GidSubscription, gid_bytes
from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from jlo_msgs_py import topics

from .errors import SwitchError
from .manager_params import EVENT_NAME, NODE_NAME, ManagerParams
from .manager_procedure import _Clients, _fqn, _Procedure, call_when_matched
from .ros_common import NODE_KWARGS, declare_dataclass, overrides_of, plain, qos_profile, schema_names

# Start-up retries that time out are INFO until they have gone on this long (wall clock), then
# one WARN. A controller answers once its process has started and configured.
STARTUP_PATIENCE_S = 60.0


__all__ = ["EVENT_NAME", "NODE_NAME", "DIAGNOSTICS_PERIOD_S", "ManagerParams", "ManagerNode", "main"]

DIAGNOSTICS_PERIOD_S = 1.0


def _raw_stamp(raw: bytes) -> int:
    """header.stamp of a serialized message whose first field is a std_msgs/Header (CDR)."""
    little = raw[1] & 1
    sec, nanosec = struct.unpack_from("<iI" if little else ">iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


class ManagerNode(Node):
    """See the module docstring. Raises ParameterError on invalid parameters."""

    def __init__(self, *, node_name: str = NODE_NAME, context: Any = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Any] | None = None, namespace: str | None = None) -> None:
        super().__init__(node_name, context=context, cli_args=cli_args, namespace=namespace,
                         parameter_overrides=parameter_overrides, **NODE_KWARGS)
        try:
            over = overrides_of(self, schema_names(ManagerParams) | {"active_controller"}, cli_args)
            requested = over.pop("active_controller", None)
            self.params: ManagerParams = load(ManagerParams, over)
            declare_dataclass(self, self.params, read_only=True)
        except BaseException:
            self.destroy_node()
            raise
        p = self.params
        self.period_ns = p.period_ns
        self.names = p.managed_names
        self.clients_ = {n: _Clients(self, n) for n in self.names}
        self.active: str = ""  # the controller that drives, as far as the manager knows
        self.states: dict[str, str] = {n: "unknown" for n in self.names}
        self.last_cycle = -1  # newest cycle seen on /jlo/state
        self.switches: list[dict[str, Any]] = []  # announced switches (also published)
        self.failures: list[str] = []
        self.ready = False  # start-up done
        self._proc: _Procedure | None = None
        self._quiet = False
        self._command_waiters: list[tuple[int, str, Future]] = []
        self._state_waiters: list[Future] = []  # a switch waiting for the first /jlo/state
        self._gid_owner: dict[bytes, str] = {}  # /jlo/command endpoint GID -> node
        self._sub_cmd: Any = None
        self.declare_parameter("active_controller", requested or p.initial_controller,
                               ParameterDescriptor(description="the controller that drives /jlo/command; set it "
                                                               "to switch (gapless, cycle-exact)"))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._pub_event = self.create_publisher(DiagnosticStatus, topics.SWITCH_EVENTS,
                                                qos_profile(topics.EVENT_QOS))
        self._pub_active = self.create_publisher(String, topics.ACTIVE_CONTROLLER, qos_profile(topics.LATCHED_QOS))
        self.create_subscription(JointState, topics.STATE, self._on_state, qos_profile(topics.CYCLE_SUB_QOS), raw=True)
        for n in self.names:
            self.create_subscription(TransitionEvent, f"{_fqn(n, self.get_namespace())}/transition_event",
                                     lambda msg, name=n: self._on_transition(name, msg), 10)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos_profile(topics.CYCLE_QOS))
        # Wall-clock timers (steady): with use_sim_time the node's clock is the plant's /clock, which
        # stands still until the loop this manager starts runs. Stamps use the node's clock.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_timer = self.create_timer(DIAGNOSTICS_PERIOD_S,
                                             shutdown_safe(self.context, self.publish_diagnostics), clock=self._steady)
        self._startup_target = requested or p.initial_controller
        self._startup_timeouts_since: float | None = None  # first of the start-up timeouts in a row
        self._startup_warned = False
        self._startup_error = ""  # the last start-up refusal logged
        self._startup_timer = self.create_timer(0.05, shutdown_safe(self.context, self._try_startup),
                                                clock=self._steady)
        self.get_logger().info(f"managing {', '.join(self.names)}; initial '{self._startup_target or '(none)'}'")

    # ---- diagnostics ------------------------------------------------------------------------
    def diagnostics(self) -> DiagnosticArray:
        """/diagnostics of the manager: who drives, the controllers' lifecycle states, switches."""
        level = DiagnosticStatus.OK
        if not self.ready or not self.active:
            level = DiagnosticStatus.WARN
        if self.failures:
            level = DiagnosticStatus.WARN
        values = {"active_controller": self.active, "ready": str(self.ready), "switching": str(self._proc is not None),
                  "last_cycle": str(self.last_cycle), "switches": str(len(self.switches)),
                  "failed_switches": str(len(self.failures)),
                  "last_failure": self.failures[-1] if self.failures else "",
                  **{f"state.{n}": st for n, st in self.states.items()}}
        message = (f"active '{self.active or '(none)'}', {len(self.switches)} switch(es)"
                   + (f", {len(self.failures)} failed" if self.failures else "")
                   + ("" if self.ready else ", starting"))
        status = DiagnosticStatus(level=level, name="jlo_controller/manager",
                                  hardware_id=self.get_fully_qualified_name(), message=message,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        return arr

    def publish_diagnostics(self) -> None:
        self._pub_diag.publish(self.diagnostics())

    # ---- observation ------------------------------------------------------------------------
    def _on_state(self, raw: bytes) -> None:
        self.last_cycle = _raw_stamp(raw) // self.period_ns
        while self._state_waiters:
            fut = self._state_waiters.pop()
            if not fut.done():
                fut.set_result(self.last_cycle)

    def _on_command(self, raw: bytes, gid: bytes) -> None:
        """A /jlo/command while a switch waits for the new controller's first one. The sender is
        the publishing endpoint (its GID), not the message's frame_id, which any process
        can copy."""
        if not self._command_waiters:
            return
        stamp = _raw_stamp(raw)
        cycle = stamp // self.period_ns
        for entry in list(self._command_waiters):
            k, src, fut = entry
            if cycle >= k and not fut.done() and gid in self._command_endpoints(src, gid):
                fut.set_result(cycle)
                self._command_waiters.remove(entry)

    def _command_endpoints(self, fqn: str, seen: bytes | None = None) -> set[bytes]:
        """GIDs of the /jlo/command publishers of the node named ``fqn``, from the ROS graph
        (looked up again when ``seen`` belongs to no node known so far)."""
        if seen is None or seen not in self._gid_owner:
            self._gid_owner = {}
            for info in self.get_publishers_info_by_topic(topics.COMMAND):
                ns = info.node_namespace.rstrip("/")
                self._gid_owner[gid_bytes(info.endpoint_gid)] = f"{ns}/{info.node_name}"
        return {g for g, owner in self._gid_owner.items() if owner == fqn}

    def _on_transition(self, name: str, msg: TransitionEvent) -> None:
        label = msg.goal_state.label
        self.states[name] = label
        if self._proc is not None or not self.ready:
            return  # the manager's own transitions
        if label == "active" and self.active != name:
            self.get_logger().warning(f"'{name}' was activated outside the manager")
            self._set_active(name)
        elif label != "active" and self.active == name:
            self.get_logger().warning(f"'{name}' left the active state outside the manager ({label})")
            self._set_active("")

    def _set_active(self, name: str) -> None:
        self.active = name
        self._pub_active.publish(String(data=name))
        self._quiet = True
        try:
            self.set_parameters([Parameter("active_controller", value=name)])
        finally:
            self._quiet = False

    # ---- requests ---------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        for prm in params:
            if prm.name != "active_controller" or self._quiet:
                if prm.name != "active_controller" and not self._quiet:
                    return SetParametersResult(successful=False, reason=f"parameter '{prm.name}' is read-only")
                continue
            target = str(plain(prm.value))
            if target not in self.names:
                return SetParametersResult(successful=False, reason=f"unknown controller '{target}' (managed: "
                                                                    f"{', '.join(self.names)})")
            if not self.ready:
                return SetParametersResult(successful=False, reason="the manager is still starting its controllers")
            if self._proc is not None:
                return SetParametersResult(successful=False, reason="a switch is in progress")
            if target == self.active:
                return SetParametersResult(successful=True)
            self.request_switch(target)
        return SetParametersResult(successful=True)

    def request_switch(self, target: str) -> None:
        """Start the handover to ``target`` (see the module docstring); the outcome is an event."""
        requested_at = self.last_cycle
        old = self.active

        def done(exc: Exception | None) -> None:
            self._proc = None
            self._stop_watching_commands()
            if exc is not None:
                reason = f"switch {old or '(none)'} -> {target} failed: {exc}"
                self.failures.append(reason)
                self.get_logger().error(reason)
                self._publish_event(old, target, -1, requested_at, level=DiagnosticStatus.ERROR, status="failed",
                                    message=reason)
                self._set_active(self.active)  # the parameter shows who really drives

        self._proc = _Procedure(self, self._switch(old, target, requested_at), done, self.params.service_timeout_s,
                                 clock=self._steady)
        self._proc.start()

    # ---- procedures -------------------------------------------------------------------------
    def _call(self, client: Any, request: Any) -> Future:
        return call_when_matched(self, client, request, self.params.service_timeout_s, self._steady)

    def _get_state(self, name: str) -> Future:
        return self._call(self.clients_[name].get_state, GetState.Request())

    def _transition(self, name: str, transition_id: int) -> Future:
        return self._call(self.clients_[name].change_state,
                          ChangeState.Request(transition=Transition(id=transition_id)))

    def _set_window(self, name: str, **window: int) -> Future:
        req = SetParameters.Request(parameters=[Parameter(f"handover.{k}", value=int(v)).to_parameter_msg()
                                                for k, v in window.items()])
        return self._call(self.clients_[name].set_parameters, req)

    def _ensure(self, name: str, goal: str) -> Generator[Future, Any, None]:
        """Bring ``name`` to lifecycle state ``goal`` ('inactive' or 'active')."""
        st = (yield self._get_state(name)).current_state.id
        if st == State.PRIMARY_STATE_UNCONFIGURED:
            ok = (yield self._transition(name, Transition.TRANSITION_CONFIGURE)).success
            if not ok:
                raise SwitchError(f"'{name}' refused to configure (see its log)")
            st = State.PRIMARY_STATE_INACTIVE
        if goal == "inactive" and st == State.PRIMARY_STATE_ACTIVE:
            if not (yield self._transition(name, Transition.TRANSITION_DEACTIVATE)).success:
                raise SwitchError(f"'{name}' refused to deactivate")
            st = State.PRIMARY_STATE_INACTIVE
        if goal == "active" and st == State.PRIMARY_STATE_INACTIVE:
            if not (yield self._transition(name, Transition.TRANSITION_ACTIVATE)).success:
                raise SwitchError(f"'{name}' refused to activate")
            st = State.PRIMARY_STATE_ACTIVE
        if st not in (State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE):
            raise SwitchError(f"'{name}' is in lifecycle state {st}, cannot be used")
        self.states[name] = goal

    def _startup(self, target: str) -> Generator[Future, Any, None]:
        for name in self.names:
            if name != target:
                yield from self._ensure(name, "inactive")
        if target:
            yield from self._ensure(target, "active")

    def _try_startup(self) -> None:
        if self._proc is not None or self.ready:
            return
        missing = [n for n in self.names if not self.clients_[n].ready()]
        if missing:
            return

        def done(exc: Exception | None) -> None:
            self._proc = None
            if exc is not None:
                self._startup_failed(exc)
                return
            self._startup_timer.cancel()
            self.ready = True
            self._set_active(self._startup_target)
            self.get_logger().info(f"ready; active controller '{self._startup_target or '(none)'}'")

        self._proc = _Procedure(self, self._startup(self._startup_target), done, self.params.service_timeout_s,
                                 clock=self._steady)
        self._proc.start()

    def _startup_failed(self, exc: Exception) -> None:
        """Log a failed start-up attempt (it is retried). A controller that does not answer in time
        is still starting (importing, configuring, compiling: 20-35 s each on a loaded 2-core
        machine, measured): INFO, and one WARN once that has gone on for
        STARTUP_PATIENCE_S. A refusal is the user's to fix: ERROR, once per reason."""
        if isinstance(exc, TimeoutError):
            now = time.monotonic()
            if self._startup_timeouts_since is None:
                self._startup_timeouts_since = now
            waited = now - self._startup_timeouts_since
            text = (f"start-up: a controller did not answer within service_timeout_s = "
                    f"{self.params.service_timeout_s:g} s (still starting?); retrying")
            if waited >= STARTUP_PATIENCE_S and not self._startup_warned:
                self._startup_warned = True
                self.get_logger().warning(f"{text} for {waited:.0f} s now: check that "
                                          f"{', '.join(self.names)} are running and not stuck")
            else:
                self.get_logger().info(text)
            return
        self._startup_timeouts_since = None
        if str(exc) != self._startup_error:
            self._startup_error = str(exc)
            self.get_logger().error(f"start-up: {exc}; retrying")

    def _switch(self, old: str, target: str, requested_at: int) -> Generator[Future, Any, None]:
        p = self.params
        yield from self._ensure(target, "inactive")
        if self.last_cycle < 0 and old and self.count_publishers(topics.STATE) > 0:
            # A plant publishes /jlo/state while a controller drives, but no state has reached
            # this manager yet (its subscription still matching, e.g. nodes started under load):
            # the handover needs the cycle number. Wait for the first state instead of taking the
            # "no plant" path below, which would let the new controller drive from cycle 0 at once.
            seen = Future()
            self._state_waiters.append(seen)
            try:
                yield (seen, p.switch_timeout_s)
            except TimeoutError:
                raise SwitchError(f"a plant publishes {topics.STATE}, but none of its states reached the manager "
                                  f"within {p.switch_timeout_s} s: no cycle to hand over at") from None
            finally:
                if seen in self._state_waiters:
                    self._state_waiters.remove(seen)
        if self.last_cycle < 0 or not old:
            # No plant running (or nobody driving): nothing to hand over at a cycle boundary.
            if old:
                yield from self._ensure(old, "inactive")
            yield self._set_window(target, drive_from_cycle=0, drive_until_cycle=-1)
            yield from self._ensure(target, "active")
            self._publish_event(old, target, max(self.last_cycle, 0), requested_at, status="immediate")
            self._set_active(target)
            return
        # A's parameter service not matched at this moment is not yet a dead A (see _call): it is
        # dead at once only if nothing of it publishes /jlo/command any more; else it is asked.
        old_alive = self.clients_[old].set_parameters.service_is_ready() or \
            bool(self._command_endpoints(self.clients_[old].source))
        k = 0
        if old_alive:
            for _attempt in range(p.max_attempts):
                k = self.last_cycle + p.switch_lead_cycles
                try:
                    res = (yield self._set_window(old, drive_until_cycle=k)).results[0]
                except (TimeoutError, SwitchError):
                    # A killed process stays "discovered" until its DDS lease expires: a controller
                    # that does not answer (or whose service never matched) is taken for dead (if it
                    # was only stalled and speaks again, the drive sees two sources and stops the
                    # motor: a safe outcome).
                    self.get_logger().warning(f"'{old}' does not answer; taking it for dead")
                    old_alive = False
                    k = 0
                    break
                if res.successful:
                    break
                self.get_logger().info(f"'{old}' cannot stop before cycle {k} ({res.reason}); trying later")
            else:
                raise SwitchError(f"'{old}' kept passing the handover cycle ({p.max_attempts} tries)")
        else:
            k = 0  # nobody to hand over from: drive from the next state on
        try:
            res = (yield self._set_window(target, drive_from_cycle=k, drive_until_cycle=-1)).results[0]
            if not res.successful:
                raise SwitchError(f"'{target}' refused the window: {res.reason}")
            self._watch_commands()
            endpoints = self._command_endpoints(self.clients_[target].source)
            if len(endpoints) > 1:
                raise SwitchError(f"{len(endpoints)} nodes named '{target}' publish {topics.COMMAND}: the "
                                  "handover cannot tell them apart (give every controller its own name)")
            waiter = Future()
            self._command_waiters.append((k, self.clients_[target].source, waiter))
            yield from self._ensure(target, "active")
        except Exception:
            if old_alive:
                yield self._set_window(old, drive_until_cycle=-1)  # A keeps driving
            raise
        self._publish_event(old, target, k if old_alive else max(self.last_cycle, 0), requested_at,
                            status="announced" if old_alive else "takeover")
        first = yield (waiter, p.switch_timeout_s)
        self.get_logger().info(f"switched {old} -> {target}: first command for cycle {first} (announced {k})")
        self._set_active(target)
        if old_alive:
            yield from self._ensure(old, "inactive")
        else:
            self.states[old] = "unknown"

    def _watch_commands(self) -> None:
        # Created once and kept (commands outside a switch return at once in _on_command):
        # destroying a subscription from inside the executor's callbacks is not safe with the
        # EventsExecutor of rclpy 7.1.6.
        if self._sub_cmd is None:
            self._sub_cmd = GidSubscription(self, JointState, topics.COMMAND, qos_profile(topics.CYCLE_SUB_QOS),
                                            self._on_command)

    def _stop_watching_commands(self) -> None:
        self._command_waiters.clear()

    def destroy_node(self) -> None:
        sub = getattr(self, "_sub_cmd", None)  # absent when __init__ failed on a parameter
        if sub is not None:
            self._command_waiters.clear()
            sub.destroy()
            self._sub_cmd = None
        super().destroy_node()

    # ---- events -----------------------------------------------------------------------------
    def _publish_event(self, old: str, target: str, cycle: int, requested_at: int, *,
                       level: bytes = DiagnosticStatus.OK, status: str, message: str = "") -> None:
        stamp_ns = cycle * self.period_ns if cycle >= 0 else -1
        values = {"from": old, "to": target, "cycle": str(cycle), "stamp_ns": str(stamp_ns),
                  "requested_at_cycle": str(requested_at), "status": status}
        msg = DiagnosticStatus(level=level, name=EVENT_NAME, hardware_id=self.get_fully_qualified_name(),
                               message=message or f"{old or '(none)'} -> {target} from cycle {cycle} ({status})",
                               values=[KeyValue(key=k, value=v) for k, v in values.items()])
        self._pub_event.publish(msg)
        if level == DiagnosticStatus.OK:
            self.switches.append(values)


def main(argv: list[str] | None = None) -> int:
    from .ros_common import fail, init_ros, spin_events

    usage = ("usage: ros2 run jlo_controller manager [--ros-args -p controllers:=[a,b] -p initial_controller:=a "
             "-p load:=[pd_star,feedback_linearizing] ...]\n  switch with: ros2 run jlo_controller switch <name>")
    code, _args, _pos = init_ros("manager", argv, usage)
    if code is not None:
        return code
    import rclpy

    from .controller_node import ControllerNode
    from .errors import UnknownControllerError

    nodes: list[Any] = []
    try:
        manager = ManagerNode()
        nodes.append(manager)
        for name, kind in manager.params.loaded:
            cli = ["--ros-args"]
            for f in manager.params.params_files:
                cli += ["--params-file", f]
            nodes.append(ControllerNode(kind, node_name=name, cli_args=cli, use_global_arguments=False))
    except (ParameterError, UnknownControllerError) as exc:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return fail("manager", str(exc))
    except Exception as exc:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return fail("manager", f"{type(exc).__name__}: {exc}")
    spin_events(nodes)
    return 0


if __name__ == "__main__":
    from .entry_points import manager

    raise SystemExit(manager())
