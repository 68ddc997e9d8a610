"""``ros2 run jlo_msgs_py foxglove_bridge [--ros-args -p port:=8765 ...]``: the live view's server.

Serves the graph of its namespace (``--ros-args -r __ns:=/left``: the left stack only) on
``ws://127.0.0.1:8765``; open it in Foxglove or Lichtblick ("Open connection", Foxglove
WebSocket) and import ``docs/foxglove/jlo.json`` (docs/foxglove.md). A bad parameter or a port in
use is one line on stderr and exit status 2; SIGINT/SIGTERM stop it cleanly.
"""

from __future__ import annotations

import sys

from ..callbacks import try_shutdown_quietly

PROG = "foxglove_bridge"
USAGE = (f"usage: ros2 run jlo_msgs_py {PROG} [--ros-args -p address:=127.0.0.1 -p port:=8765 "
         "-p use_sim_time:=true -r __ns:=/NS ...]\n"
         "  serves the ROS graph of its namespace to Foxglove / Lichtblick over WebSocket (docs/foxglove.md)")


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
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
    import logging

    # foxglove-sdk logs through Python's logging (client connects, full outboxes, bad requests)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s [%(name)s] %(levelname)s: %(message)s")
    logging.getLogger("foxglove").setLevel(logging.INFO)
    from ..termination import sigterm_like_sigint

    sigterm_like_sigint()  # before rclpy.init: SIGTERM then stops the bridge as Ctrl-C does
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001
        return _fail(str(exc).strip().splitlines()[0])
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from ..config import ParameterError
    from .bridge import FoxgloveBridge

    try:
        node = FoxgloveBridge()
    except (ParameterError, RuntimeError) as exc:
        try_shutdown_quietly()
        return _fail(str(exc))
    except KeyboardInterrupt:
        try_shutdown_quietly()
        return 0
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            import traceback

            traceback.print_exc()  # now: the shutdown below may take a while
            raise
    finally:
        node.close()
        try_shutdown_quietly()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
