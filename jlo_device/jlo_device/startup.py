"""The start-up of a device node's executable (``ros2 run jlo_sim plant``, ``ros2 run jlo_hw
ads_bridge``): one function both mains call, so that the two behave the same to a user.

:func:`run_device` takes the command line as rcl does (``--ros-args`` blocks, params files),
answers ``-h``/``--help`` with the usage, refuses any other argument outside ``--ros-args``,
initialises rclpy without its signal handlers (:func:`jlo_msgs_py.termination.init_rclpy`), builds
the node and hands it with an ``EventsExecutor`` to the caller's loop inside
:func:`jlo_msgs_py.termination.hold`, then destroys the node and shuts rclpy down. Every start-up
error that is the user's (a malformed ``--ros-args``, an unreadable params file, a stray argument,
an invalid parameter, whatever the node's constructor raises) is one line ``<prog>: error: ...``
on stderr and exit code 2, never a traceback.

The caller's ``main`` keeps the signal layer's decorator
(:func:`jlo_msgs_py.termination.entry_point`); this module imports only the standard library and
the signal layer at import time (the heavy imports happen inside :func:`run_device`, after the
layer is installed).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from jlo_msgs_py import termination

EXIT_USAGE = 2


def first_line(exc: BaseException) -> str:
    """The first line of an exception's text (its type's name when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def fail(prog: str, message: str) -> int:
    """Print ``<prog>: error: <message>`` on stderr; the exit code 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run_device(prog: str, usage: str, argv: list[str] | None, make_node: Callable[[], Any],
               run: Callable[[Any, Any], None], *, expected: tuple[type[BaseException], ...] = ()) -> int:
    """The whole life of a device executable (see the module docstring): ``make_node()`` builds
    the node (after ``rclpy`` is initialised); ``run(node, executor)`` is its loop, called inside
    :func:`termination.hold` (a signal ends it; the node is then destroyed in order).

    ``expected``: the exceptions of ``make_node`` whose text is the message (a parameter or link
    error); any other exception is reported with its type's name (e.g. rclpy refusing a parameter
    value's type). Returns the exit code (0, or 2 for a start-up error)."""
    args = list(sys.argv if argv is None else argv)
    import rclpy
    from rclpy.utilities import remove_ros_args

    try:
        extra = remove_ros_args(args)[1:]
    except Exception as exc:  # rcl refuses malformed --ros-args / unreadable params files
        from jlo_msgs_py.ros_params import rcl_args_error

        return fail(prog, rcl_args_error(exc, args))
    if extra and extra[0] in ("-h", "--help"):
        print(usage)
        return 0
    if extra:
        return fail(prog, f"unexpected argument(s) {' '.join(extra)} (parameters go after --ros-args: "
                          "-p name:=value or --params-file FILE)")
    try:
        termination.init_rclpy(args)  # the entry point owns SIGINT/SIGTERM (docs/signals.md)
    except Exception as exc:  # rcl refuses malformed --ros-args / params files
        from jlo_msgs_py.ros_params import rcl_args_error

        return fail(prog, rcl_args_error(exc, args))

    from jlo_msgs_py.config import ParameterError
    from rclpy.experimental import EventsExecutor

    try:
        node = make_node()
    except (ParameterError, *expected) as exc:
        rclpy.try_shutdown()
        return fail(prog, first_line(exc))
    except Exception as exc:  # e.g. rclpy refusing a parameter value's type
        rclpy.try_shutdown()
        return fail(prog, f"{type(exc).__name__}: {first_line(exc)}")
    # EventsExecutor is several times faster per callback than SingleThreadedExecutor; its spin()
    # hangs in rclpy 7.1.6, so it is always driven by spin_once.
    executor = EventsExecutor()
    executor.add_node(node)
    with termination.hold():  # a signal from here on ends the loop; the node is torn down in order
        try:
            run(node, executor)
        finally:
            executor.shutdown(timeout_sec=0.0) if hasattr(executor, "shutdown") else None
            node.destroy_node()
            rclpy.try_shutdown()
    return 0
