"""``ros2 run jlo_sim plant [--ros-args --params-file FILE -p name:=value ...]``.

Start-up errors that are the user's (an invalid parameter value, an unreadable or malformed
params file, stray arguments) end with one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import sys

from jlo_msgs_py import termination

USAGE = ("usage: ros2 run jlo_sim plant [--ros-args --params-file FILE] [-p NAME:=VALUE ...]\n"
         "  parameters: plant.yaml groups (motor.*, spring.*, load.*, geometry.*, friction.*, gait.*, "
         "sensors.*) and node.* / drive.* (see docs/plant_node.md)")


def _fail(message: str) -> int:
    print(f"plant: error: {message}", file=sys.stderr)
    return 2


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _flush(node: object, timeout_s: float) -> bool:
    """``node.flush`` in slices, so that a signal during the wait ends it within one slice."""
    import time

    deadline = time.monotonic() + timeout_s
    while termination.ok():
        if node.flush(timeout_s=min(0.2, max(0.0, deadline - time.monotonic()))):  # type: ignore[attr-defined]
            return True
        if time.monotonic() >= deadline:
            return False
    return False


@termination.entry_point(termination.STOPPED)
def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv if argv is None else argv)
    import rclpy
    from rclpy.utilities import remove_ros_args

    try:
        extra = remove_ros_args(args)[1:]
    except Exception as exc:  # rcl refuses malformed --ros-args / unreadable params files
        return _fail(_first_line(exc))
    if extra and extra[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    if extra:
        return _fail(f"unexpected argument(s) {' '.join(extra)} (parameters go after --ros-args: "
                     "-p name:=value or --params-file FILE)")
    try:
        termination.init_rclpy(args)
    except Exception as exc:  # rcl refuses malformed --ros-args / params files
        return _fail(_first_line(exc))

    from jlo_msgs_py.config import ParameterError
    from rclpy.experimental import EventsExecutor

    from jlo_sim.node import PlantNode

    try:
        node = PlantNode()
    except ParameterError as exc:
        rclpy.try_shutdown()
        return _fail(str(exc))
    except Exception as exc:  # e.g. rclpy refusing a parameter value's type
        rclpy.try_shutdown()
        return _fail(f"{type(exc).__name__}: {exc}")
    # EventsExecutor is several times faster per callback than SingleThreadedExecutor; its spin()
    # hangs in rclpy 7.1.6, so it is always driven by spin_once.
    executor = EventsExecutor()
    executor.add_node(node)
    with termination.hold():  # a signal from here on ends the loop; the node is torn down in order
        try:
            if node.node_params.mode == "realtime":
                node.spin_realtime(executor, until=termination.stopping)
            else:
                while termination.ok() and not node.finished:
                    executor.spin_once(timeout_sec=0.1)
            # max_cycles reached: hand the last cycles over before the process (and its DDS writer
            # history) goes away, or a recorder misses them.
            # Keep-all in lock-step: a subscriber may be thousands of samples behind, so give
            # it longer to catch up than in realtime (the wait ends as soon as everything is acknowledged).
            lossless = node.node_params.mode == "lockstep" and node.node_params.lockstep_keep_all
            if node.finished and not _flush(node, 30.0 if lossless else 2.0):
                node.get_logger().warning("exiting before every subscriber acknowledged the last cycles")
        finally:
            executor.shutdown(timeout_sec=0.0) if hasattr(executor, "shutdown") else None
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
