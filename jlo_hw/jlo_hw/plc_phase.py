"""Where the bridge's deadlines fall in the PLC's task cycle, from the PLC's cycle counter alone,
and the phase lock that keeps them just after the PLC's cycle. Pure: no rclpy, no pyads.

Why it matters: the bridge writes a command as soon as the controller's answer arrives, and the
PLC applies it at its next task cycle. With the bridge's deadline (where it reads the state) a
time ``phi`` after the PLC's cycle boundary (where the PLC's counter advances and its new state is
out), the command for the state read at the deadline is applied at the next PLC cycle if it is
on the PLC before about ``T - phi`` (``T`` the PLC's period, less the time the PLC's cycle takes
to read its inputs), and is read back in the next state: state k + 1, as on the simulated plant.
Written later, it shows in state k + 2. So the bridge should read *just after* a PLC cycle.

**The boundary from the counter** (:func:`boundary_interval`): a sum-read sent at ``t_send`` and
answered at ``t_recv`` that returns counter ``c`` was served between the boundary where the counter
became ``c`` and the next one. With the PLC's cycles ``T`` apart, every read bounds the time
``B0`` at which the counter became the first read's value: ``B0 <= t_recv - n T`` and
``B0 > t_send - (n + 1) T`` (``n`` the counter's advance since the first read). Reads at one phase
of the cycle bound it no better than a period; back-to-back reads at start-up (the drive
disabled) fall at every phase, and the bounds close in to about one request's latency.

**The lock** (:class:`PhaseLock`): each deadline is moved (by at most half a period, once) so
that it falls ``read_phase_ns`` after the estimated boundary, and the estimate is corrected on the
cycle's own evidence, with no request of its own: a PLC cycle read twice by two reads on time says
the read came before the boundary (the estimate moves later by ``step_ns``); a command written
early in the cycle (before half the period) that the PLC applied a cycle late says the boundary
came earlier (the estimate moves earlier). A PLC whose clock drifts against the bridge's thus
stays within those two corrections of the target. (An assumption beyond the thesis, which has
no network between the controller and the drive.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

#: at most this fraction of the bounds is left out on either side where they cross (a PLC cycle
#: that ran late makes a read see an older counter)
ROBUST_FRACTION = 0.25


@dataclass(frozen=True)
class Boundary:
    """When the PLC's counter became ``counter``: between ``lo_ns`` and ``hi_ns`` (CLOCK_MONOTONIC)."""

    counter: int
    lo_ns: int
    hi_ns: int

    @property
    def mid_ns(self) -> int:
        return (self.lo_ns + self.hi_ns) // 2

    @property
    def width_ns(self) -> int:
        return self.hi_ns - self.lo_ns


def boundary_interval(samples: Sequence[tuple[int, int, int]], period_ns: int,
                      modulus: int = 1 << 32) -> Boundary:
    """The boundary of the first read's counter from reads ``(t_send_ns, t_recv_ns, counter)``
    (module docstring): the tightest bounds; where they cross, the outermost are left out one by
    one from each side (up to ``ROBUST_FRACTION`` of them), and if they still cross, their
    midpoint. ValueError without samples."""
    if not samples:
        raise ValueError("no reads to bound the PLC's cycle boundary with")
    c0 = int(samples[0][2])
    lows, highs = [], []
    for t_send, t_recv, c in samples:
        n = (int(c) - c0) % modulus
        if n > modulus // 2:
            continue  # the counter went back (the PLC restarted): not this schedule
        lows.append(int(t_send) - (n + 1) * period_ns)
        highs.append(int(t_recv) - n * period_ns)
    lows.sort()
    highs.sort()
    k, k_max = 0, int(ROBUST_FRACTION * len(lows))
    while lows[len(lows) - 1 - k] > highs[k] and k < k_max:
        k += 1
    lo, hi = lows[len(lows) - 1 - k], highs[k]
    if lo > hi:
        lo = hi = (lo + hi) // 2
    return Boundary(c0, lo, hi)


def wrap(x: float, period: float) -> float:
    """``x`` wrapped into [-period / 2, period / 2)."""
    return (x + period / 2) % period - period / 2


class PhaseLock:
    """The deadlines' phase against the PLC's cycle (module docstring). ``locked`` False: only
    measured (the deadlines are left where they fall)."""

    def __init__(self, period_ns: int, read_phase_ns: int, step_ns: int, locked: bool = True) -> None:
        if not 0 <= read_phase_ns < period_ns // 2:
            raise ValueError(f"read_phase_ns = {read_phase_ns} must be in [0, {period_ns // 2})")
        if not 0 < step_ns <= period_ns // 10:
            raise ValueError(f"step_ns = {step_ns} must be in (0, {period_ns // 10}]")
        self.period_ns = period_ns
        self.read_phase_ns = read_phase_ns
        self.step_ns = step_ns
        self.locked = locked
        self.boundary_ns: float | None = None  # an estimated boundary time of the PLC's cycle
        self.uncertainty_ns = math.nan  # the start-up bounds' width
        self.measured_phase_ns = math.nan  # the first deadline's phase before any move
        self.phase_ns = math.nan  # the last deadline's phase after the lock
        self.moved_later = 0
        self.moved_earlier = 0
        self.moves = 0  # deadlines moved

    def start(self, boundary: Boundary) -> None:
        self.boundary_ns = float(boundary.mid_ns)
        self.uncertainty_ns = float(boundary.width_ns)
        self.measured_phase_ns = math.nan

    def phase_of(self, deadline_ns: int) -> float:
        """The time from the PLC's boundary before ``deadline_ns`` to it [ns], in [0, T)."""
        assert self.boundary_ns is not None
        return (deadline_ns - self.boundary_ns) % self.period_ns

    def next_deadline(self, deadline_ns: int) -> int:
        """``deadline_ns`` moved to ``read_phase_ns`` after the PLC's boundary (if locked)."""
        if self.boundary_ns is None:
            return deadline_ns
        phase = self.phase_of(deadline_ns)
        if math.isnan(self.measured_phase_ns):
            self.measured_phase_ns = phase
        if self.locked:
            shift = int(round(wrap(self.read_phase_ns - phase, self.period_ns)))
            if shift:
                self.moves += 1
                deadline_ns += shift
                phase = self.phase_of(deadline_ns)
        self.phase_ns = phase
        return deadline_ns

    def read_before_boundary(self) -> None:
        """A PLC cycle read twice by two reads on time: the boundary is later than estimated."""
        if self.boundary_ns is not None:
            self.boundary_ns += self.step_ns
            self.moved_later += 1

    def applied_late(self, written_after_deadline_ns: int) -> None:
        """A command written this long after its window's deadline was applied a PLC cycle late:
        if that was within the first half of the cycle, the boundary is earlier than estimated."""
        if self.boundary_ns is not None and written_after_deadline_ns < self.period_ns // 2:
            self.boundary_ns -= self.step_ns
            self.moved_earlier += 1
