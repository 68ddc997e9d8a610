"""Entry points of the controller nodes.

``ros2 run jlo_controller pd_star [--ros-args ...]``, ``ros2 run jlo_controller feedback_linearizing``,
``pd_star_ilc`` and ``fl_ilc`` (the learning versions, issue 11) and, for any registered controller
(entry point group ``jlo_controller.controllers``),
``ros2 run jlo_controller controller <name> [--ros-args ...]``. Parameters: the controller's own
(see its YAML in ``jlo_controller/config``) plus ``node.*`` and ``handover.*`` (docs/controllers.md).
A user error (invalid parameter, unknown controller) prints one line and exits with status 2.
"""

from __future__ import annotations

from .ros_common import fail, init_ros, spin_events


def run(controller: str | None, argv: list[str] | None = None) -> int:
    prog = controller or "controller"
    usage = (f"usage: ros2 run jlo_controller {controller or 'controller <name>'} "
             "[--ros-args --params-file FILE -p NAME:=VALUE ...]")
    code, _args, positional = init_ros(prog, argv, usage, positional=0 if controller else 1)
    if code is not None:
        return code
    import rclpy
    from jlo_msgs_py.config import ParameterError

    from .controller_node import ControllerNode
    from .errors import UnknownControllerError

    if controller is None:
        if not positional:
            rclpy.try_shutdown()
            from .core.base import available

            return fail(prog, f"name the controller to run (registered: {', '.join(available()) or 'none'})")
        controller = positional[0]
        prog = controller
    try:
        node = ControllerNode(controller)
    except (ParameterError, UnknownControllerError) as exc:
        rclpy.try_shutdown()
        return fail(prog, str(exc))
    except Exception as exc:  # e.g. rclpy refusing a parameter value's type
        interrupted = not rclpy.ok()  # Ctrl-C during start-up: the context is already shut down
        rclpy.try_shutdown()
        return 0 if interrupted else fail(prog, f"{type(exc).__name__}: {exc}")
    if not node.autostart():
        node.destroy_node()
        rclpy.try_shutdown()
        return fail(prog, node.last_error or "configure failed")
    spin_events(node)
    return 0


def pd_star() -> int:
    return run("pd_star")


def feedback_linearizing() -> int:
    return run("feedback_linearizing")


def pd_star_ilc() -> int:
    return run("pd_star_ilc")


def fl_ilc() -> int:
    return run("fl_ilc")


def controller() -> int:
    return run(None)


if __name__ == "__main__":
    raise SystemExit(controller())
