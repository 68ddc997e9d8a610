"""``ros2 topic pub`` with ros2topic's options and output (Jazzy):

    ros2 topic pub [-r RATE] [-p N] [-1 | -t TIMES] [-w N] [--max-wait-time-secs S]
                   [--keep-alive S] [-n NODE_NAME] [--qos-*] TOPIC TYPE [VALUES | --stdin]

VALUES is a YAML mapping (``"{data: hello}"``, ``"{header: auto, name: [motor]}"``); ``-1``/``-t``
wait for one matching subscription first (``-w``), print ``publisher: beginning loop`` and
``publishing #N: <message repr>`` per publish, as ros2cli does.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from .. import termination
from .common import CliError, get_type
from .message import fill_message
from .qos import add_qos_arguments, profile_from_args


def _positive_float(text: str) -> float:
    value = float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError("value must be positive")
    return value


def _nonnegative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError("value must be positive or zero")
    return value


def add_parser(sub: Any) -> None:
    pp = sub.add_parser("pub", help="publish a message to a topic")
    pp.add_argument("topic_name", help="name of the topic to publish to (e.g. '/chatter')")
    pp.add_argument("message_type", help="type of the message (e.g. 'std_msgs/String')")
    group = pp.add_mutually_exclusive_group()
    group.add_argument("values", nargs="?", default="{}",
                       help="values to fill the message with, in YAML (e.g. 'data: Hello World')")
    group.add_argument("--stdin", action="store_true", help="read the values from standard input")
    pp.add_argument("-r", "--rate", metavar="N", type=_positive_float, default=1.0,
                    help="publishing rate in Hz (default: 1)")
    pp.add_argument("-p", "--print", metavar="N", type=int, default=1,
                    help="only print every N-th published message (default: 1)")
    once = pp.add_mutually_exclusive_group()
    once.add_argument("-1", "--once", action="store_true", help="publish one message and exit")
    once.add_argument("-t", "--times", type=_nonnegative_int, default=0,
                      help="publish this number of times and then exit")
    pp.add_argument("-w", "--wait-matching-subscriptions", type=_nonnegative_int, default=None,
                    help="wait until this many matching subscriptions (default 1 with -1/-t, else 0)")
    pp.add_argument("--max-wait-time-secs", type=_positive_float, default=None,
                    help="give up waiting for subscriptions after this long")
    pp.add_argument("--keep-alive", metavar="N", type=_positive_float, default=0.1,
                    help="keep the node alive N seconds after the last message (default: 0.1)")
    pp.add_argument("-n", "--node-name", help="name of the publishing node")
    add_qos_arguments(pp, "publish", "default")
    pp.add_argument("--spin-time", type=float, default=1.0, help=argparse.SUPPRESS)
    pp.add_argument("--no-daemon", action="store_true", help=argparse.SUPPRESS)


def main(args: argparse.Namespace) -> int:
    import rclpy
    import yaml
    from rclpy.duration import Duration

    msg_type = get_type(args.message_type)
    text = sys.stdin.read() if args.stdin else args.values
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CliError(f"the values are not YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(values, dict):
        raise CliError("The passed value needs to be a dictionary in YAML format")
    times = 1 if args.once else args.times
    wait_for = args.wait_matching_subscriptions if args.wait_matching_subscriptions is not None else int(times != 0)
    if wait_for == 0 and args.max_wait_time_secs is not None:
        raise CliError("--max-wait-time-secs option is only effective with --wait-matching-subscriptions, "
                       "--once or --times")
    msg = msg_type()
    setters = fill_message(msg, values)  # before any DDS traffic: a bad field is one line, exit 2
    qos = profile_from_args(args)
    termination.init_rclpy([])
    node = rclpy.create_node(args.node_name or f"_ros2cli_{os.getpid()}", start_parameter_services=False)
    try:
        pub = node.create_publisher(msg_type, args.topic_name, qos)
        started = time.monotonic()
        announced = -1.0
        while pub.get_subscription_count() < wait_for:
            waited = time.monotonic() - started
            if waited - announced >= 1.0:
                print(f"Waiting for at least {wait_for} matching subscription(s)...", flush=True)
                announced = waited
            if args.max_wait_time_secs is not None and waited >= args.max_wait_time_secs:
                print(f"Timed out waiting for subscribers: Expected {wait_for} subcribers but only got "
                      f"{pub.get_subscription_count()} subscribers", file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.1)
        print("publisher: beginning loop", flush=True)
        count = 0
        period = 1.0 / args.rate
        next_at = time.monotonic()
        while rclpy.ok() and (times == 0 or count < times):
            now = node.get_clock().now().to_msg()
            for set_stamp in setters:
                set_stamp(now)
            count += 1
            if args.print and count % args.print == 0:
                print(f"publishing #{count}: {msg!r}\n", flush=True)
            pub.publish(msg)
            if times and count >= times:
                break
            next_at += period
            while rclpy.ok() and time.monotonic() < next_at:
                rclpy.spin_once(node, timeout_sec=max(next_at - time.monotonic(), 0.0))
        # Let the last message reach the wire (and, reliable, be acknowledged) before exiting.
        pub.wait_for_all_acked(timeout=Duration(seconds=args.keep_alive + 1.0))
        time.sleep(args.keep_alive)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
