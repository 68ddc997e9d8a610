"""A forecast of the wearer's ankle angle from its own measured past. Pure (numpy + numba).

The ``preview`` planner needs the wearer's torque tau_s,e and the moment arm r over the next
0.25 s (Eqs. 4.2/5.2, 5.5: both functions of the ankle angle theta_e alone in the controller's
model). The reference says nothing about the wearer, and a controller must not read the plant's
gait, so the forecast is made from the measured theta_e only.

ASSUMPTION (beyond the thesis): walking is close to periodic. The forecast of theta_e at cycle
k + j is the angle measured one stride earlier, theta_e(k + j - P), shifted by the difference
between now and one stride ago, which fades out with time constant ``blend`` cycles:

    theta_e(k + j) ~ theta_e(k + j - P) + (theta_e(k) - theta_e(k - P)) exp(-j / blend)

The stride P [cycles] is estimated from the history itself: the lag in [p_min, p_max] that
minimizes the mean squared difference between the last ``window`` cycles and the same cycles one
lag earlier (the best self-match; no heel-strike detector, no topic). While the history is
shorter than p_max + window the forecast holds theta_e at its current value (the wearer held
constant), or, with preview's ``forecast_prior: template``, continues a gait template fitted to the
history so far (:mod:`.gait_prior`).

The forecast repeats the *measured* angle, so it carries what the measurement carries besides the
gait: the ankle encoder's counts (1.5 mrad steps at 4096 counts per revolution) and the stride's own
small irregularities, which the planner would otherwise chase at the drive's limits. :func:`smooth`
takes them out with a centred moving average over ``width`` cycles (ASSUMPTION: the gait's own
content lies below the average's first zero at 1 / (width dt); 25 Hz for the default 41 ms, where
gait data are commonly low-passed at ~6 Hz). Width 1 leaves the forecast as it is.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def push(hist: np.ndarray, count: int, value: float) -> int:
    """Append ``value`` to the ring buffer ``hist`` (``count`` values written so far); returns count + 1."""
    hist[count % hist.shape[0]] = value
    return count + 1


@njit(cache=True, nogil=True)
def _at(hist: np.ndarray, count: int, back: int) -> float:
    """The value written ``back`` cycles before the newest (back = 0: the newest)."""
    return hist[(count - 1 - back) % hist.shape[0]]


def value_back(hist: np.ndarray, count: int, back: int) -> float:
    """The value written ``back`` cycles before the newest (0: the newest). Plain Python: the control
    cycle calls it, and a compiled function first called there would compile in that cycle."""
    return float(hist[(count - 1 - back) % hist.shape[0]])


@njit(cache=True, nogil=True)
def stride_lag(hist: np.ndarray, count: int, p_min: int, p_max: int, window: int) -> int:
    """The lag P in [p_min, p_max] minimizing mean (theta(k - i) - theta(k - i - P))^2 over i < window;
    0 when the history is too short (count < p_max + window) or flat."""
    n = hist.shape[0]
    if count < p_max + window or p_max + window > n or p_min < 1:
        return 0
    best = np.inf
    best_p = 0
    for p in range(p_min, p_max + 1):
        s = 0.0
        for i in range(window):
            d = _at(hist, count, i) - _at(hist, count, i + p)
            s += d * d
            if s >= best:
                break
        if s < best:
            best = s
            best_p = p
    return best_p


def smooth(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average of ``values`` over ``width`` samples (odd; 1 = unchanged), the ends held
    at the first and last value. Plain numpy (deterministic, in whichever thread it runs)."""
    w = int(width)
    if w <= 1 or values.shape[0] < 2 or np.all(values == values[0]):
        return values  # (a held forecast stays exactly held)
    h = w // 2
    padded = np.concatenate([np.full(h, values[0]), values, np.full(h, values[-1])])
    c = np.cumsum(np.concatenate([[0.0], padded]))
    return (c[w:] - c[:-w]) / w


@njit(cache=True, nogil=True)
def forecast(hist: np.ndarray, count: int, lag: int, n: int, blend: float) -> np.ndarray:
    """theta_e of the next ``n`` cycles (k + 1 .. k + n, k = the newest sample), see the module docstring;
    ``lag`` = 0 (or n >= lag): the newest value held."""
    out = np.empty(n)
    now = _at(hist, count, 0)
    if lag <= 0 or n >= lag or count < lag + 1:
        out[:] = now
        return out
    off = now - _at(hist, count, lag)
    for j in range(1, n + 1):
        out[j - 1] = _at(hist, count, lag - j) + off * np.exp(-j / blend)
    return out
