"""The ankle angle finer than the encoder's counts. Pure, no rclpy.

An ASSUMPTION beyond the thesis (Ch. 2 names the absolute magnetic ankle encoder but gives no
estimator): the controller knows the encoder's resolution q = 2 pi / counts per revolution (from
the datasheet), and the encoder reports the angle floored to a whole count, the convention of the
plant's sensor model (``jlo_sim`` ``kernel._encoder``, docs/plant_model.md): a reading ``n q``
means the true angle lies in [n q, (n + 1) q). Within a count the reading says nothing more, so
the estimate is moved on by the measured ankle velocity (one Euler step per cycle) and clamped
into the reading's interval (closed: its upper edge is kept as a limit value):

    est_k = clamp(est_(k-1) + dtheta_e,k dt, n_k q, (n_k + 1) q)

When the angle crosses a count the clamp puts the estimate on the new count's edge, which is where
the true angle is at that instant (to within one cycle's motion), so the estimate re-synchronises at
every crossing and, between crossings, follows the angle with the velocity's error only; it never
leaves the interval the reading guarantees, so its error is below q, like the raw reading's, and on
a ramp it is much smaller than the raw reading's q/2 mean (tests/test_ankle_estimate.py).

A reading that is not a whole count of q (within ``GRID_TOLERANCE`` counts) is not this encoder's:
it is taken as exact and passed through unchanged (the ideal plant, sensors off). The first reading
after a reset, a non-finite estimate or reading, and q = 0 (off) pass the reading through too.
"""

from __future__ import annotations

import math

# a reading within this many counts of a whole count is taken as the encoder's count; the floored
# reading n q divided by q is n to within ~1e-13 for the angles of a gait, an exact angle is that
# close to a whole count with a probability of ~1e-9 per cycle
GRID_TOLERANCE = 1e-9


def resolution_rad(counts_per_rev: int) -> float:
    """q = 2 pi / counts [rad], 0 for 0 counts (off); computed as the plant's sensor model does."""
    return 2.0 * math.pi / counts_per_rev if counts_per_rev > 0 else 0.0


def whole_count(reading: float, q: float) -> bool:
    """Is ``reading`` a whole count n q of resolution ``q`` (> 0)?"""
    c = reading / q
    return abs(c - round(c)) <= GRID_TOLERANCE


def step(previous: float, reading: float, velocity: float, dt: float, q: float) -> float:
    """The estimate of this cycle (module docstring) from the previous one (NaN: none yet), the
    encoder's reading, the measured ankle velocity [rad/s] and the cycle's period [s]."""
    if not (q > 0.0) or not math.isfinite(reading) or not whole_count(reading, q):
        return reading
    if not math.isfinite(previous):
        return reading
    x = previous + velocity * dt if math.isfinite(velocity) else previous
    hi = reading + q
    if x < reading:
        return reading
    if x > hi:
        return hi
    return x
