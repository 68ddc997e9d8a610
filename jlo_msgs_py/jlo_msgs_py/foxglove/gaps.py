"""Messages a subscription lost before the bridge took them, from the publisher's sequence numbers.
Pure (no rclpy).

A best-effort keep-last subscription that is not taken from in time overwrites its oldest samples,
and a shared-memory port that is full drops them; neither is reported to the reader. Every sample
carries its writer's sequence number (rmw's ``publication_sequence_number``: 1, 2, 3, ... per
writer), so a gap between two samples taken one after the other is what was lost between them.

Assumption beyond the rmw API: the count is exact while the topic has one publisher (the per-cycle
topics of the lock-step loop). rmw does not say which writer sent a sample (rclpy's message info
has no writer id), and the numbers of two writers interleave, so with none or several publishers
nothing is counted; a number that goes back (a publisher that started over) only restarts the
count. The first sample after a (re)start is counted from, not against (what came before the
subscription was never the bridge's).
"""

from __future__ import annotations

from collections.abc import Iterable


class SequenceGaps:
    """Counts the gaps in one topic's sequence numbers, as the bridge takes its samples in order."""

    def __init__(self) -> None:
        self.lost = 0
        self._last = 0  # the last number taken; 0: none yet (or restarted)
        self._counting = False

    @property
    def last(self) -> int:
        """The last sequence number taken while counting (0: none since the count (re)started)."""
        return self._last

    def publishers(self, n: int) -> None:
        """The topic's publishers now: gaps count only with exactly one."""
        counting = n == 1
        if counting != self._counting:
            self._counting, self._last = counting, 0

    def restart(self) -> None:
        """A new subscription: the next number is counted from."""
        self._last = 0

    def feed(self, seqs: Iterable[int | None]) -> int:
        """The sequence numbers of the samples taken, in the order taken; returns the ones lost
        among and before them (0 while not counting)."""
        if not self._counting:
            return 0
        last, lost = self._last, 0
        for s in seqs:
            if s is None:  # this rmw does not number its samples
                continue
            if last and s > last + 1:
                lost += s - last - 1
            last = s
        self._last = last
        self.lost += lost
        return lost
