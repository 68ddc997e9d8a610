"""The Foxglove bridge's send queue: a bounded FIFO of the messages on their way to the server.

Pure (no rclpy). Full -> the oldest messages are dropped and counted, so whoever puts never waits
for whoever takes (the bridge's pump puts each period's batch and takes it for the server itself).
"""

from __future__ import annotations

import collections
import threading
from typing import Any


class SendQueue:
    """Bounded FIFO, thread-safe (a taker may wait for a put); full -> drop the oldest."""

    def __init__(self, maxlen: int) -> None:
        self._q: collections.deque[tuple[Any, bytes, int]] = collections.deque()
        self._maxlen = maxlen
        self._cv = threading.Condition()
        self.dropped = 0
        self.closed = False

    def put_many(self, items: list[tuple[Any, bytes, int]]) -> None:
        if not items:
            return
        with self._cv:
            was_empty = not self._q
            self._q.extend(items)
            over = len(self._q) - self._maxlen
            for _ in range(max(0, over)):
                self._q.popleft()
            self.dropped += max(0, over)
            if was_empty:
                self._cv.notify()

    def take_all(self, timeout_s: float) -> list[tuple[Any, bytes, int]]:
        with self._cv:
            if not self._q and not self.closed:
                self._cv.wait(timeout_s)
            items = list(self._q)
            self._q.clear()
            return items

    def close(self) -> None:
        with self._cv:
            self.closed = True
            self._cv.notify()
