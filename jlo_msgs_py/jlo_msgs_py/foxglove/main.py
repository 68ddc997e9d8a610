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


def lower_priority(nice: int, idle: bool) -> None:
    """Every thread of this process (DDS's, the server's, the pump; Linux keeps both
    per thread, and a thread started later inherits them from the thread that starts it) to the
    idle scheduling class (``idle``) and ``nice`` more niceness; and this process's autogroup to
    niceness ``nice`` when no other process of its session works (:func:`alone_in_session`).

    Where the kernel groups processes by session (autogroups, the default of desktop Linux:
    ``/proc/sys/kernel/sched_autogroup_enabled``), the CPU is shared between the groups first:
    the threads' class and niceness count only inside the bridge's own group, and a bridge started
    in a terminal of its own competes with the loop's processes (other sessions) as an equal. So
    its group's niceness is the one that holds it back; inside a shared session (a launch file
    that starts the stack and the bridge) the threads' class and niceness do: a waking thread of
    the normal class preempts an idle-class thread at once."""
    import os

    for tid in os.listdir("/proc/self/task"):
        try:
            if idle:
                os.sched_setscheduler(int(tid), os.SCHED_IDLE, os.sched_param(0))
            if nice > 0:
                os.setpriority(os.PRIO_PROCESS, int(tid), min(19, os.getpriority(os.PRIO_PROCESS, int(tid)) + nice))
        except OSError:  # a thread that ended meanwhile
            pass
    if nice > 0 and alone_in_session():
        try:
            with open("/proc/self/autogroup", "w") as f:
                f.write(str(nice))
        except OSError:  # no autogroups (kernel option), or not permitted: the threads' priority only
            pass


def alone_in_session() -> bool:
    """True when every other process of this process's session is one of its ancestors (``ros2
    run``, the shell that started it): its autogroup is then its own, and its niceness slows
    nothing else."""
    import os

    ancestors, pid = set(), os.getpid()
    while pid > 1:
        ancestors.add(pid)
        try:
            with open(f"/proc/{pid}/stat") as f:
                pid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            break
    sid = os.getsid(0)
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) not in ancestors:
            try:
                if os.getsid(int(entry)) == sid:
                    return False
            except OSError:  # gone meanwhile
                continue
    return True


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


@termination.entry_point(termination.STOPPED)
def main(argv: list[str] | None = None) -> int:
    import logging

    import rclpy
    from rclpy.utilities import remove_ros_args

    from ..ros_params import rcl_args_error

    args = list(sys.argv if argv is None else argv)
    try:
        extra = remove_ros_args(args)[1:]
    except Exception as exc:  # noqa: BLE001 - rcl refuses malformed --ros-args (a params file it cannot read, ...)
        return _fail(rcl_args_error(exc, args))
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
    except Exception as exc:  # noqa: BLE001 - rcl refuses the arguments
        return _fail(rcl_args_error(exc, args))
    from rclpy.experimental import EventsExecutor

    from ..config import ParameterError
    from .bridge import FoxgloveBridge

    try:
        node = FoxgloveBridge()
    except (ParameterError, RuntimeError) as exc:
        rclpy.try_shutdown()
        return _fail(str(exc))
    lower_priority(node.params.nice, node.params.sched_idle)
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
