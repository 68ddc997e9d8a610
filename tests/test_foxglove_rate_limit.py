"""The bridge's per-topic rate limit (jlo_msgs_py.foxglove.rate_limit): a token bucket over the
messages' times, checked against its analytic bound."""

from __future__ import annotations

import numpy as np
from jlo_msgs_py.foxglove.rate_limit import BURST, RateLimit

MS = 1_000_000  # ns


def test_zero_forwards_every_message() -> None:
    lim = RateLimit(0.0)
    msgs = [(t, "a", b"") for t in range(0, 100 * MS, MS // 10)]
    assert not lim.active and lim.thin(msgs, [m[0] for m in msgs]) is msgs and lim.limited == 0


def test_a_topic_ten_times_faster_than_the_limit_is_thinned_evenly_to_it() -> None:
    lim = RateLimit(1000.0)
    times = list(range(0, 1000 * MS, MS // 10))  # 10 kHz for 1 s
    kept = [t for t, _, _ in lim.thin([(t, "a", b"") for t in times], times)]
    # the saved-up burst, then one token a millisecond: one kept message per millisecond
    assert len(kept) == BURST + 999
    assert np.all(np.diff(kept[int(BURST):]) == MS)
    assert lim.limited == len(times) - len(kept)


def test_a_topic_at_the_limit_passes_whole_with_its_jitter() -> None:
    rng = np.random.default_rng(7)
    times = (np.arange(5000) * MS + rng.uniform(-0.45, 0.45, 5000) * MS).astype(np.int64)
    times.sort()
    lim = RateLimit(1000.0)
    assert len(lim.thin([(int(t), "a", b"") for t in times], [int(t) for t in times])) == 5000 and lim.limited == 0


def test_every_channel_has_its_own_bucket() -> None:
    lim = RateLimit(100.0)
    msgs = [(t, ch, b"") for t in range(0, 100 * MS, MS) for ch in ("a", "b")]  # each 1 kHz for 0.1 s
    kept = lim.thin(msgs, [m[0] for m in msgs])
    per = {ch: [t for t, c, _ in kept if c == ch] for ch in ("a", "b")}
    assert per["a"] == per["b"] and len(per["a"]) == BURST + 9  # 10 ms a token, over 99 ms


def test_a_gap_leaves_its_tokens_to_the_next_messages_up_to_the_burst() -> None:
    """10 kHz with every other 10 ms lost (as a starved subscription loses them), under 1 kHz: each
    10 ms that arrives (100 samples, 9.9 ms from first to last) keeps the tokens saved over the gap
    (the burst, at most) plus the 9.9 accrued over it: 10 + 9 with a burst of 10, 2 + 9 with the
    smallest; 50 such stretches."""
    times = [t for t in range(0, 1000 * MS, MS // 10) if (t // (10 * MS)) % 2 == 0]
    wide, narrow = RateLimit(1000.0, burst=10.0), RateLimit(1000.0)
    n_wide = len(wide.thin([(t, "a", b"") for t in times], times))
    n_narrow = len(narrow.thin([(t, "a", b"") for t in times], times))
    assert (n_wide, n_narrow) == (50 * 19, 50 * 11)


def test_the_bound_holds_for_any_arrivals() -> None:
    """Between the first kept message and any later one at most BURST + rate x elapsed were kept."""
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.exponential(0.3 * MS, 20_000)).astype(np.int64)
    lim = RateLimit(2000.0)
    kept = np.array([t for t, _, _ in lim.thin([(int(t), "a", b"") for t in times], [int(t) for t in times])])
    count = np.arange(1, len(kept) + 1)
    assert np.all(count <= BURST + (kept - kept[0]) * 2000e-9 + 1e-9)
    assert len(kept) > 0.9 * 2000 * (times[-1] - times[0]) * 1e-9  # and it does not keep much less
