"""``ros2 run jlo_controller reference``: publishes /jlo/reference once per control cycle.

A thin shell around :class:`jlo_controller.core.references.Reference`: the value for cycle k is
``reference_value(t_k, ...)`` with ``t_k = stamp_k * 1e-9``, the same compiled scalar function the
offline path samples, so both give the same numbers bit for bit.

Lock-step by construction: the node publishes in response to the plant, stamped with the cycle
the value belongs to, so every controller sees reference k together with state k.

* Time-based shapes: on /jlo/state k it publishes the references of cycles k .. k + lead (those
  not yet sent). With ``node.lead_cycles`` >= 1 the reference of a cycle is already at the
  controller when that cycle's state arrives, so the reference adds no latency to the loop.
* Gait-triggered pulses need the gait phase of the cycle: the reference of cycle k is published
  on /jlo/gait/phase k (lead 0), or with ``pulses.phase_source: estimate`` on
  /jlo/gait/phase_estimate k (the ``phase_estimator`` node's estimate from /jlo/state k).

A state that arrives again (the plant re-sends an unanswered state) makes the node publish that
cycle's reference again, in case it was the reference that got lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from jlo_model.params import PlantParams
from jlo_msgs_py.backpressure import publish_acked
from jlo_msgs_py.callbacks import shutdown_safe
from jlo_msgs_py.config import load, param
from rclpy.node import Node
from sensor_msgs.msg import JointState

from jlo_msgs_py import topics

from .cdr import ReferenceWriter, decode_joint_state, is_plain_cdr_le, stamp_ns
from .core.references import Reference, ReferenceParams
from .ros_common import NODE_KWARGS, declare_dataclass, overrides_of, qos_profile, schema_names, split_groups
from .scheduling import priority_param

NODE_NAME = "reference"
NO_GAIT_WARN_STATES = 50  # states without a gait phase before the node checks that anybody publishes one


@dataclass(frozen=True)
class ReferenceNodeParams:
    """Parameters of the reference node's shell (ROS parameters ``node.*``)."""

    lead_cycles: int = param(1, lo=0, hi=1000,
                             doc="time-based shapes: publish this many cycles ahead of the newest state (0 = "
                                 "strictly on state k); gait-triggered pulses always use 0")
    control_rate_hz: float = param(PlantParams().control_rate_hz, lo=100.0, hi=4000.0,
                                   doc="control rate of the plant [Hz] (stamp of the cycles ahead)")
    horizon_cycles: int = param(0, lo=0, hi=100000,
                                doc="publish /jlo/reference/horizon, tau_des of the next H cycles, with "
                                    "each reference (0 = off; time-based shapes only)")
    realtime_priority: int = priority_param()

    @property
    def period_ns(self) -> int:
        return int(round(1e9 / self.control_rate_hz))


@dataclass(frozen=True)
class ShellParams:
    node: ReferenceNodeParams = field(default_factory=ReferenceNodeParams)


class ReferenceNode(Node):
    """See the module docstring. Raises ParameterError / TorqueReferenceError on bad parameters."""

    scheduling: Any = None  # set by follow_plant in the executable (jlo_controller/scheduling.py)

    def __init__(self, *, node_name: str = NODE_NAME, context: Any = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Any] | None = None, namespace: str | None = None,
                 use_global_arguments: bool = True) -> None:
        super().__init__(node_name, context=context, cli_args=cli_args, namespace=namespace,
                         parameter_overrides=parameter_overrides, use_global_arguments=use_global_arguments,
                         **NODE_KWARGS)
        try:
            over = overrides_of(self, schema_names(ShellParams) | schema_names(ReferenceParams), cli_args,
                                use_global_arguments)
            shell_part, ref_part = split_groups(over, ("node",))
            self.shell = load(ShellParams, shell_part).node
            self.params: ReferenceParams = load(ReferenceParams, ref_part)
            self.reference = Reference(self.params)  # reads a CSV profile: errors surface here
            declare_dataclass(self, self.shell, "node.", read_only=True)
            declare_dataclass(self, self.params, read_only=True)
        except BaseException:
            self.destroy_node()
            raise
        self.period_ns = self.shell.period_ns
        self.gait_triggered = self.reference.needs_gait_phase
        self.lead = 0 if self.gait_triggered else self.shell.lead_cycles
        self.published = 0
        self._writer = ReferenceWriter()
        self._last_state_stamp = -1
        self._next_stamp = -1  # first stamp not published yet (time-based shapes)
        self._last_gait: tuple[int, float, float] | None = None
        self._states_without_gait = 0
        self._warned_no_gait = False
        q = qos_profile(topics.CYCLE_SUB_QOS)
        # keep-all: a recorder beside a lock-step run misses no reference
        self._pub = self.create_publisher(JointState, topics.REFERENCE, qos_profile(topics.spec(topics.REFERENCE).qos))
        self._horizon = _HorizonCache(self.reference, self.shell.horizon_cycles, self.period_ns)
        self._hpub = None
        if self.shell.horizon_cycles > 0 and not self.gait_triggered:
            from std_msgs.msg import Float64MultiArray

            from .horizon_io import HorizonWriter

            self._hwriter = HorizonWriter(self.shell.horizon_cycles)
            self._hpub = self.create_publisher(Float64MultiArray, topics.REFERENCE_HORIZON,
                                               qos_profile(topics.spec(topics.REFERENCE_HORIZON).qos))
        elif self.shell.horizon_cycles > 0:
            self.get_logger().warning(f"no {topics.REFERENCE_HORIZON} for gait-triggered pulses (their future "
                                      "depends on the wearer's gait phase)")
        ctx = self.context
        self.create_subscription(JointState, topics.STATE, shutdown_safe(ctx, self._on_state), q,
                                 raw=True)  # only the stamp
        if self.gait_triggered:
            # pulses.phase_source: the plant's true phase or the controller side's estimate
            gait_topic = topics.GAIT_PHASE_ESTIMATE if self.reference.needs_phase_estimate else topics.GAIT_PHASE
            self._gait_topic = gait_topic
            self.create_subscription(Vector3Stamped, gait_topic, shutdown_safe(ctx, self._on_gait), q)
        self.reference.at(0.0, 0.0, 1.0)  # compile (or load the numba cache) before the first cycle
        self.get_logger().info(f"reference '{self.params.shape}'"
                               + (" triggered at gait phase " + f"{self.params.pulses.trigger_phase:g}"
                                  + f" ({self.params.pulses.phase_source})"
                                  if self.gait_triggered else f", {self.lead} cycle(s) ahead"))

    def publish_reference(self, stamp_ns: int, phase: float = math.nan, stride_period_s: float = math.nan) -> None:
        tau, dtau = self.reference.at(stamp_ns * 1e-9, phase, stride_period_s)
        if self._hpub is not None:  # first, so it is at the controller when reference k is
            publish_acked(self, self._hpub,
                          self._hwriter.serialize(stamp_ns, self._horizon.values(stamp_ns // self.period_ns)))
        publish_acked(self, self._pub, self._writer.serialize(stamp_ns, tau, dtau))
        self.published += 1

    def _on_state(self, raw: bytes) -> None:
        if self.scheduling is not None and self.scheduling.hold(self._on_state, raw):
            return  # the process's real-time set-up is not done (jlo_controller/scheduling.py)
        stamp = stamp_ns(raw) if is_plain_cdr_le(raw) else decode_joint_state(raw)[0]
        resent = stamp == self._last_state_stamp
        if stamp < self._last_state_stamp:
            self._next_stamp = -1  # the plant started over
        self._last_state_stamp = stamp
        if self.gait_triggered:
            g = self._last_gait
            if g is None and not self._warned_no_gait:
                self._states_without_gait += 1
                if self._states_without_gait >= NO_GAIT_WARN_STATES and self.count_publishers(self._gait_topic) == 0:
                    self._warned_no_gait = True
                    hint = ("start `ros2 run jlo_controller phase_estimator`" if self.reference.needs_phase_estimate
                            else "only the simulated plant publishes the true phase, which no exoskeleton has: use "
                                 "pulses.phase_source:=estimate with `ros2 run jlo_controller phase_estimator`")
                    self.get_logger().warning(f"pulses.phase_source: {self.params.pulses.phase_source}, but nobody "
                                              f"publishes {self.resolve_topic_name(self._gait_topic)}: no "
                                              f"reference is published until it comes; {hint}")
            if resent and g is not None and g[0] == stamp:
                self.publish_reference(*g)
            return
        if resent:
            for i in range(self.lead + 1):
                self.publish_reference(stamp + i * self.period_ns)
            return
        start = stamp if self._next_stamp < 0 or self._next_stamp < stamp else self._next_stamp
        last = stamp + self.lead * self.period_ns
        s = start
        while s <= last:
            self.publish_reference(s)
            s += self.period_ns
        self._next_stamp = max(self._next_stamp, last + self.period_ns)

    def _on_gait(self, msg: Vector3Stamped) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._last_gait = (stamp, msg.vector.x, msg.vector.z)
        self.publish_reference(stamp, msg.vector.x, msg.vector.z)


class _HorizonCache:
    """tau_des of cycles c .. c+H-1, one new value per consecutive cycle. Every value is
    ``reference.at(stamp * 1e-9)`` of its own cycle, what /jlo/reference carries for that cycle and
    what :func:`jlo_controller.core.preview.horizon_values` gives offline (the same compiled function)."""

    def __init__(self, reference: Reference, n: int, period_ns: int) -> None:
        self.reference = reference
        self.n = n
        self.period_ns = period_ns
        self.first = -2
        self.arr = np.zeros(n)

    def _at(self, cycle: int) -> float:
        return self.reference.at(float(cycle * self.period_ns) * 1e-9)[0]

    def values(self, cycle: int) -> Any:
        a = self.arr
        if cycle == self.first + 1 and self.n:
            a[:-1] = a[1:]
            a[-1] = self._at(cycle + self.n - 1)
        elif cycle != self.first:
            for i in range(self.n):
                a[i] = self._at(cycle + i)
        self.first = cycle
        return a


def main(argv: list[str] | None = None) -> int:
    from .ros_common import fail, init_ros, spin_events

    usage = ("usage: ros2 run jlo_controller reference [--ros-args --params-file FILE -p NAME:=VALUE ...]\n"
             "  parameters: shape, offset_nm, pulses.*, step.*, sine.*, chirp.*, csv.*, node.* "
             "(see docs/controllers.md)")
    code, _args, _pos = init_ros("reference", argv, usage)
    if code is not None:
        return code
    import rclpy
    from jlo_msgs_py.config import ParameterError

    from .errors import TorqueReferenceError

    try:
        node = ReferenceNode()
    except (ParameterError, TorqueReferenceError) as exc:
        rclpy.try_shutdown()
        return fail("reference", str(exc))
    except Exception as exc:
        rclpy.try_shutdown()
        return fail("reference", f"{type(exc).__name__}: {exc}")
    from .scheduling import follow_plant

    scheduling = follow_plant(node, node.shell.realtime_priority)
    try:
        spin_events(node)
    finally:
        scheduling.restore()
    return 0


if __name__ == "__main__":
    from .entry_points import reference

    raise SystemExit(reference())
