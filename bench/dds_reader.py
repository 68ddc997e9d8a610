"""A bare DDS reader of the given topics: the Foxglove bridge's ROS side alone (no WebSocket, no
client), for bench_foxglove's watcher rows that isolate what one more reader costs the writers.

    python bench/dds_reader.py /jlo/state /clock ... [--reliable] [--depth 100] [--period-s 0.01] [--no-take]

Raw subscriptions (CDR bytes, never deserialized) of the topics' types as the graph names them,
keep-last ``--depth``, best effort unless ``--reliable``; a thread takes every message they hold
every ``--period-s`` as the bridge's pump does (``--no-take``: never; the history is overwritten).
Waits for every topic to be in the graph, prints ``{"event": "ready"}``, and on SIGINT/SIGTERM
prints ``{"event": "taken", "messages": {topic: n}}`` and exits 0. The Fast DDS transport of this
process alone can be set through the environment (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import jlo_msgs_py  # noqa: F401 - the stack's Fast DDS profile, before rclpy's participant (as the bridge)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("topics", nargs="+")
    ap.add_argument("--reliable", action="store_true")
    ap.add_argument("--depth", type=int, default=100)
    ap.add_argument("--period-s", type=float, default=0.01)
    ap.add_argument("--no-take", action="store_true")
    args = ap.parse_args()
    import rclpy
    from jlo_msgs_py.cli.common import get_type
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.type_support import check_is_valid_msg_type

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("dds_reader")
    types: dict[str, str] = {}
    while not stop.is_set() and len(types) < len(args.topics):
        graph = dict(node.get_topic_names_and_types())
        types = {t: graph[t][0] for t in args.topics if graph.get(t)}
        stop.wait(0.1)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.depth,
                     reliability=ReliabilityPolicy.RELIABLE if args.reliable else ReliabilityPolicy.BEST_EFFORT)
    subs = []
    for topic, typ in types.items():
        cls = get_type(typ)
        check_is_valid_msg_type(cls)  # imports the type support the raw subscription needs
        with node.handle:
            subs.append((topic, cls, _rclpy.Subscription(node.handle, cls, topic, qos.get_c_qos_profile())))
    counts = dict.fromkeys(types, 0)
    if not stop.is_set():
        print(json.dumps({"event": "ready"}), flush=True)
    while not stop.is_set():
        stop.wait(args.period_s)
        if args.no_take:
            continue
        for topic, cls, handle in subs:
            with handle:
                while handle.take_message(cls, True) is not None:
                    counts[topic] += 1
    print(json.dumps({"event": "taken", "messages": counts, "at": time.monotonic()}), flush=True)
    for _, _, handle in subs:
        handle.destroy_when_not_in_use()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
