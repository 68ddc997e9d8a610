"""The bridge's per-channel rate limit (``max_rate_hz``): at most that many messages a second of
each channel reach the clients. Pure (no rclpy).

A live view does not need more of a topic than a person can see, and a lock-step loop that runs
unpaced publishes each per-cycle topic at several times the 1 kHz of real time: every message a
client gets costs its own CPU (a browser's, on the same machine as the loop, at the loop's
priority). What the limit leaves out is counted (``rate_limited`` on diagnostics) and never
reaches a client; the bridge's ROS side takes every message as before (the lost-sample count
stays exact).

The rule is a token bucket per channel over the messages' times: tokens accrue at
``max_rate_hz`` up to ``burst``, a message is forwarded when a whole token is there and takes it.
So a topic at or below the limit passes whole, with its jitter (a 1 kHz topic under a 1 kHz limit
loses nothing to a late sample followed by an early one), and a faster topic is thinned evenly to
the limit. The bridge judges a message by its publisher's time stamp (DDS's source time stamp, as
evenly spaced as it was published), not by when the bridge received it: an idle-class bridge
receives in bursts, and a bucket over bursty times keeps less than the limit. Deterministic: the
same times give the same choice.
"""

from __future__ import annotations

from typing import Any

BURST = 2.0  # the fewest tokens a channel can save up: one sample of jitter either way at the limit


class RateLimit:
    """``keep(channel, t_ns)``: whether a message of ``channel`` stamped ``t_ns`` is forwarded;
    ``max_rate_hz`` 0 forwards everything. ``burst`` (at least :data:`BURST`) is how many tokens a
    channel saves up: the bridge gives it one pump period's worth, so the samples its subscription
    lost before the pump took them (a gap in the times) leave their tokens to the next ones."""

    def __init__(self, max_rate_hz: float, burst: float = BURST) -> None:
        self.burst = max(BURST, burst)
        self.rate_per_ns = max_rate_hz * 1e-9
        self._buckets: dict[Any, tuple[float, int]] = {}  # channel -> (tokens, time of the last message [ns])
        self.limited = 0  # messages left out so far

    @property
    def active(self) -> bool:
        return self.rate_per_ns > 0.0

    def keep(self, channel: Any, t_ns: int) -> bool:
        tokens, last = self._buckets.get(channel, (self.burst, t_ns))
        tokens = min(self.burst, tokens + max(0, t_ns - last) * self.rate_per_ns)
        if tokens >= 1.0:
            self._buckets[channel] = (tokens - 1.0, t_ns)
            return True
        self._buckets[channel] = (tokens, t_ns)
        self.limited += 1
        return False

    def thin(self, messages: list[tuple[int, Any, bytes]], stamps: list[int]) -> list[tuple[int, Any, bytes]]:
        """The ``(reception time [ns], channel, bytes)`` messages the limit forwards, in order,
        each judged by its time in ``stamps`` [ns]."""
        if not self.active:
            return messages
        keep = self.keep
        return [m for m, t in zip(messages, stamps, strict=True) if keep(m[1], t)]
