"""Velocity-step records of the motor identification (Chapter 3, Sec. 3.1-3.2): cutting the
steps out of the command/velocity data, their time-domain metrics (overshoot, peak and rise time,
the 10-50 % slope), the initial guesses of Eqs. 3.6-3.8 and the acceleration limit from the slopes'
plateau (Fig. 3.4). Part of :mod:`jlo_ident.core.motor`, which re-exports every name."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from .signals import require_finite

SEGMENTS_PER_RECORD = 3  # Sec. 3.1
MAX_DEAD_TIME = 8  # transport delay a step record is realigned by at most [samples]
DEAD_BAND = 1e-3  # the response has begun once it leaves the rest by this fraction of the level ...
DEAD_NOISE = 5.0  # ... and by this many standard deviations of the rest before the step
RELIABLE_ONSET = 20.0  # a step's onset is measured on its own when its level is this many bands
PLATEAU_TOLERANCE = 0.01  # slopes of acceleration-limited steps agree within 1 %
MIN_PLATEAU_STEPS = 2


# ---- step records -------------------------------------------------------------------------------
@dataclass(frozen=True)
class StepRecord:
    """One velocity step: the command and velocity over 3 hold lengths, the rising edge at ``edge``.

    Samples are one control cycle apart; ``velocity[i]`` is the state stamped like ``command[i]``.
    """

    level_rad_s: float
    hold: int
    edge: int
    command: np.ndarray
    velocity: np.ndarray
    sample_rate_hz: float
    start_index: int = 0  # index of the record's first sample in the whole time series
    dead_time: int = 0  # samples the velocity was moved earlier by (the larger of rise and fall; realign)

    @property
    def t_s(self) -> np.ndarray:
        return (np.arange(self.command.size) - self.edge) / self.sample_rate_hz


def extract_step_records(command: np.ndarray, velocity: np.ndarray, sample_rate_hz: float,
                         min_hold: int = 20) -> list[StepRecord]:
    """Cut the time series into step records: every run of a constant nonzero command that starts
    and ends at rest. The record spans [edge - hold/2, edge + 2.5 hold), 3 segments of ``hold``
    samples, with both edges at a segment's centre. Steps without that much data around them (the
    bag starts or ends inside them) are refused, as are runs shorter than ``min_hold``."""
    u = np.asarray(command, dtype=float)
    y = np.asarray(velocity, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise DataError(f"command and velocity must be 1-D of equal length, got {u.shape} and {y.shape}")
    require_finite("motor velocity command", u)
    require_finite("motor velocity", y)
    n = u.size
    change = np.flatnonzero(np.diff(u) != 0.0) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [n]))
    records: list[StepRecord] = []
    truncated = 0
    for a, b in zip(starts, stops, strict=True):
        level = u[a]
        if level == 0.0 or b - a < min_hold:
            continue
        if a == 0 or u[a - 1] != 0.0 or (b < n and u[b] != 0.0):
            continue  # not a step from rest back to rest
        hold = int(b - a)
        pre = hold // 2
        lo, hi = int(a - pre), int(a - pre + SEGMENTS_PER_RECORD * hold)
        if lo < 0 or hi > n or np.any(u[lo:a] != 0.0) or np.any(u[b:hi] != 0.0):
            truncated += 1
            continue
        records.append(StepRecord(float(level), hold, int(a - lo), u[lo:hi].copy(), y[lo:hi].copy(),
                                  float(sample_rate_hz), lo))
    if not records:
        extra = f" ({truncated} steps lack rest before/after them: truncated bag?)" if truncated else ""
        raise DataError("no velocity steps found in the motor command: need runs of a constant nonzero "
                        f"command from rest back to rest (Sec. 3.1){extra}")
    return realign(records)


def _rest(rec: StepRecord) -> tuple[float, float]:
    """The velocity at rest just before the step and the rest's standard deviation."""
    rest = rec.velocity[:rec.edge]
    return (float(rest[-1]) if rest.size else 0.0), (float(np.std(rest)) if rest.size > 1 else 0.0)


def _onset(rec: StepRecord, at: int) -> tuple[int, bool]:
    """Samples between the ZOH's first response sample to the command change at index ``at`` (the
    state after the first changed command) and the first sample that leaves the value before it,
    and whether the step is large enough to tell."""
    y = rec.velocity
    _base, std = _rest(rec)
    before = float(y[at])
    band = max(DEAD_BAND * abs(rec.level_rad_s), DEAD_NOISE * std)
    after = np.abs(y[at + 1:at + 2 + MAX_DEAD_TIME] - before) > band
    d = int(np.argmax(after)) if after.any() else 0
    return d, abs(rec.level_rad_s) >= RELIABLE_ONSET * band and bool(after.any())


def first_sample_response(records: Sequence[StepRecord]) -> tuple[float, float]:
    """The first response sample per unit of step, over all steps (least squares, weighted by the
    level: y[edge + 1] - rest = r1 * level), and its standard error from the rests' noise. The
    ZOH-sampled drive moves in that sample (r1 > 0); a transport delay leaves it at rest."""
    num = den = var = 0.0
    for r in records:
        base, std = _rest(r)
        level = r.level_rad_s
        num += level * (float(r.velocity[r.edge + 1]) - base)
        den += level * level
        var += level * level * std * std
    return num / den, (var ** 0.5) / den


def realign(records: list[StepRecord]) -> list[StepRecord]:
    """Take a transport delay out of the records (assumption beyond the thesis, whose drive ran in
    the PLC: none there). The plant's data follow the ZOH reading -- the state after a step's first
    command already moves -- but a PLC behind ADS applies a command one or more cycles later (the
    hardware bridge). When that first sample does not move (:func:`first_sample_response` within
    3 standard errors of 0), a step whose response stays at rest d samples longer is moved d
    samples earlier, its rise and its fall each by their own d (a loaded link's delay changes
    between them), spliced in the settled plateau, its end padded with its last value: the fits
    see the drive's own dynamics. d is the edge's own where the step is large against the rest's
    noise, else the median of those. Data whose first sample moves (the plant's) are returned
    unchanged."""
    r1, se = first_sample_response(records)
    if r1 > max(3.0 * se, 1e-9):
        return records
    rises = [_onset(r, r.edge) for r in records]
    falls = [_onset(r, r.edge + r.hold) for r in records]
    reliable = [d for d, ok in rises + falls if ok]
    if not any(reliable):
        return records
    median = int(np.median(reliable))
    out = []
    for r, (d_rise, ok_rise), (d_fall, ok_fall) in zip(records, rises, falls, strict=True):
        a = d_rise if ok_rise else median
        b = d_fall if ok_fall else median
        if a == 0 and b == 0:
            out.append(r)
            continue
        # the rise moved a samples earlier, the fall b (spliced in the plateau between them, where
        # the velocity is settled), the end padded with the last value
        split = r.edge + r.hold // 2
        v = np.concatenate((r.velocity[a:split + a], r.velocity[split + b:]))
        v = np.concatenate((v, np.full(r.velocity.size - v.size, r.velocity[-1])))[:r.velocity.size]
        out.append(StepRecord(r.level_rad_s, r.hold, r.edge, r.command, v, r.sample_rate_hz, r.start_index,
                              max(a, b)))
    return out


# ---- step response metrics (Eqs. 3.6-3.8, Sec. 3.2) --------------------------------------------
@dataclass(frozen=True)
class StepMetrics:
    level_rad_s: float
    steady_state_rad_s: float
    peak_rad_s: float
    overshoot: float  # M of Eq. 3.6 (fraction)
    peak_time_s: float
    slope_10_50_rad_s2: float  # Sec. 3.2
    max_finite_difference_accel_rad_s2: float


def _crossing_time(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time y crosses ``level`` upwards, linearly interpolated."""
    above = np.flatnonzero(y >= level)
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    y0, y1 = y[i - 1], y[i]
    return float(t[i - 1] + (level - y0) / (y1 - y0) * (t[i] - t[i - 1]))


def step_metrics(rec: StepRecord) -> StepMetrics:
    """Overshoot (Eq. 3.6), peak time and the 10-50 % slope (Sec. 3.2) of one step (level > 0 or < 0)."""
    sign = 1.0 if rec.level_rad_s > 0 else -1.0
    t = rec.t_s
    y = sign * rec.velocity
    level = abs(rec.level_rad_s)
    on = slice(rec.edge, rec.edge + rec.hold)
    y_on, t_on = y[on], t[on]
    tail = y_on[int(0.75 * rec.hold):]
    ss = float(np.mean(tail))
    if not ss > 0.05 * level:
        raise DataError(f"the motor did not follow the {rec.level_rad_s:.4g} rad/s step (steady state "
                        f"{sign * ss:.4g} rad/s): is the drive enabled?")
    ipk = int(np.argmax(y_on))
    peak = float(y_on[ipk])
    # parabolic refinement of the peak time
    tpk = float(t_on[ipk])
    if 0 < ipk < y_on.size - 1:
        ym, y0, yp = y_on[ipk - 1], y_on[ipk], y_on[ipk + 1]
        den = ym - 2 * y0 + yp
        if den < 0:
            tpk += 0.5 * (ym - yp) / den / rec.sample_rate_hz
    t10 = _crossing_time(t_on, y_on, 0.1 * level)
    t50 = _crossing_time(t_on, y_on, 0.5 * level)
    slope = 0.4 * level / (t50 - t10) if (math.isfinite(t10) and math.isfinite(t50) and t50 > t10) else math.nan
    fd = float(np.max(np.abs(np.diff(rec.velocity)))) * rec.sample_rate_hz
    return StepMetrics(rec.level_rad_s, sign * ss, sign * peak, (peak - ss) / ss, tpk, slope, fd)


def damping_from_overshoot(overshoot: float) -> float:
    """Eq. 3.7 with the standard pi^2 (the thesis prints pi): zeta = sqrt(ln^2 M / (ln^2 M + pi^2))."""
    if not overshoot > 0.0:
        return 1.0
    ln2 = math.log(overshoot) ** 2
    return math.sqrt(ln2 / (ln2 + math.pi**2))


def initial_guess(m: StepMetrics, rise_time_s: float | None = None) -> tuple[float, float]:
    """(omega_n, zeta) from the overshoot and damped frequency of a step (Eqs. 3.6-3.8).

    The damped frequency follows from the time of the first peak, t_p = pi / omega_d. Without
    overshoot (zeta >= 1) omega_n is taken from the 10-90 % rise time of a critically damped
    system, omega_n = 3.36 / t_r.
    """
    if m.overshoot > 1e-4 and m.peak_time_s > 0.0:
        zeta = damping_from_overshoot(m.overshoot)
        omega_d = math.pi / m.peak_time_s
        return omega_d / math.sqrt(1.0 - zeta * zeta), zeta  # Eq. 3.8
    if rise_time_s is None or not rise_time_s > 0.0:
        raise DataError("cannot guess omega_n: the step shows neither overshoot nor a rise time")
    return 3.36 / rise_time_s, 1.0


def rise_time_10_90(rec: StepRecord) -> float:
    sign = 1.0 if rec.level_rad_s > 0 else -1.0
    t, y = rec.t_s[rec.edge:rec.edge + rec.hold], sign * rec.velocity[rec.edge:rec.edge + rec.hold]
    level = abs(rec.level_rad_s)
    return _crossing_time(t, y, 0.9 * level) - _crossing_time(t, y, 0.1 * level)


@dataclass(frozen=True)
class AccelerationLimit:
    value_rad_s2: float | None
    plateau_levels_rad_s: tuple[float, ...]
    slopes_rad_s2: tuple[float, ...]
    levels_rad_s: tuple[float, ...]
    message: str


def acceleration_limit(metrics: Sequence[StepMetrics], min_level_rad_s: float | None = None,
                       tolerance: float = PLATEAU_TOLERANCE) -> AccelerationLimit:
    """Sec. 3.2: mean of the 10-50 % slopes of the large steps whose slopes plateau (Fig. 3.4).

    The plateau is the longest run of steps, from the largest level down, whose slopes stay within
    ``tolerance`` of the run's mean (the thesis averaged 2000-7000 rpm by eye). ``min_level_rad_s``
    instead fixes the plateau to the levels at or above it.
    """
    ms = sorted((m for m in metrics if math.isfinite(m.slope_10_50_rad_s2)), key=lambda m: abs(m.level_rad_s))
    levels = tuple(abs(m.level_rad_s) for m in ms)
    slopes = tuple(m.slope_10_50_rad_s2 for m in ms)
    if min_level_rad_s is not None:
        run = [i for i, lv in enumerate(levels) if lv >= min_level_rad_s]
    else:
        run = []
        for i in range(len(ms) - 1, -1, -1):
            cand = run + [i]
            mean = float(np.mean([slopes[j] for j in cand]))
            if all(abs(slopes[j] - mean) <= tolerance * mean for j in cand):
                run = cand
            else:
                break
    if len(run) < MIN_PLATEAU_STEPS:
        return AccelerationLimit(None, (), slopes, levels,
                                 f"no acceleration plateau: fewer than {MIN_PLATEAU_STEPS} of the largest steps "
                                 f"have 10-50 % slopes within {100 * tolerance:.0f} % of each other "
                                 f"(slopes of the largest steps: "
                                 + ", ".join(f"{s:.0f}" for s in slopes[-3:]) + " rad/s^2)")
    plateau = sorted(run)
    value = float(np.mean([slopes[j] for j in plateau]))
    lo_level = levels[plateau[0]]
    msg = (f"mean 10-50 % slope of {len(plateau)} steps from {lo_level:.4g} rad/s up "
           f"(Sec. 3.2): {value:.6g} rad/s^2")
    return AccelerationLimit(value, tuple(levels[j] for j in plateau), slopes, levels, msg)

