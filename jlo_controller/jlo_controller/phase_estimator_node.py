"""``ros2 run jlo_controller phase_estimator``: publishes /jlo/gait/phase_estimate once per /jlo/state.

A thin shell around :class:`jlo_controller.core.phase_estimator.PhaseEstimator`:
on /jlo/state k it steps the estimator with ``t = stamp_k * 1e-9`` and the ankle angle and velocity
(position[1], velocity[1]), and publishes the estimate stamped with state k, in the layout of
/jlo/gait/phase (x = phase [0, 1), y = stride index, z = stride period s; NaN until the first
push-off). The offline path (``plant_estimated_phases``) loops the same compiled step, so both give
the same numbers bit for bit.

A state that arrives again (the plant re-sends an unanswered state) is answered with the same
estimate, without stepping the estimator twice; a stamp that goes back (the plant started over)
resets it.

``node.realtime_priority`` (-1 = as the plant, 0 = none, 1-99) as the controllers
(:mod:`jlo_controller.scheduling`): on a realtime plant the estimate is part of a controller's
cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import Vector3Stamped
from jlo_msgs_py.callbacks import shutdown_safe
from jlo_msgs_py.config import load
from rclpy.node import Node
from sensor_msgs.msg import JointState

from jlo_msgs_py import convert, topics

from .cdr import decode_joint_state
from .core.phase_estimator import PhaseEstimator, PhaseEstimatorParams
from .ros_common import NODE_KWARGS, declare_dataclass, overrides_of, qos_profile, schema_names, split_groups
from .scheduling import priority_param

NODE_NAME = "phase_estimator"


@dataclass(frozen=True)
class ShellNodeParams:
    """The node's own parameters (``node.*``)."""

    realtime_priority: int = priority_param()


@dataclass(frozen=True)
class ShellParams:
    node: ShellNodeParams = field(default_factory=ShellNodeParams)


class PhaseEstimatorNode(Node):
    """See the module docstring. Raises ParameterError on bad parameters."""

    scheduling: Any = None  # set by follow_plant in the executable (jlo_controller/scheduling.py)

    def __init__(self, *, node_name: str = NODE_NAME, context: Any = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Any] | None = None, namespace: str | None = None,
                 use_global_arguments: bool = True) -> None:
        super().__init__(node_name, context=context, cli_args=cli_args, namespace=namespace,
                         parameter_overrides=parameter_overrides, use_global_arguments=use_global_arguments,
                         **NODE_KWARGS)
        try:
            over = overrides_of(self, schema_names(ShellParams) | schema_names(PhaseEstimatorParams), cli_args,
                                use_global_arguments)
            shell_part, core_part = split_groups(over, ("node",))
            self.shell = load(ShellParams, shell_part).node
            self.params: PhaseEstimatorParams = load(PhaseEstimatorParams, core_part)
            declare_dataclass(self, self.shell, "node.", read_only=True)
            declare_dataclass(self, self.params, read_only=True)
        except BaseException:
            self.destroy_node()
            raise
        self.estimator = PhaseEstimator(self.params)
        self.published = 0
        self._last_stamp = -1
        self._last: Vector3Stamped | None = None
        q = qos_profile(topics.CYCLE_SUB_QOS)
        self._pub = self.create_publisher(Vector3Stamped, topics.GAIT_PHASE_ESTIMATE,
                                          qos_profile(topics.spec(topics.GAIT_PHASE_ESTIMATE).qos))
        self.create_subscription(JointState, topics.STATE, shutdown_safe(self.context, self._on_state), q, raw=True)
        self.estimator.update(0.0, 0.0, 0.0)  # compile (or load the numba cache) before the first cycle
        self.estimator.reset()
        self.get_logger().info(f"gait-phase estimate from the ankle on {topics.GAIT_PHASE_ESTIMATE} (push-off at "
                               f"phase {self.params.event_phase:g})")

    def _on_state(self, raw: bytes) -> None:
        if self.scheduling is not None and self.scheduling.hold(self._on_state, raw):
            return  # the process's real-time set-up is not done (jlo_controller/scheduling.py)
        stamp, position, velocity, _ = decode_joint_state(raw)
        if stamp == self._last_stamp and self._last is not None:
            self._pub.publish(self._last)  # a re-sent state: the same answer
            return
        if stamp < self._last_stamp:
            self.estimator.reset()  # the plant started over
        self._last_stamp = stamp
        phase, stride, period = self.estimator.update(stamp * 1e-9, position[1], velocity[1])
        msg = convert.gait_to_msg(stamp, phase, 0, period)
        msg.vector.y = stride  # NaN before the first push-off (gait_to_msg takes an int)
        self._last = msg
        self._pub.publish(msg)
        self.published += 1


def main(argv: list[str] | None = None) -> int:
    from .ros_common import fail, init_ros, spin_events

    usage = ("usage: ros2 run jlo_controller phase_estimator [--ros-args --params-file FILE -p NAME:=VALUE ...]\n"
             "  parameters: event_phase, level_fraction, initial_level_rad, initial_stride_period_s, "
             "min_stride_period_s, max_stride_period_s, average_strides, refractory_fraction, "
             "node.realtime_priority (docs/controllers.md)")
    code, _args, _pos = init_ros("phase_estimator", argv, usage)
    if code is not None:
        return code
    import rclpy
    from jlo_msgs_py.config import ParameterError

    try:
        node = PhaseEstimatorNode()
    except ParameterError as exc:
        rclpy.try_shutdown()
        return fail("phase_estimator", str(exc))
    except Exception as exc:
        rclpy.try_shutdown()
        return fail("phase_estimator", f"{type(exc).__name__}: {exc}")
    from .scheduling import follow_plant

    scheduling = follow_plant(node, node.shell.realtime_priority)
    try:
        spin_events(node)
    finally:
        scheduling.restore()
    return 0


if __name__ == "__main__":
    from .entry_points import phase_estimator

    raise SystemExit(phase_estimator())
