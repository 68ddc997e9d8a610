"""The PLC's cycle counter as the bridge reads it: unwrapped, and how the reads fell on the PLC's
cycles. Pure: no rclpy, no pyads.

The PLC counts its task cycles in a UDINT (it wraps after 49 days at 1 kHz). The bridge reads it
once per bridge cycle, on its own clock, so a PLC cycle may be read twice (the counter did not
advance between two reads) or not at all (it advanced by more than one: a gap of ``d - 1``
skipped cycles). A counter that goes back by more than half its range is a restarted PLC: the
unwrapped count restarts at its value.
"""

from __future__ import annotations


class PlcCounter:
    """Feed each read's raw counter to :meth:`update`; ``count`` is the unwrapped counter (-1
    before the first read)."""

    def __init__(self, modulus: int = 1 << 32) -> None:
        self.modulus = modulus
        self.count = -1
        self.raw = -1
        self.read_twice = 0  # reads that found the counter where the previous read did
        self.skipped = 0  # PLC cycles never read
        self.gaps = 0  # reads after which one or more PLC cycles were never read
        self.resets = 0  # the counter went back: the PLC restarted

    def update(self, raw: int) -> int:
        """Count one read of counter value ``raw``; returns the unwrapped count."""
        modulus = self.modulus
        raw = int(raw) % modulus
        if self.count < 0:
            self.count = raw
        else:
            d = (raw - self.raw) % modulus
            if d == 0:
                self.read_twice += 1
            elif d > modulus // 2:
                self.resets += 1
                d = 0
                self.count = raw
            elif d > 1:
                self.gaps += 1
                self.skipped += d - 1
            self.count += d
        self.raw = raw
        return self.count
