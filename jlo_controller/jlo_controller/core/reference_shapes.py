"""The torque-reference shapes as one compiled scalar function (pure, no rclpy).

:func:`reference_value` (numba) evaluates every shape of :mod:`jlo_controller.core.references` for
one instant from a flat parameter vector (the ``R_*`` layout below, packed by
:func:`jlo_controller.core.references.pack`); :func:`sample_cycles` / :func:`sample_times` loop the
same compiled function over many instants, so the ROS node (one call per cycle) and the offline
path give the same numbers bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from jlo_model.borrow import borrowed
from numba import njit

# ---- flat parameter vector of reference_value ---------------------------------------------------
SHAPE_CONSTANT = 0
SHAPE_TRAPEZOID = 1
SHAPE_LOGISTIC = 2
SHAPE_STEP = 3
SHAPE_SINE = 4
SHAPE_CHIRP = 5
SHAPE_TABLE = 6

R_SHAPE = 0
R_OFFSET = 1  # constant torque added to every shape [Nm]
R_AMPLITUDE = 2  # pulse peak / step height / sine and chirp amplitude [Nm]
R_START = 3  # start time [s] (first pulse, step time, sine/chirp/csv start)
R_PERIOD = 4  # pulse period [s]
R_DURATION = 5  # pulse duration / chirp duration [s]
R_RISE = 6  # pulse rise time [s]
R_FALL = 7  # pulse fall time [s]
R_TRIGGER = 8  # 0 time, 1 gait phase
R_TRIGGER_PHASE = 9  # gait phase of the pulse start [0, 1)
R_COUNT = 10  # number of pulses, 0 = unlimited (time trigger)
R_F0 = 11  # sine frequency / chirp start frequency [Hz]
R_F1 = 12  # chirp end frequency [Hz]
R_SWEEP = 13  # 0 linear, 1 logarithmic
R_PHASE = 14  # sine phase [rad]
R_LOOP = 15  # csv: 1 = repeat the table
N_R = 16

# 10 %-90 % rise time of the logistic 1 / (1 + exp(-s / w)) is 2 ln 9 w.
LOGISTIC_RISE_FACTOR = 2.0 * math.log(9.0)


# ---- the one scalar implementation ---------------------------------------------------------------
@njit(cache=True, inline="always")
def _logistic(s: float) -> float:
    """1 / (1 + exp(-s)) without overflow."""
    if s >= 0.0:
        return 1.0 / (1.0 + math.exp(-s))
    e = math.exp(s)
    return e / (1.0 + e)


@njit(cache=True)
def pulse_value(s: float, peak: float, duration: float, rise: float, fall: float, logistic: bool
                ) -> tuple[float, float]:
    """One pulse, ``s`` seconds after its start: (torque, d torque/dt).

    Trapezoid: linear ramps of ``rise`` and ``fall`` seconds, flat top in between, zero outside
    [0, duration) (Fig. 1.1). Logistic: peak (sigma((s - rise/2)/w_r) - sigma((s - duration +
    fall/2)/w_f)) with w = edge time / (2 ln 9), i.e. the same half-amplitude points and 10-90 %
    edge times, and a continuous derivative (Ch. 6).
    """
    if logistic:
        w_r = rise / LOGISTIC_RISE_FACTOR
        w_f = fall / LOGISTIC_RISE_FACTOR
        a = _logistic((s - 0.5 * rise) / w_r)
        b = _logistic((s - (duration - 0.5 * fall)) / w_f)
        return peak * (a - b), peak * (a * (1.0 - a) / w_r - b * (1.0 - b) / w_f)
    if s < 0.0 or s >= duration:
        return 0.0, 0.0
    if s < rise:
        return peak * s / rise, peak / rise
    top_end = duration - fall
    if s < top_end:
        return peak, 0.0
    return peak * (duration - s) / fall, -peak / fall


@njit(cache=True)
def _table_value(t: float, breaks: np.ndarray, coefs: np.ndarray, loop: bool) -> tuple[float, float]:
    """Piecewise cubic (c3, c2, c1, c0 per interval, powers of t - breaks[i]) and its derivative."""
    n = coefs.shape[0]
    t_first = breaks[0]
    t_last = breaks[n]
    if loop:
        span = t_last - t_first
        t = t_first + (t - t_first) - math.floor((t - t_first) / span) * span
    elif t <= t_first:
        return coefs[0, 3], 0.0
    elif t >= t_last:
        h = t_last - breaks[n - 1]
        c3 = coefs[n - 1, 0]
        c2 = coefs[n - 1, 1]
        c1 = coefs[n - 1, 2]
        c0 = coefs[n - 1, 3]
        return ((c3 * h + c2) * h + c1) * h + c0, 0.0
    i = int(np.searchsorted(breaks, t, side="right")) - 1
    if i < 0:
        i = 0
    elif i >= n:
        i = n - 1
    h = t - breaks[i]
    c3 = coefs[i, 0]
    c2 = coefs[i, 1]
    c1 = coefs[i, 2]
    c0 = coefs[i, 3]
    return ((c3 * h + c2) * h + c1) * h + c0, (3.0 * c3 * h + 2.0 * c2) * h + c1


@njit(cache=True)
def reference_value(t: float, phase: float, stride_period: float, p: np.ndarray, breaks: np.ndarray,
                    coefs: np.ndarray) -> tuple[float, float]:
    """(tau_des [Nm], d tau_des/dt [Nm/s]) at time ``t`` [s]; see the module docstring.

    ``phase`` and ``stride_period`` are the plant's gait phase [0, 1) and stride period [s] at
    ``t`` (only gait-triggered pulses use them; NaN otherwise). ``p`` is the flat parameter vector
    (``R_*``), ``breaks``/``coefs`` the CSV table (unused by the other shapes).
    """
    shape = int(p[R_SHAPE])
    offset = p[R_OFFSET]
    amp = p[R_AMPLITUDE]
    start = p[R_START]
    if shape == SHAPE_TRAPEZOID or shape == SHAPE_LOGISTIC:
        logistic = shape == SHAPE_LOGISTIC
        duration = p[R_DURATION]
        rise = p[R_RISE]
        fall = p[R_FALL]
        tau = 0.0
        dtau = 0.0
        if p[R_TRIGGER] < 0.5:
            period = p[R_PERIOD]
            u = t - start
            n = math.floor(u / period)
            count = int(p[R_COUNT])
            # The pulses overlapping t: the current one and, for the logistic tails, its neighbours.
            for m in range(int(n) - 1, int(n) + 2):
                if m < 0 or (count > 0 and m >= count):
                    continue
                if not logistic and m != n:
                    continue
                a, b = pulse_value(u - m * period, amp, duration, rise, fall, logistic)
                tau += a
                dtau += b
        else:
            if not (math.isfinite(phase) and math.isfinite(stride_period) and stride_period > 0.0):
                return offset, 0.0  # no gait (locked ankle): no gait-triggered pulses
            since = phase - p[R_TRIGGER_PHASE]
            since = (since - math.floor(since)) * stride_period  # time since the latest trigger [s]
            for m in range(-1, 2):  # the previous, the latest and the next trigger
                if not logistic and m != 0:
                    continue
                s = since + m * stride_period
                if t - s < start - 1e-12:
                    continue  # this pulse would have started before the start time
                a, b = pulse_value(s, amp, duration, rise, fall, logistic)
                tau += a
                dtau += b
        return offset + tau, dtau
    if shape == SHAPE_STEP:
        if t < start:
            return offset, 0.0
        return offset + amp, 0.0
    if shape == SHAPE_SINE:
        w = 2.0 * math.pi * p[R_F0]
        s = t - start
        if s < 0.0:
            return offset + amp * math.sin(p[R_PHASE]), 0.0
        arg = w * s + p[R_PHASE]
        return offset + amp * math.sin(arg), amp * w * math.cos(arg)
    if shape == SHAPE_CHIRP:
        s = t - start
        duration = p[R_DURATION]
        if s < 0.0 or s > duration:
            return offset, 0.0
        f0 = p[R_F0]
        f1 = p[R_F1]
        if p[R_SWEEP] < 0.5:
            arg = 2.0 * math.pi * (f0 * s + 0.5 * (f1 - f0) / duration * s * s)
            f = f0 + (f1 - f0) * s / duration
        else:
            beta = math.log(f1 / f0) / duration
            if beta == 0.0:
                arg = 2.0 * math.pi * f0 * s
                f = f0
            else:
                arg = 2.0 * math.pi * f0 * (math.exp(beta * s) - 1.0) / beta
                f = f0 * math.exp(beta * s)
        return offset + amp * math.sin(arg), amp * 2.0 * math.pi * f * math.cos(arg)
    if shape == SHAPE_TABLE:
        a, b = _table_value(t - start, breaks, coefs, p[R_LOOP] > 0.5)
        return offset + a, b
    return offset, 0.0


@njit(cache=True)
def sample_cycles(k0: int, period_ns: int, phases: np.ndarray, stride_periods: np.ndarray, p: np.ndarray,
                  breaks: np.ndarray, coefs: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = reference_value(t_k, ...)`` for cycles k = k0 + i, t_k = (k period_ns) * 1e-9.

    The arrays are borrowed (``jlo_model.borrow``): passing them into ``reference_value`` each
    cycle otherwise costs atomic reference counts, ~60 ns per cycle, 18 ms of an entrainment run of
    300 strides. The caller holds the arrays for the call; no number changes."""
    phases, stride_periods = borrowed(phases), borrowed(stride_periods)
    p, breaks, coefs, out = borrowed(p), borrowed(breaks), borrowed(coefs), borrowed(out)
    for i in range(out.shape[0]):
        t = float((k0 + i) * period_ns) * 1e-9
        a, b = reference_value(t, phases[i], stride_periods[i], p, breaks, coefs)
        out[i, 0] = a
        out[i, 1] = b


@njit(cache=True)
def sample_times(t: np.ndarray, phases: np.ndarray, stride_periods: np.ndarray, p: np.ndarray,
                 breaks: np.ndarray, coefs: np.ndarray, out: np.ndarray) -> None:
    """As :func:`sample_cycles` at the instants ``t`` [s] (arrays borrowed the same way)."""
    t, phases, stride_periods = borrowed(t), borrowed(phases), borrowed(stride_periods)
    p, breaks, coefs, out = borrowed(p), borrowed(breaks), borrowed(coefs), borrowed(out)
    for i in range(t.shape[0]):
        a, b = reference_value(t[i], phases[i], stride_periods[i], p, breaks, coefs)
        out[i, 0] = a
        out[i, 1] = b

