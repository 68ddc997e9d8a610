"""``ros2 run jlo_hw ads_bridge [--ros-args --params-file FILE -p name:=value ...]``.

Start-up errors are one line on stderr and exit code 2, never a traceback: an invalid parameter,
a bad symbol map, an unreachable PLC, a wrong AMS Net ID or port, a PLC not in RUN, a symbol
missing or of the wrong type. SIGINT/SIGTERM stop it cleanly; on the way out it writes zero with
the drive disabled.
"""

from __future__ import annotations

import sys

from jlo_msgs_py import termination

USAGE = ("usage: ros2 run jlo_hw ads_bridge [--ros-args --params-file FILE] [-p NAME:=VALUE ...]\n"
         "  parameters: ads.* (ams_net_id, ip_address, tcp_port, ams_port, symbol_map_file, ...), node.*, "
         "limits.*, drive.* (docs/hardware.md)")


def _fail(message: str) -> int:
    print(f"ads_bridge: error: {message}", file=sys.stderr)
    return 2


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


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
        return _fail(f"unexpected argument(s) {' '.join(extra)} (parameters go after --ros-args)")
    try:
        termination.init_rclpy(args)  # the entry point owns SIGINT/SIGTERM (docs/signals.md)
    except Exception as exc:
        return _fail(_first_line(exc))

    from jlo_msgs_py.config import ParameterError
    from rclpy.experimental import EventsExecutor

    from .ads_link import LinkError
    from .bridge_node import AdsBridgeNode

    try:
        node = AdsBridgeNode()
    except (ParameterError, LinkError) as exc:
        rclpy.try_shutdown()
        return _fail(_first_line(exc))
    except Exception as exc:  # e.g. rclpy refusing a parameter value's type
        rclpy.try_shutdown()
        return _fail(f"{type(exc).__name__}: {_first_line(exc)}")
    executor = EventsExecutor()
    executor.add_node(node)
    with termination.hold():  # a signal ends the loop; destroy_node writes zero, drive disabled
        try:
            node.spin_realtime(executor, until=termination.stopping)
        finally:
            executor.shutdown(timeout_sec=0.0) if hasattr(executor, "shutdown") else None
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
