"""The Foxglove bridge's send queue (jlo_msgs_py.foxglove.send_queue): a batch bounded, oldest dropped and counted."""

from __future__ import annotations

from jlo_msgs_py.foxglove.send_queue import bounded


def _items(first: int, n: int) -> list[tuple[str, bytes, int]]:
    return [("ch", bytes([i % 256]), i) for i in range(first, first + n)]


def test_a_batch_larger_than_the_queue_keeps_its_newest_and_counts_the_rest() -> None:
    kept, dropped = bounded(_items(0, 10), 3)
    assert dropped == 7 and [t for _, _, t in kept] == [7, 8, 9]


def test_a_batch_that_fits_passes_whole_and_in_order() -> None:
    items = _items(0, 5)
    assert bounded(items, 5) == (items, 0)
    assert bounded(items, 100) == (items, 0)
    assert bounded([], 1) == ([], 0)
