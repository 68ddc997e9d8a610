"""The PLC's cycle counter unwrapped, and the reads that fell twice on a PLC cycle or skipped
some (jlo_hw.plc_counter), against counter sequences whose answer is known."""

from __future__ import annotations

from jlo_hw.plc_counter import PlcCounter


def test_counts_through_the_udint_wrap():
    c = PlcCounter(1 << 32)
    raws = [(4_294_967_294 + i) % (1 << 32) for i in range(5)]  # ..., 2^32 - 1, 0, 1, 2
    counts = [c.update(r) for r in raws]
    assert counts == [4_294_967_294 + i for i in range(5)]
    assert (c.read_twice, c.skipped, c.gaps, c.resets) == (0, 0, 0, 0)


def test_a_cycle_read_twice_and_a_gap():
    c = PlcCounter(1 << 16)
    counts = [c.update(r) for r in (10, 11, 11, 14, 15, 15, 15)]
    assert counts == [10, 11, 11, 14, 15, 15, 15]
    assert c.read_twice == 3
    assert c.gaps == 1 and c.skipped == 2  # 12 and 13 never read
    assert c.resets == 0


def test_a_gap_across_the_wrap():
    c = PlcCounter(1 << 16)
    c.update(65_534)
    assert c.update(2) == 65_538  # 65 535, 0 and 1 never read
    assert (c.gaps, c.skipped) == (1, 3)


def test_a_counter_that_goes_back_is_a_restarted_plc():
    c = PlcCounter(1 << 32)
    for r in (1000, 1001, 1002):
        c.update(r)
    assert c.update(5) == 5  # the PLC restarted: the count restarts at its value
    assert c.resets == 1 and c.skipped == 0 and c.read_twice == 0
    assert c.update(6) == 6


def test_the_first_read_is_the_count_and_a_raw_value_is_taken_modulo():
    c = PlcCounter(1 << 16)
    assert c.count == -1
    assert c.update(70_000) == 70_000 % (1 << 16)
    assert c.raw == 70_000 % (1 << 16)
