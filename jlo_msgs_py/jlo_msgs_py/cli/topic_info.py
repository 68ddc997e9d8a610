"""``ros2 topic info [-v] TOPIC`` and ``ros2 topic type TOPIC`` with ros2topic's output (Jazzy).

``info`` prints ``Type:``, ``Publisher count:`` and ``Subscription count:``; with ``-v`` each
endpoint follows its count as rclpy formats a TopicEndpointInfo (node name, namespace, type, type
hash, endpoint type, GID, QoS profile), blocks separated by blank lines. Without a daemon holding
the graph, both wait (up to ``--spin-time`` + a few seconds) for the topic to be discovered.
"""

from __future__ import annotations

import argparse
from typing import Any

from .common import CliError, add_spin_time, cli_node, discover, spin_for


def add_parsers(sub: Any) -> None:
    pi = sub.add_parser("info", help="print information about a topic")
    pi.add_argument("topic_name", help="name of the topic (e.g. '/chatter')")
    pi.add_argument("-v", "--verbose", action="store_true",
                    help="print the node name, namespace, type, type hash, GID and QoS of every endpoint")
    add_spin_time(pi)
    pt = sub.add_parser("type", help="print a topic's type")
    pt.add_argument("topic_name", help="name of the topic (e.g. '/chatter')")
    add_spin_time(pt)


def _types(node: Any, topic: str, spin_time_s: float) -> list[str] | None:
    """The types of ``topic`` (a relative name is taken from the root, as the CLI node resolves it)."""
    topic = "/" + topic.lstrip("/")
    listing = discover(node, spin_time_s, lambda: sorted(node.get_topic_names_and_types()),
                       until=lambda found: any(n == topic for n, _ in found))
    return dict(listing).get(topic)


def _settle(node: Any, query: Any, settle_s: float = 1.0, max_s: float = 6.0) -> None:
    """Spin until ``query()`` has not changed for ``settle_s`` (endpoints arrive after the name)."""
    import time

    last, since = query(), time.monotonic()
    deadline = since + max_s
    while time.monotonic() < deadline and time.monotonic() - since < settle_s:
        spin_for(node, 0.05)
        now = query()
        if now != last:
            last, since = now, time.monotonic()


def info(args: argparse.Namespace) -> int:
    args.topic_name = "/" + args.topic_name.lstrip("/")
    with cli_node("ros2topic") as node:
        types = _types(node, args.topic_name, args.spin_time)
        if types is None:
            raise CliError(f"Unknown topic '{args.topic_name}'")
        _settle(node, lambda: (node.count_publishers(args.topic_name), node.count_subscribers(args.topic_name)))
        end = "\n\n" if args.verbose else "\n"
        print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
        print(f"Publisher count: {node.count_publishers(args.topic_name)}", end=end)
        if args.verbose:
            for endpoint in node.get_publishers_info_by_topic(args.topic_name):
                print(endpoint, end=end)
        print(f"Subscription count: {node.count_subscribers(args.topic_name)}", end=end)
        if args.verbose:
            for endpoint in node.get_subscriptions_info_by_topic(args.topic_name):
                print(endpoint, end=end)
    return 0


def topic_type(args: argparse.Namespace) -> int:
    with cli_node("ros2topic") as node:
        types = _types(node, args.topic_name, args.spin_time)
    if types is None:
        return 1  # as ros2cli: nothing printed, exit code 1
    for t in types:
        print(t)
    return 0
