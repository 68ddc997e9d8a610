"""``ros2 run jlo_msgs_py foxglove_bridge [--ros-args -p port:=8765 ...]``: the live view's server.

Serves the graph of its namespace (``--ros-args -r __ns:=/left``: the left stack only) on
``ws://127.0.0.1:8765``; open it in Foxglove or Lichtblick ("Open connection", Foxglove
WebSocket) and import ``docs/foxglove/jlo.json`` (docs/foxglove.md). A bad parameter or a port in
use is one line on stderr and exit status 2; SIGINT/SIGTERM stop it cleanly.
"""

from __future__ import annotations

import sys

from .. import termination

PROG = "foxglove_bridge"
USAGE = (f"usage: ros2 run jlo_msgs_py {PROG} [--ros-args -p address:=127.0.0.1 -p port:=8765 "
         "-p use_sim_time:=true -r __ns:=/NS ...]\n"
         "  serves the ROS graph of its namespace to Foxglove / Lichtblick over WebSocket (docs/foxglove.md)")


def lower_priority(nice: int) -> None:
    """Raise the niceness of every thread of this process by ``nice`` (DDS's, the server's, the
    sender's: Linux keeps it per thread, and each inherits it from the thread that started it)."""
    import os

    if nice <= 0:
        return
    for tid in os.listdir("/proc/self/task"):
        try:
            os.setpriority(os.PRIO_PROCESS, int(tid), min(19, os.getpriority(os.PRIO_PROCESS, int(tid)) + nice))
        except OSError:  # a thread that ended meanwhile
            pass


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


@termination.entry_point(termination.STOPPED)
def main(argv: list[str] | None = None) -> int:
    import logging

    import rclpy
    from rclpy.utilities import remove_ros_args

    args = list(sys.argv if argv is None else argv)
    try:
        extra = remove_ros_args(args)[1:]
    except Exception as exc:  # noqa: BLE001 - rcl refuses malformed --ros-args
        return _fail(str(exc).strip().splitlines()[0])
    if extra and extra[0] in ("-h", "--help"):
        print(USAGE)
        return 0
    if extra:
        return _fail(f"unexpected argument(s) {' '.join(extra)} (parameters go after --ros-args: -p name:=value)")
    # foxglove-sdk logs through Python's logging (client connects, full outboxes, bad requests)
    logging.basicConfig(level=logging.WARNING, format="[%(name)s] %(levelname)s: %(message)s")
    logging.getLogger("foxglove").setLevel(logging.INFO)
    try:
        termination.init_rclpy(args)  # without rclpy's signal handlers: the entry point owns them
    except Exception as exc:  # noqa: BLE001
        return _fail(str(exc).strip().splitlines()[0])
    from rclpy.experimental import EventsExecutor

    from ..config import ParameterError
    from .bridge import FoxgloveBridge

    try:
        node = FoxgloveBridge()
    except (ParameterError, RuntimeError) as exc:
        rclpy.try_shutdown()
        return _fail(str(exc))
    lower_priority(node.params.nice)
    ex = EventsExecutor()
    ex.add_node(node)
    with termination.hold():
        try:
            while termination.ok():
                ex.spin_once(timeout_sec=0.1)
        finally:
            node.close()
            rclpy.try_shutdown()
    return 0
