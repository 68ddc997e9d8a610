"""``ros2 run jlo_controller switch <name> [--manager NAME] [--namespace NS] [--timeout S]``: gapless
controller switch.

The manager and its topics are looked up in a namespace: ``--namespace /left``, or the
namespace of an absolute ``--manager /left/jlo_manager``, or ``--ros-args -r __ns:=/left``;
by default ``/``.

Sets the manager's ``active_controller`` parameter (SetParameters service) and waits until the
manager reports the outcome: the switch event (which cycle) and /jlo/controller/active = <name>.
Exit status 0 on success; a refusal (unknown name, switch in progress), a failed handover, a
missing manager or a timeout print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
import time

from jlo_msgs_py import termination

from .manager_node import EVENT_NAME, NODE_NAME


def main(argv: list[str] | None = None) -> int:
    from .ros_common import fail, init_ros

    args_all = list(sys.argv if argv is None else argv)
    usage = ("usage: ros2 run jlo_controller switch <controller> [--manager NAME] [--namespace NS] "
             "[--timeout SECONDS]")
    # Our own options are plain arguments in front of --ros-args.
    try:
        from rclpy.utilities import remove_ros_args

        plain_args = remove_ros_args(args_all)[1:]
    except Exception as exc:
        from jlo_msgs_py.ros_params import rcl_args_error

        return fail("switch", rcl_args_error(exc, args_all))
    # argparse writes its own "usage: " in front
    parser = argparse.ArgumentParser(prog="switch", usage=usage.removeprefix("usage: "), add_help=True)
    parser.add_argument("controller")
    parser.add_argument("--manager", default=NODE_NAME, help="node name of the manager (default %(default)s)")
    parser.add_argument("--namespace", default=None,
                        help="namespace of the stack (default: that of an absolute --manager, else /)")
    parser.add_argument("--timeout", type=float, default=15.0, help="seconds to wait for the outcome")
    try:
        opts = parser.parse_args(plain_args)
    except SystemExit as exc:
        return 0 if exc.code == 0 else 2
    code, _a, _p = init_ros("switch", [args_all[0], *[a for a in args_all[1:] if a not in plain_args]], usage)
    if code is not None:
        return code
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rcl_interfaces.srv import SetParameters
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from jlo_msgs_py import topics

    from .ros_common import qos_profile

    namespace = opts.namespace
    if namespace is None and opts.manager.startswith("/"):
        namespace = opts.manager.rsplit("/", 1)[0] or "/"
    node = Node("jlo_switch_cli") if namespace is None else \
        Node("jlo_switch_cli", namespace=topics.normalize_namespace(namespace))
    manager = topics.resolve(opts.manager, node.get_namespace())
    client = node.create_client(SetParameters, f"{manager}/set_parameters")
    state: dict[str, object] = {"active": None, "events": []}
    node.create_subscription(String, topics.ACTIVE_CONTROLLER, lambda m: state.__setitem__("active", m.data),
                             qos_profile(topics.LATCHED_QOS))
    node.create_subscription(DiagnosticStatus, topics.SWITCH_EVENTS,
                             lambda m: state["events"].append(m) if m.name == EVENT_NAME else None,  # type: ignore
                             qos_profile(topics.EVENT_QOS))
    deadline = time.monotonic() + opts.timeout
    with termination.hold():  # a signal ends the waits below at their next turn (exit 130)
        try:
            if not _wait_for_service(node, client, min(opts.timeout, 10.0)):
                return fail("switch", f"no controller manager '{manager}' is running (ros2 run jlo_controller manager)")
            # Events already published (transient local) are not this switch's.
            _spin_for(node, 0.2)
            seen = len(state["events"])  # type: ignore[arg-type]
            already = state["active"] == opts.controller  # then no switch event will come
            req = SetParameters.Request(parameters=[Parameter("active_controller", value=opts.controller)
                                                    .to_parameter_msg()])
            fut = client.call_async(req)
            while not fut.done():
                if time.monotonic() > deadline:
                    return fail("switch", "the manager did not answer")
                _spin_once(node, 0.05)
            res = fut.result().results[0]
            if not res.successful:
                return fail("switch", res.reason)
            while time.monotonic() < deadline:
                events = state["events"][seen:]  # type: ignore[index]
                for ev in events:
                    values = {kv.key: kv.value for kv in ev.values}
                    if values.get("to") != opts.controller:
                        continue
                    if ev.level != DiagnosticStatus.OK:
                        return fail("switch", ev.message)
                if state["active"] == opts.controller:
                    ok = [ev for ev in events if ev.level == DiagnosticStatus.OK]
                    if ok:
                        v = {kv.key: kv.value for kv in ok[-1].values}
                        print(f"switched {v.get('from') or '(none)'} -> {opts.controller}: first command for cycle "
                              f"{v.get('cycle')} (requested at cycle {v.get('requested_at_cycle')})")
                        return 0
                    # /jlo/controller/active and the switch event are separate topics: the event may
                    # arrive after the new name; wait for it unless nothing was to be switched
                    if already:
                        print(f"'{opts.controller}' is active")
                        return 0
                _spin_once(node, 0.05)
            if state["active"] == opts.controller:  # switched, but its event was not seen
                print(f"'{opts.controller}' is active")
                return 0
            return fail("switch", f"no outcome within {opts.timeout:g} s")
        finally:
            node.destroy_node()
            rclpy.try_shutdown()


def _spin_once(node, timeout_s: float) -> None:
    import rclpy

    termination.check()
    rclpy.spin_once(node, timeout_sec=timeout_s)


def _spin_for(node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        _spin_once(node, 0.02)


def _wait_for_service(node, client, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while not client.service_is_ready():
        if time.monotonic() > end:
            return False
        _spin_once(node, 0.05)
    return True


if __name__ == "__main__":
    from .entry_points import switch

    raise SystemExit(switch())
