"""Publishing on the contract's keep-all per-cycle topics without losing a sample or crashing.

A keep-all reliable writer keeps every sample until each matched reader acknowledged it; when a
reader falls behind (a loaded machine, a recorder flushing) the history fills, ``publish`` blocks
for the writer's maximum blocking time and then fails with ``RCLError`` ("cannot publish data").
Raised inside a subscription callback, that error ends the process with a traceback. What every
per-cycle publisher (plant, reference, controllers) does instead is back-pressure: wait for the
acknowledgements and publish the same sample again, so nothing is lost and the loop runs at the
pace of its slowest live reader. A dead reader is dropped once its participant lease runs out
(``jlo_msgs_py/fastdds_profiles.xml``), which ends the wait for it; a live reader that stopped
acknowledging holds it until that reader goes: a reliable keep-last reader shallower than the
writer's history can, for good, once its process was stopped for about a second while the loop ran
(Fast DDS 2.14 leaks its change pool: topics.CYCLE_SUB_QOS, which the stack's own subscribers
therefore use; bench/bench_stalled_reader.py), so the warning lists the topic's reliable
subscribers. A signal (``termination``) or a shut-down context ends the wait at once.
"""

from __future__ import annotations

from typing import Any

from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from jlo_msgs_py import termination

_ACK_WAIT = Duration(seconds=1.0)


def publish_acked(node: Any, pub: Any, msg: Any) -> int:
    """``pub.publish(msg)``; on a full history wait for the acknowledgements and publish again.

    Returns how many times it had to wait (0 normally). Logs a throttled WARN naming the topic
    while it waits. Gives up quietly (returns) once the context is shut down or a signal asked the
    process to stop; any other error is raised."""
    waits = 0
    while True:
        try:
            pub.publish(msg)
            return waits
        except _rclpy.RCLError:
            if not node.context.ok() or termination.stopping():
                return waits
        waits += 1
        node.get_logger().warning(f"{pub.topic_name}: a subscriber has not acknowledged the history; "
                                  "waiting for it (back-pressure, nothing is lost); reliable subscribers: "
                                  f"{reliable_subscribers(node, pub.topic_name)}", throttle_duration_sec=5.0)
        pub.wait_for_all_acked(_ACK_WAIT)


def reliable_subscribers(node: Any, topic: str) -> str:
    """The subscribers of ``topic`` a reliable writer waits for, as the graph shows them:
    ``/ns/node``, comma-separated (``none`` if there is none). Best-effort subscribers are left
    out: a writer never waits for them. (The graph does not carry a remote reader's history.)"""
    from rclpy.qos import ReliabilityPolicy

    out = [f"{info.node_namespace.rstrip('/')}/{info.node_name}"
           for info in node.get_subscriptions_info_by_topic(topic)
           if info.qos_profile.reliability == ReliabilityPolicy.RELIABLE]
    return ", ".join(sorted(out)) or "none"
