"""``ros2 topic list|echo|hz|pub|info|type`` with ros2cli's syntax (a subset of its options);
``pub`` is :mod:`.topic_pub`, ``info``/``type`` are :mod:`.topic_info`."""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from typing import Any

from . import topic_info, topic_pub
from .common import (
    ArgumentParser,
    CliError,
    add_list_verb,
    add_spin_time,
    cli_node,
    discover,
    get_type,
    message_to_yaml,
    print_listing,
    spin_for,
)
from .message import is_message, message_to_csv, select_field
from .qos import add_qos_arguments, subscription_qos


def _parser() -> ArgumentParser:
    p = ArgumentParser(prog="ros2 topic", description="Various topic related sub-commands")
    sub = p.add_subparsers(dest="verb", required=True, parser_class=ArgumentParser)
    add_list_verb(sub, "topic")
    pe = sub.add_parser("echo", help="output messages from a topic")
    pe.add_argument("topic_name")
    pe.add_argument("message_type", nargs="?", help="type, e.g. sensor_msgs/msg/JointState (default: from the graph)")
    pe.add_argument("--once", action="store_true", help="print the first message received and exit")
    pe.add_argument("-n", "--times", type=int, default=0, help="exit after N messages")
    pe.add_argument("--flow-style", action="store_true", help="print collections in flow style")
    pe.add_argument("--field", help="echo a selected field of a message, '.' for sub-fields (e.g. header.stamp)")
    pe.add_argument("--csv", action="store_true", help="output all recursive fields separated by commas")
    add_qos_arguments(pe, "subscribe", "sensor_data")
    pe.add_argument("--timeout", type=float, default=0.0,
                    help="give up (exit 1) if no message came within this many seconds (0 = wait)")
    add_spin_time(pe)
    ph = sub.add_parser("hz", help="print the average publishing rate")
    ph.add_argument("topic_name")
    ph.add_argument("message_type", nargs="?")
    ph.add_argument("-w", "--window", type=int, default=10000, help="window size in messages")
    ph.add_argument("-n", "--times", type=int, default=0, help="exit after N reports (0 = until Ctrl-C)")
    ph.add_argument("--period", type=float, default=1.0, help="report period [s]")
    add_qos_arguments(ph, "subscribe", "sensor_data")
    add_spin_time(ph)
    topic_pub.add_parser(sub)
    topic_info.add_parsers(sub)
    return p


def _resolve_type(node: Any, topic: str, given: str | None, wait_s: float) -> type:
    if given:
        return get_type(given)
    deadline = time.monotonic() + max(wait_s, 2.0)
    warned = False
    while True:
        types = dict(node.get_topic_names_and_types())
        if topic in types:
            return get_type(types[topic][0])
        if time.monotonic() > deadline:
            if not warned:
                print(f"WARNING: topic [{topic}] does not appear to be published yet", file=sys.stderr)
                warned = True
        spin_for(node, 0.05)


def _list(args: Any) -> int:
    with cli_node("ros2topic") as node:
        listing = discover(node, args.spin_time, lambda: sorted(node.get_topic_names_and_types()))
    return print_listing(listing, args)


def _echo(args: Any) -> int:
    import rclpy

    limit = 1 if args.once else max(args.times, 0)
    with cli_node("ros2topic") as node:
        msg_type = _resolve_type(node, args.topic_name, args.message_type, args.spin_time)
        received = [0]

        def on_msg(msg: Any) -> None:
            received[0] += 1
            value = select_field(msg, args.field) if args.field else msg
            if not is_message(value):  # a selected plain field: printed as ros2cli does, str() of it
                sys.stdout.write(f"{value}\n---\n")
            elif args.csv:
                sys.stdout.write(message_to_csv(value) + "\n")
            else:
                sys.stdout.write(message_to_yaml(value, args.flow_style) + "---\n")
            sys.stdout.flush()

        if not args.message_type:
            spin_for(node, 0.1)  # let the publishers' QoS be discovered
        node.create_subscription(msg_type, args.topic_name, on_msg, subscription_qos(node, args.topic_name, args))
        start = time.monotonic()
        while rclpy.ok() and not (limit and received[0] >= limit):
            rclpy.spin_once(node, timeout_sec=0.1)
            if args.timeout and received[0] == 0 and time.monotonic() - start > args.timeout:
                print(f"ros2 topic echo: no message on {args.topic_name} within {args.timeout:g} s", file=sys.stderr)
                return 1
    return 0


def _hz(args: Any) -> int:
    import rclpy

    times: deque[int] = deque(maxlen=max(args.window, 2))
    with cli_node("ros2topic") as node:
        msg_type = _resolve_type(node, args.topic_name, args.message_type, args.spin_time)
        node.create_subscription(msg_type, args.topic_name, lambda _m: times.append(time.monotonic_ns()),
                                 subscription_qos(node, args.topic_name, args), raw=True)
        reports = 0
        reported_last = 0  # arrival time of the newest message of the last report
        next_report = time.monotonic() + args.period
        while rclpy.ok() and not (args.times and reports >= args.times):
            rclpy.spin_once(node, timeout_sec=0.01)
            if time.monotonic() < next_report:
                continue
            next_report += args.period
            if len(times) < 2 or times[-1] == reported_last:
                continue  # as ros2cli: nothing to say until a new message came
            reported_last = times[-1]
            stamps = list(times)
            deltas = [(b - a) * 1e-9 for a, b in zip(stamps[:-1], stamps[1:], strict=True)]
            mean = sum(deltas) / len(deltas)
            std = math.sqrt(sum((d - mean) ** 2 for d in deltas) / len(deltas))
            print(f"average rate: {1.0 / mean:.3f}\n\tmin: {min(deltas):.3f}s max: {max(deltas):.3f}s "
                  f"std dev: {std:.5f}s window: {len(stamps)}", flush=True)
            reports += 1
    return 0


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    if args.verb == "list":
        return _list(args)
    if args.verb == "echo":
        return _echo(args)
    if args.verb == "hz":
        return _hz(args)
    if args.verb == "pub":
        return topic_pub.main(args)
    if args.verb == "info":
        return topic_info.info(args)
    if args.verb == "type":
        return topic_info.topic_type(args)
    raise CliError(f"unknown verb {args.verb}")
