"""Entry points of the controller nodes.

``ros2 run jlo_controller pd_star [--ros-args ...]``, ``ros2 run jlo_controller feedback_linearizing``,
``pd_star_ilc`` and ``fl_ilc`` (the learning versions), ``preview`` (plans each pulse from
/jlo/reference/horizon, FL+FF tracks) and, for any registered controller
(entry point group ``jlo_controller.controllers``),
``ros2 run jlo_controller controller <name> [--ros-args ...]``. Parameters: the controller's own
(see its YAML in ``jlo_controller/config``) plus ``node.*`` and ``handover.*`` (docs/controllers.md).
A user error (invalid parameter, unknown controller) prints one line and exits with status 2.

``--with-reference[=FILE]`` (any of them, before ``--ros-args``) also runs the reference node
(:mod:`.reference_node`, the node of ``ros2 run jlo_controller reference``) in this process, both
nodes under one executor: a two-node component container. The graph is the same (node
``reference``, /jlo/reference, /jlo/reference/horizon), one process fewer; that is what keeps the
lock-step loop >= 2x real time on two cores (docs/experiments.md). FILE is the reference
node's params file (default: its defaults); the reference node takes nothing else from the command
line (``-p``, ``-r __node:=`` there belong to the controller) and runs in the controller's namespace.
"""

from __future__ import annotations

import os
from typing import Any

from .ros_common import fail, init_ros, spin_events

WITH_REFERENCE = "--with-reference"


def split_with_reference(argv: list[str]) -> tuple[list[str], bool, str | None]:
    """(argv without the ``--with-reference[=FILE]`` option, given?, FILE or None). Only what
    comes before ``--ros-args`` is looked at."""
    out: list[str] = []
    given, path = False, None
    ros = False
    for a in argv:
        if a == "--ros-args":
            ros = True
        if not ros and (a == WITH_REFERENCE or a.startswith(WITH_REFERENCE + "=")):
            given = True
            path = a.split("=", 1)[1] if "=" in a else None
            continue
        out.append(a)
    return out, given, path


def make_reference_node(controller_node: Any, params_file: str | None) -> Any:
    """The reference node of a composed process: parameters from ``params_file`` only, the
    controller's namespace and context (ParameterError / TorqueReferenceError on a bad file)."""
    from .reference_node import ReferenceNode

    cli = ["--ros-args", "--params-file", params_file] if params_file else []
    return ReferenceNode(context=controller_node.context, cli_args=cli, use_global_arguments=False,
                         namespace=controller_node.get_namespace())


def run(controller: str | None, argv: list[str] | None = None) -> int:
    import sys

    prog = controller or "controller"
    usage = (f"usage: ros2 run jlo_controller {controller or 'controller <name>'} [{WITH_REFERENCE}[=FILE]] "
             "[--ros-args --params-file FILE -p NAME:=VALUE ...]\n"
             f"  {WITH_REFERENCE}: run the reference node in this process too (its params file: FILE)")
    args, compose, ref_file = split_with_reference(list(sys.argv if argv is None else argv))
    if ref_file is not None and not ref_file:
        return fail(prog, f"{WITH_REFERENCE}= needs a params file")
    if ref_file is not None and not os.path.isfile(ref_file):
        return fail(prog, f"{WITH_REFERENCE}: no such params file: {ref_file}")
    code, _args, positional = init_ros(prog, args, usage, positional=0 if controller else 1)
    if code is not None:
        return code
    import rclpy
    from jlo_msgs_py.config import ParameterError

    from .controller_node import ControllerNode
    from .errors import TorqueReferenceError, UnknownControllerError

    if controller is None:
        if not positional:
            rclpy.try_shutdown()
            from .core.base import available

            return fail(prog, f"name the controller to run (registered: {', '.join(available()) or 'none'})")
        controller = positional[0]
        prog = controller
    nodes: list[Any] = []

    def abort(message: str) -> int:  # start-up failed: no node left behind, one line
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return fail(prog, message)

    try:
        node = ControllerNode(controller)
        nodes.append(node)
        # Before the controller configures (and logs): a bad reference file is one line, nothing else.
        if compose:
            nodes.append(make_reference_node(node, ref_file))
        if not node.autostart():
            return abort(node.last_error or "configure failed")
    except (ParameterError, UnknownControllerError, TorqueReferenceError) as exc:
        return abort(str(exc))
    except Exception as exc:  # e.g. rclpy refusing a parameter value's type
        return abort(f"{type(exc).__name__}: {exc}")
    from .scheduling import follow_plant

    scheduling = follow_plant(node, node.shell.node.realtime_priority)
    # The reference node of the process holds its states with the controller's: before the
    # scheduling is decided the process may be on the normal scheduler under a realtime plant's
    # 1 kHz states, and references published for states the controller does not take yet fill its
    # keep-all reader, whose back-pressure then blocks the one executor that would take them.
    for other in nodes[1:]:
        other.scheduling = scheduling
    try:
        spin_events(nodes)
    finally:
        scheduling.restore()
    return 0


if __name__ == "__main__":
    from .entry_points import controller

    raise SystemExit(controller())
