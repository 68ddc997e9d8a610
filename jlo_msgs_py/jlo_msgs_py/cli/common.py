"""Shared pieces of the ``ros2`` front: one-line argument errors, a short-lived CLI node, type
lookup and ros2cli-style YAML rendering of messages."""

from __future__ import annotations

import argparse
import array
import importlib
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, NoReturn

from .. import termination
from ..topics import is_hidden


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse with ros2cli's syntax but a one-line error (no usage dump) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def add_list_verb(sub: Any, noun: str) -> None:
    """The ``list`` verb of ``ros2 topic`` / ``ros2 service`` with ros2cli's flags (``noun``:
    "topic" or "service"); :func:`print_listing` prints what it asks for."""
    pl = sub.add_parser("list", help=f"output a list of available {noun}s")
    pl.add_argument("-t", "--show-types", action="store_true", help=f"additionally show the {noun} type")
    pl.add_argument("-c", f"--count-{noun}s", dest="count", action="store_true",
                    help=f"only display the number of {noun}s")
    pl.add_argument("-a", f"--include-hidden-{noun}s", dest="include_hidden", action="store_true")
    add_spin_time(pl)


def print_listing(names_and_types: list[tuple[str, list[str]]], args: argparse.Namespace) -> int:
    """Print a graph listing as ``list`` (see :func:`add_list_verb`) does; exit status 0."""
    if not args.include_hidden:
        names_and_types = [(n, t) for n, t in names_and_types if not is_hidden(n)]
    if args.count:
        print(len(names_and_types))
        return 0
    for name, types in names_and_types:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def add_spin_time(p: argparse.ArgumentParser, default: float = 1.0) -> None:
    """``--spin-time``: how long graph queries wait for discovery; for service calls, how long to
    wait for the node's service to appear."""
    p.add_argument("--spin-time", type=float, default=default,
                   help=f"discovery wait for graph queries / for the node's service [s] (default {default:g})")
    p.add_argument("--no-daemon", action="store_true", help="accepted for ros2cli compatibility (there is no daemon)")
    p.add_argument("--use-sim-time", action="store_true", help="accepted for ros2cli compatibility")


@contextmanager
def cli_node(name: str = "ros2cli") -> Iterator[Any]:
    """An rclpy node for one command (hidden name, as ros2cli's), shut down afterwards."""
    import rclpy

    termination.init_rclpy([])  # the front's signal layer stays in charge (a signal ends the verb at once)
    node = rclpy.create_node(f"_{name}_{os.getpid()}", start_parameter_services=False)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def spin_for(node: Any, seconds: float) -> None:
    """Let discovery run for ``seconds`` (graph queries need the others' announcements)."""
    import rclpy

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=min(0.05, max(deadline - time.monotonic(), 0.0)))


def discover(node: Any, spin_time_s: float, query: Any, settle_s: float = 1.0, extra_s: float = 4.0,
             until: Any = None) -> Any:
    """``query()`` (a graph listing) after discovery has run its course.

    There is no daemon holding the graph: a fresh node learns the others' endpoints in bursts over
    the first second or two (longer on a loaded machine). Spin ``spin_time_s``, then until the
    listing has not changed for ``settle_s``; while it shows nothing but this node's own
    endpoints, keep waiting up to ``extra_s`` longer (an empty graph costs that much).

    ``until(listing)``: a lookup of one name. Return as soon as it holds, and otherwise wait the
    whole ``extra_s``: a stable listing without the name may only be one whose other endpoints
    (e.g. other fresh processes) came first.
    """
    own = query()
    spin_for(node, spin_time_s)
    result = query()
    stable_since = time.monotonic()
    deadline = stable_since + extra_s

    def waiting() -> bool:
        if until is not None:
            return not until(result)
        return result == own or time.monotonic() - stable_since < settle_s

    while time.monotonic() < deadline and waiting():
        spin_for(node, 0.1)
        again = query()
        if again != result:
            result, stable_since = again, time.monotonic()
    return result


def spin_until_future(node: Any, future: Any, timeout_s: float) -> Any:
    import rclpy

    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    if not future.done():
        raise CliError(f"no answer within {timeout_s:g} s")
    return future.result()


def call_service(node: Any, client: Any, request: Any, attempts: int = 16, per_attempt_s: float = 0.5) -> Any:
    """Call an idempotent service, repeating the request when no answer comes.

    Right after discovery the server may not yet have matched our response reader; Fast DDS then
    drops the response ("client will not receive response"). A repeat half a second later fixes it.
    """
    import rclpy

    for _ in range(attempts):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=per_attempt_s)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise CliError(f"no answer from {client.srv_name} within {attempts * per_attempt_s:g} s")


def get_type(type_name: str, kind: str = "msg") -> type:
    """'sensor_msgs/msg/JointState' (or 'sensor_msgs/JointState') -> the Python class."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    if len(parts) != 3 or not all(parts):
        raise CliError(f"'{type_name}' is not a type name like 'sensor_msgs/msg/JointState'")
    pkg, sub, name = parts
    try:
        module = importlib.import_module(f"{pkg}.{sub}")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise CliError(f"the type '{type_name}' is not installed") from None


def normalize_node_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def to_plain(value: Any) -> Any:
    """A message (or field value) as plain nested dicts/lists, field order kept, with the value
    rules of ros2cli's ``message_to_ordereddict`` (rosidl_runtime_py): a ``byte`` field (bytes in
    rclpy) is the string of its characters, so DiagnosticStatus.level 0 prints as ``"\\0"``."""
    if hasattr(value, "get_fields_and_field_types"):
        return {f: to_plain(getattr(value, f)) for f in value.get_fields_and_field_types()}
    if isinstance(value, bytes):
        return "".join(chr(c) for c in value)
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    if isinstance(value, array.array):
        return value.tolist()
    if hasattr(value, "tolist"):  # numpy arrays of fixed-size fields, numpy scalars
        return value.tolist()
    return value


def message_to_yaml(msg: Any, flow_style: bool = False) -> str:
    import yaml

    return yaml.dump(to_plain(msg), allow_unicode=True, width=sys.maxsize, sort_keys=False,
                     default_flow_style=flow_style)
