"""The Foxglove bridge's send queue (jlo_msgs_py.foxglove.send_queue): bounded, oldest dropped and counted."""

from __future__ import annotations

import threading

from jlo_msgs_py.foxglove.send_queue import SendQueue


def _items(first: int, n: int) -> list[tuple[str, bytes, int]]:
    return [("ch", bytes([i % 256]), i) for i in range(first, first + n)]


def test_a_full_queue_drops_the_oldest_and_counts_them() -> None:
    q = SendQueue(5)
    q.put_many(_items(0, 3))
    q.put_many(_items(3, 4))  # 7 into a queue of 5: the two oldest go
    assert q.dropped == 2
    assert [t for _, _, t in q.take_all(0.0)] == [2, 3, 4, 5, 6]
    assert q.take_all(0.0) == []  # taken means gone


def test_a_batch_larger_than_the_queue_keeps_its_newest() -> None:
    q = SendQueue(3)
    q.put_many(_items(0, 10))
    assert q.dropped == 7 and [t for _, _, t in q.take_all(0.0)] == [7, 8, 9]


def test_a_waiting_taker_is_woken_by_a_put_and_by_close() -> None:
    q = SendQueue(10)
    got: list[list[tuple[str, bytes, int]]] = []
    taker = threading.Thread(target=lambda: got.append(q.take_all(60.0)))
    taker.start()
    q.put_many(_items(0, 2))
    taker.join(30.0)
    assert not taker.is_alive() and [t for _, _, t in got[0]] == [0, 1]
    taker = threading.Thread(target=lambda: got.append(q.take_all(60.0)))
    taker.start()
    q.close()
    taker.join(30.0)
    assert not taker.is_alive() and got[1] == [] and q.closed
