"""The bridge pump's log times (jlo_msgs_py.foxglove.batch): reception time on wall time, the last
/clock that arrived before a message on sim time."""

from __future__ import annotations

import struct

from jlo_msgs_py.foxglove.batch import by_clock, by_reception, clock_ns


def _clock(sec: int, nanosec: int, little: bool = True) -> bytes:
    return (b"\x00\x01\x00\x00" if little else b"\x00\x00\x00\x00") + struct.pack("<iI" if little else ">iI", sec,
                                                                                  nanosec)


def test_clock_ns_reads_either_byte_order() -> None:
    assert clock_ns(_clock(3, 250)) == 3_000_000_250 == clock_ns(_clock(3, 250, little=False))


def test_each_message_gets_the_last_clock_before_or_with_it_in_reception_order() -> None:
    clocks = [(100, None, _clock(0, 1_000_000)), (200, None, _clock(0, 2_000_000)), (300, None, _clock(0, 3_000_000))]
    batch = [(250, "b", b"b250"), (50, "a", b"a50"), (200, "a", b"a200"), (310, "b", b"b310"), (99, "b", b"b99")]
    out, now = by_clock(batch, clocks, sim_now=7)
    assert out == [("a", b"a50", 7), ("b", b"b99", 7), ("a", b"a200", 2_000_000), ("b", b"b250", 2_000_000),
                   ("b", b"b310", 3_000_000)]
    assert now == 3_000_000


def test_a_period_without_clocks_keeps_the_last_one_and_the_last_clock_counts_without_messages() -> None:
    assert by_clock([(5, "a", b"x")], [], sim_now=42) == ([("a", b"x", 42)], 42)
    assert by_clock([], [(1, None, _clock(1, 0))], sim_now=42) == ([], 1_000_000_000)
    assert by_reception([(5, "a", b"x"), (3, "b", b"y")]) == [("a", b"x", 5), ("b", b"y", 3)]
