"""``ros2 run jlo_sim plant [--ros-args --params-file FILE -p name:=value ...]``.

Start-up errors that are the user's (an invalid parameter value, an unreadable or malformed
params file, stray arguments) end with one line on stderr and exit code 2, never a traceback
(:func:`jlo_device.startup.run_device`, the same start-up as the ADS bridge's).
"""

from __future__ import annotations

from typing import Any

from jlo_msgs_py import termination

USAGE = ("usage: ros2 run jlo_sim plant [--ros-args --params-file FILE] [-p NAME:=VALUE ...]\n"
         "  parameters: plant.yaml groups (motor.*, spring.*, load.*, geometry.*, friction.*, gait.*, "
         "sensors.*) and node.* / drive.* (see docs/plant_node.md)")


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
    from jlo_device.startup import run_device

    def make_node() -> object:
        from jlo_sim.node import PlantNode

        return PlantNode()

    return run_device("plant", USAGE, argv, make_node, _run)


def _run(node: Any, executor: Any) -> None:
    from jlo_msgs_py import cpu_latency

    with cpu_latency.held(node.node_params.cpu_wakeup_latency_us, node.get_logger().info):
        _loop(node, executor)


def _loop(node: Any, executor: Any) -> None:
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


if __name__ == "__main__":
    raise SystemExit(main())
