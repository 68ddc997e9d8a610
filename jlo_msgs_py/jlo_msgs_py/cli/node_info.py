"""``ros2 node info NODE [--include-hidden]`` with ros2node's output (Jazzy): the node's name, then
``Subscribers:``, ``Publishers:``, ``Service Servers:``, ``Service Clients:``, ``Action Servers:``
and ``Action Clients:``, each entry ``    name: type[, type]``; hidden names (a part starting with
``_``) only with ``--include-hidden``."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from ..topics import is_hidden
from .common import CliError, add_spin_time, cli_node, discover, normalize_node_name, spin_for


def add_parser(sub: Any) -> None:
    pi = sub.add_parser("info", help="output information about a node")
    pi.add_argument("node_name", help="node name to request information")
    pi.add_argument("--include-hidden", action="store_true",
                    help="display hidden topics, services, and actions as well")
    add_spin_time(pi)


def _full(name: str, ns: str) -> str:
    return ns + ("" if ns.endswith("/") else "/") + name


def _section(title: str, entries: list[tuple[str, list[str]]], hidden: bool) -> None:
    print(f"  {title}:")
    rows = [f"    {n}: {', '.join(t)}" for n, t in entries if hidden or not is_hidden(n)]
    print(*rows, sep="\n")  # as ros2node: an empty section still prints one empty line


def main(args: argparse.Namespace) -> int:
    from rclpy.action.graph import get_action_client_names_and_types_by_node, get_action_server_names_and_types_by_node

    target = normalize_node_name(args.node_name)
    with cli_node("ros2node") as node:
        names = discover(node, args.spin_time, lambda: sorted(node.get_node_names_and_namespaces()),
                         until=lambda found: any(_full(n, ns) == target for n, ns in found))
        count = [_full(n, ns) for n, ns in names].count(target)
        if count == 0:
            raise CliError(f"Unable to find node '{args.node_name}'")
        if count > 1:
            print(f'There are {count} nodes in the graph with the exact name "{target}". '
                  "You are seeing information about only one of them.", file=sys.stderr)
        ns, base = target.rsplit("/", 1)
        ns = ns or "/"

        def endpoints() -> tuple[Any, ...]:
            return (node.get_subscriber_names_and_types_by_node(base, ns),
                    node.get_publisher_names_and_types_by_node(base, ns),
                    node.get_service_names_and_types_by_node(base, ns),
                    node.get_client_names_and_types_by_node(base, ns))

        # A node's endpoints are announced after its name, in bursts: wait until they have not
        # changed for a second (at most 6 s; a loaded machine spreads the bursts out).
        last, since = endpoints(), time.monotonic()
        deadline = since + 6.0
        while time.monotonic() < deadline and time.monotonic() - since < 1.0:
            spin_for(node, 0.1)
            now = endpoints()
            if now != last:
                last, since = now, time.monotonic()
        subs, pubs, servers, clients = last
        print(target)
        _section("Subscribers", subs, args.include_hidden)
        _section("Publishers", pubs, args.include_hidden)
        _section("Service Servers", servers, args.include_hidden)
        _section("Service Clients", clients, args.include_hidden)
        _section("Action Servers", get_action_server_names_and_types_by_node(node, base, ns), args.include_hidden)
        _section("Action Clients", get_action_client_names_and_types_by_node(node, base, ns), args.include_hidden)
    return 0
