"""The bridge pump's batch on its way to the server: each message with its log time. Pure (no rclpy).

A batch is what the pump took from every watched subscription in one period: ``(reception time
[ns], channel, CDR bytes)``, topic after topic. With wall time a message's log time is its reception
time; with sim time it is the last /clock that arrived before it (or with it), so a client's plots
line up with the stack's simulated time.
"""

from __future__ import annotations

import struct
from operator import itemgetter
from typing import Any

Message = tuple[int, Any, bytes]  # (reception time [ns], channel, CDR bytes)
Logged = tuple[Any, bytes, int]  # (channel, CDR bytes, log time [ns])

_BY_RECEPTION = itemgetter(0)


def clock_ns(raw: bytes) -> int:
    """A rosgraph_msgs/Clock's time [ns] from its CDR (4-byte encapsulation header, then
    builtin_interfaces/Time: int32 sec, uint32 nanosec, in the header's byte order)."""
    sec, nsec = struct.unpack_from("<iI" if raw[1] == 1 else ">iI", raw, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


def by_reception(batch: list[Message]) -> list[Logged]:
    """Wall time: each message logged at its reception time."""
    return [(ch, data, t) for t, ch, data in batch]


def by_clock(batch: list[Message], clocks: list[Message], sim_now: int) -> tuple[list[Logged], int]:
    """Sim time: the batch in reception order, each message logged at the last of ``clocks`` (the
    /clock messages of the same period, in reception order) that arrived before or with it, or at
    ``sim_now`` (the last /clock before the period) when none did. Returns the logged messages and
    the last /clock now (``sim_now`` when the period had none)."""
    batch.sort(key=_BY_RECEPTION)
    out: list[Logged] = []
    append = out.append
    i, n, stamp = 0, len(clocks), sim_now
    for t, ch, data in batch:
        if i < n and clocks[i][0] <= t:
            while i < n and clocks[i][0] <= t:
                i += 1
            stamp = clock_ns(clocks[i - 1][2])
        append((ch, data, stamp))
    return out, clock_ns(clocks[-1][2]) if clocks else sim_now
