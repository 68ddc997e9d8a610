"""Glue shared by the jlo_controller nodes: QoS of the contract, typed parameters, CLI mains.

Parameters follow the stack's rule (one source of truth): every node's parameters are frozen
dataclasses (:func:`jlo_msgs_py.config.param` fields) validated by :func:`jlo_msgs_py.config.load`;
this module only declares them as ROS parameters (dotted names, ``--params-file`` / ``-p``
overrides) and reads them back.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

from jlo_msgs_py.config import field_docs
from jlo_msgs_py.ros_params import (
    NODE_KWARGS,
    ROS_MANAGED,
    declare_schema,
    plain,
    rcl_args_error,
    ros_value,
    schema_names,
    take_overrides,
)
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from jlo_msgs_py import termination, topics

ADOPT_PERIOD_S = 1.0  # how often spin_events gives new threads the process's real-time policy

__all__ = ["NODE_KWARGS", "ROS_MANAGED", "plain", "ros_value", "schema_names"]


def qos_profile(spec: topics.QosSpec) -> QoSProfile:
    """The contract's QoS (:mod:`jlo_msgs_py.topics`) as an rclpy profile (keep-all where the
    contract says ``keep_all``: the per-cycle publishers)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if spec.keep_all else HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


def overrides_of(node: Any, known: set[str], cli_args: list[str] | None = None,
                 use_global_arguments: bool = True) -> dict[str, Any]:
    """The node's parameter overrides (``--params-file``, ``-p``) as a flat dotted mapping, read
    through rclpy's public API (:func:`jlo_msgs_py.ros_params.take_overrides`; the node passes
    ``**NODE_KWARGS`` to rclpy's Node). ``known``: the node's full parameter names; unknown ones
    only a ``/**`` section sets are a warning, the others are left for the loader to refuse."""
    return take_overrides(node, known, argv=None if use_global_arguments else [], cli_args=cli_args)


def split_groups(flat: Mapping[str, Any], groups: tuple[str, ...]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(entries of the top-level ``groups``, everything else)."""
    mine: dict[str, Any] = {}
    rest: dict[str, Any] = {}
    for name, value in flat.items():
        (mine if name.split(".", 1)[0] in groups else rest)[name] = value
    return mine, rest


def declare_dataclass(node: Any, obj: Any, prefix: str = "", read_only: bool = False,
                      dynamic_typing: bool = True) -> list[str]:
    """Declare every field of ``obj`` (a parameter dataclass) as a ROS parameter with its value and
    a descriptor with the schema's range (:func:`jlo_msgs_py.ros_params.declare_schema`).

    Values come from ``obj`` (already validated, overrides included), so the override itself is
    ignored; ``dynamic_typing`` lets ``ros2 param set`` give ``100`` for a float parameter (the
    value is validated by the dataclass loader afterwards; rclpy checks the range only for a value
    of the declared type).
    """
    return declare_schema(node, obj, prefix, read_only=read_only, dynamic_typing=dynamic_typing,
                          docs=field_docs(type(obj)))


def current_values(node: Any, names: list[str], prefix: str = "") -> dict[str, Any]:
    """Current values of the declared parameters ``names`` with ``prefix`` stripped."""
    out = {}
    for full in names:
        key = full[len(prefix):] if prefix and full.startswith(prefix) else full
        out[key] = plain(node.get_parameter(full).value)
    return out


def fail(prog: str, message: str) -> int:
    """The one-line error of every entry point: ``<prog>: error: <message>`` on stderr, exit 2."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def init_ros(prog: str, argv: list[str] | None, usage: str, positional: int = 0
             ) -> tuple[int | None, list[str], list[str]]:
    """rclpy.init with the stack's error handling. Returns (exit code or None, all args, positionals).

    ``positional`` is the number of plain arguments the entry point accepts before ``--ros-args``.
    """
    from rclpy.utilities import remove_ros_args

    args = list(sys.argv if argv is None else argv)
    try:
        extra = remove_ros_args(args)[1:]
    except Exception as exc:  # rcl refuses malformed --ros-args / unreadable params files
        return fail(prog, rcl_args_error(exc, args)), args, []
    if extra and extra[0] in ("-h", "--help"):
        print(usage)
        return 0, args, []
    if len(extra) > positional:
        return fail(prog, f"unexpected argument(s) {' '.join(extra[positional:])} (parameters go after "
                          "--ros-args: -p name:=value or --params-file FILE)"), args, []
    try:
        termination.init_rclpy(args)  # without rclpy's signal handlers: the entry point owns them
    except Exception as exc:
        return fail(prog, rcl_args_error(exc, args)), args, []
    return None, args, extra


def spin_events(node_or_nodes: Any, done: Callable[[], bool] | None = None) -> None:
    """Spin nodes with the EventsExecutor (driven by spin_once: its spin() hangs in rclpy 7.1.6)
    until ``done()``, a signal (:mod:`jlo_msgs_py.termination`) or the context's shutdown; then
    destroy them and shut the context down."""
    import rclpy
    from jlo_msgs_py.realtime import adopt_new_threads
    from rclpy.experimental import EventsExecutor

    nodes = node_or_nodes if isinstance(node_or_nodes, (list, tuple)) else [node_or_nodes]
    executor = EventsExecutor()
    for n in nodes:
        executor.add_node(n)
    next_adopt = 0.0
    with termination.hold():
        try:
            while termination.ok() and not (done is not None and done()):
                executor.spin_once(timeout_sec=0.1)
                now = time.monotonic()
                if now >= next_adopt:
                    # the executor's timer threads, started after a real-time set-up, get its policy
                    # (jlo_msgs_py.realtime.adopt_new_threads: nothing without one)
                    next_adopt = now + ADOPT_PERIOD_S
                    adopt_new_threads()
        finally:
            for n in nodes:
                n.destroy_node()
            rclpy.try_shutdown()
