"""Lost samples from the publisher's sequence numbers (jlo_msgs_py.foxglove.gaps): exact with one
publisher, nothing counted otherwise, a number that goes back restarts the count."""

from __future__ import annotations

from jlo_msgs_py.foxglove.gaps import SequenceGaps


def test_gaps_between_and_across_batches_are_the_lost_samples() -> None:
    g = SequenceGaps()
    g.publishers(1)
    assert g.feed([101, 102, 105]) == 2  # the first number is counted from: 1..100 came before
    assert g.feed([106, 110]) == 3
    assert g.feed([]) == 0 and g.feed([111, None, 112]) == 0
    assert g.lost == 5


def test_nothing_is_counted_without_exactly_one_publisher_and_a_restart_counts_from_anew() -> None:
    g = SequenceGaps()
    assert g.feed([1, 5, 9]) == 0  # publishers unknown
    g.publishers(2)
    assert g.feed([3, 900, 4, 901]) == 0  # two writers' numbers interleave
    g.publishers(1)
    assert g.feed([50, 52]) == 1  # counting again, from 50
    assert g.feed([3, 4, 7]) == 2  # went back (a publisher that started over): from 3
    g.restart()
    assert g.feed([20, 21]) == 0 and g.lost == 3
