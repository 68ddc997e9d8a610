"""The Foxglove bridge's send queue: the bound on one period's batch on its way to the server.

Pure (no rclpy). The pump takes every period's messages and hands them to the server itself
(foxglove-sdk's log never waits), so the queue is one batch: at most ``send_queue_messages`` of it
are sent, the newest; the oldest beyond that are dropped and counted (``dropped_send_queue``).
"""

from __future__ import annotations

from typing import Any


def bounded(items: list[tuple[Any, bytes, int]], maxlen: int) -> tuple[list[tuple[Any, bytes, int]], int]:
    """The newest ``maxlen`` of ``items`` (in order) and how many older ones were dropped."""
    over = len(items) - maxlen
    return (items[over:], over) if over > 0 else (items, 0)
