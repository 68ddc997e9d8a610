"""The PLC's cycle boundary from its counter and the bridge's phase lock (jlo_hw.plc_phase),
against reads of a synthetic PLC whose boundaries are known exactly."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_hw.plc_phase import Boundary, PhaseLock, boundary_interval, wrap

T = 1_000_000  # ns
B0 = 5_000_123_457  # the true time the counter became C0
C0 = 4_294_967_000  # near the UDINT's wrap


def _reads(n: int, seed: int, late_cycles: int = 0) -> list[tuple[int, int, int]]:
    """Back-to-back reads: served 20-80 us after sent, answered 20-80 us after served; the
    counter as the PLC had it when the read was served (``late_cycles`` of them see the previous
    counter: a PLC cycle that ran late)."""
    rng = np.random.default_rng(seed)
    out = []
    t = B0 - 3 * T // 10
    for i in range(n):
        served = t + int(rng.uniform(20e3, 80e3))
        answered = served + int(rng.uniform(20e3, 80e3))
        c = (served - B0) // T
        if 50 <= i < 50 + late_cycles:
            c -= 1
        out.append((t, answered, (C0 + c) % (1 << 32)))
        t = answered + int(rng.uniform(0, 10e3))
    return out


def test_back_to_back_reads_bound_the_boundary_to_about_a_requests_latency():
    b = boundary_interval(_reads(200, seed=1), T)
    # the first read was sent before B0: the boundary of its counter is the one before
    assert b.counter == (C0 - 1) % (1 << 32)
    assert b.lo_ns < B0 - T <= b.hi_ns and b.width_ns < 100_000
    # the PLC's cycles that ran late (reads that saw an older counter) are left out
    late = boundary_interval(_reads(200, seed=2, late_cycles=5), T)
    assert late.lo_ns < B0 - T <= late.hi_ns and late.width_ns < 150_000


def test_reads_at_one_phase_bound_it_no_better_than_a_period():
    reads = [(B0 + 400_000 + k * T, B0 + 500_000 + k * T, (C0 + k) % (1 << 32)) for k in range(100)]
    b = boundary_interval(reads, T)
    assert b.lo_ns < B0 <= b.hi_ns and b.width_ns > T
    with pytest.raises(ValueError, match="no reads"):
        boundary_interval([], T)


def test_the_lock_moves_the_deadlines_to_the_read_phase_and_tracks_the_boundary():
    lock = PhaseLock(T, read_phase_ns=100_000, step_ns=20_000)
    d = B0 + 7 * T + 650_000  # a deadline 650 us after a boundary
    near = B0 + 7 * T + 300_000
    assert lock.next_deadline(d) == d  # no boundary measured yet: left alone
    lock.start(Boundary(C0, B0 - 10_000, B0 + 10_000))
    moved = lock.next_deadline(d)
    assert moved - d == 450_000 and (moved - B0) % T == 100_000  # the nearer way: at most half a period
    assert lock.measured_phase_ns == 650_000 and lock.phase_ns == 100_000
    assert lock.next_deadline(moved + T) == moved + T and lock.moves == 1  # locked: not moved again
    lock.read_before_boundary()  # the boundary is later than thought: the deadline follows it
    assert lock.next_deadline(moved + 2 * T) == moved + 2 * T + 20_000
    lock.applied_late(300_000)  # early in the cycle and still late: the boundary is earlier
    assert lock.next_deadline(moved + 3 * T) == moved + 3 * T
    lock.applied_late(700_000)  # late in the cycle: the controller's, not the phase's
    assert lock.moved_earlier == 1 and lock.moved_later == 1
    other = PhaseLock(T, read_phase_ns=100_000, step_ns=20_000)
    other.start(Boundary(C0, B0, B0))
    assert other.next_deadline(near) == near - 200_000  # earlier, the nearer way
    assert wrap(900_000, T) == -100_000 and wrap(400_000, T) == 400_000 and wrap(-500_000, T) == -500_000
    off = PhaseLock(T, read_phase_ns=100_000, step_ns=20_000, locked=False)
    off.start(Boundary(C0, B0, B0))
    assert off.next_deadline(d) == d and off.phase_ns == 650_000
    with pytest.raises(ValueError, match="read_phase_ns"):
        PhaseLock(T, read_phase_ns=T // 2, step_ns=1)
