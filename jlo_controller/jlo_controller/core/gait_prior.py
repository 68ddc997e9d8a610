"""A prior for the wearer forecast of the first stride: a gait template fitted to the short history.
Pure (numpy + numba; never rclpy).

The ``preview`` planner forecasts the wearer's ankle angle theta_e from one measured stride ago
(:mod:`.gait_forecast`). Until the history holds ``p_max + window`` cycles (1.9 s with the
defaults) there is no stride estimate, and the forecast holds theta_e at its current value: the
pulses of the first stride are planned with a wearer that does not move.

ASSUMPTION (beyond the thesis): before the experiment the lab has recorded the same wearer walking
(a calibration walk) and kept the stride average of the ankle angle over the gait cycle, a template
theta_T(phi), phi in [0, 1) (as the phase estimator's template, :mod:`.phase_estimator`). Its phase
origin is arbitrary. While no stride estimate exists, the history measured so far (at least
``min_cycles``) is matched against the template: the stride period T [cycles] in [p_min, p_max],
the phase phi_0 of the newest sample and an angle offset b minimize

    sum_i (theta(k - i) - theta_T(phi_0 - i / T) - b)^2,   i = 0, step, 2 step, ... < history

(b in closed form: the mean residual; T and phi_0 on a coarse grid against every COARSE_STEP-th
cycle, then on a finer grid around the best against every SAMPLE_STEP-th).
The forecast then continues the template, its offset to the newest measurement fading as the
periodic forecast's does (time constant ``blend`` cycles):

    theta_e(k + j) ~ theta_T(phi_0 + j / T) + b + (theta(k) - theta_T(phi_0) - b) exp(-j / blend)

A template that does not fit the wearer (RMS residual above ``max_rms_rad``) is not used: the
forecast holds, as without a prior. The template is tabulated on ``TABLE`` phases (linear
interpolation: ~1e-5 rad from the spline for a smooth gait).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from jlo_model.errors import GaitProfileError
from jlo_model.gait import GaitProfile, check_samples, read_csv_samples
from numba import njit

TABLE = 1000  # samples of the tabulated template over one cycle
PHASE_STEPS = 200  # coarse grid of phi_0
PERIOD_STEP = 10  # coarse grid of T [cycles]
COARSE_STEP = 20  # every 20th cycle of the history enters the coarse grid's match (a gait is smooth at 50 Hz)
SAMPLE_STEP = 5  # every 5th cycle enters the fine grid's match and the RMS residual

TRAINING_TEMPLATE = Path(__file__).resolve().parents[1] / "config" / "gait_prior_tuning.csv"


def template_table(profile: GaitProfile) -> np.ndarray:
    """A gait profile's angle [rad] at phases j / TABLE, j = 0 .. TABLE - 1."""
    return np.ascontiguousarray(profile.angle_rad(np.arange(TABLE) / TABLE), dtype=np.float64)


def samples_table(phase_percent: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Samples of one gait cycle (phases in [0, 100) %, the cycle closing on the first sample) tabulated at
    phases j / TABLE through the periodic cubic spline of the samples: the curve
    :func:`jlo_model.gait.close_profile` makes of them (the same unique spline; solved here with numpy, so
    the controller never imports scipy)."""
    x = np.r_[np.asarray(phase_percent, float), 100.0] / 100.0
    y = np.r_[np.asarray(angle_rad, float), float(angle_rad[0])]
    n = x.size - 1
    h = np.diff(x)
    # second derivatives m_0..m_{n-1} (m_n = m_0): h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = rhs_i
    a = np.zeros((n, n))
    rhs = np.empty(n)
    for i in range(n):
        hp, hn = h[i - 1], h[i]
        a[i, (i - 1) % n] += hp
        a[i, i] += 2.0 * (hp + hn)
        a[i, (i + 1) % n] += hn
        rhs[i] = 6.0 * ((y[i + 1] - y[i]) / hn - (y[i] - y[i - 1 if i > 0 else n - 1]) / hp)
    m = np.linalg.solve(a, rhs)
    m = np.r_[m, m[0]]
    ph = np.arange(TABLE) / TABLE
    k = np.clip(np.searchsorted(x, ph, side="right") - 1, 0, n - 1)
    t = ph - x[k]
    hk = h[k]
    c1 = (y[k + 1] - y[k]) / hk - hk * (2.0 * m[k] + m[k + 1]) / 6.0
    out = y[k] + t * (c1 + t * (m[k] / 2.0 + t * (m[k + 1] - m[k]) / (6.0 * hk)))
    return np.ascontiguousarray(out, dtype=np.float64)


def load_template(csv_path: str = "") -> np.ndarray:
    """The tabulated template of a ``phase_percent,angle_deg`` CSV (``""``: the one learned on the training
    walk, ``config/gait_prior_tuning.csv``), its rows read and checked as a gait profile's
    (:func:`jlo_model.gait.read_csv_samples`, :func:`jlo_model.gait.check_samples`). Every problem raises
    GaitProfileError naming the file."""
    p = Path(csv_path) if csv_path else TRAINING_TEMPLATE
    phase_percent, angle_deg = read_csv_samples(p)
    try:
        phase, angle = check_samples(phase_percent, np.radians(angle_deg))
    except GaitProfileError as exc:
        raise GaitProfileError(f"{p}: {exc}") from None
    if phase[-1] >= 1.0:
        raise GaitProfileError(f"{p}: a gait template's phases lie in [0, 100) % (the cycle closes on its first row)")
    return samples_table(np.asarray(phase_percent, dtype=float), angle)


@njit(cache=True, nogil=True)
def _at_phase(table: np.ndarray, phi: float) -> float:
    n = table.shape[0]
    x = (phi - math.floor(phi)) * n
    i = int(x)
    if i >= n:
        i = n - 1
    f = x - i
    return table[i] * (1.0 - f) + table[(i + 1) % n] * f


@njit(cache=True, nogil=True)
def _cost(hist: np.ndarray, count: int, length: int, table: np.ndarray, period: float, phi0: float, step: int,
          bound: float) -> tuple[float, float]:
    """(sum of squared residuals about their mean, offset b = the mean) of the template at (T, phi_0)
    against the newest ``length`` cycles of the history, every ``step``-th. Stops with inf once the
    samples so far exceed ``bound`` (their own centred sum never exceeds the whole one's)."""
    n = hist.shape[0]
    s = 0.0
    s2 = 0.0
    m = 0
    for i in range(0, length, step):
        d = hist[(count - 1 - i) % n] - _at_phase(table, phi0 - i / period)
        s += d
        s2 += d * d
        m += 1
        if (m & 15) == 0 and s2 - s * s / m > bound:
            return math.inf, 0.0
    b = s / m
    return s2 - m * b * b, b


@njit(cache=True, nogil=True)
def fit(hist: np.ndarray, count: int, table: np.ndarray, p_min: int, p_max: int, min_cycles: int
        ) -> tuple[float, float, float, float]:
    """(T [cycles], phi_0, b [rad], RMS residual [rad]) of the template against the history (module
    docstring); T = 0 when the history is shorter than ``min_cycles``."""
    length = min(count, hist.shape[0])
    if length < min_cycles or p_min < 1 or p_max < p_min:
        return 0.0, 0.0, 0.0, math.inf
    best = math.inf
    bt = float(p_min)
    bp = 0.0
    for p in range(p_min, p_max + 1, PERIOD_STEP):
        for j in range(PHASE_STEPS):
            c, _ = _cost(hist, count, length, table, float(p), j / PHASE_STEPS, COARSE_STEP, best)
            if c < best:
                best, bt, bp = c, float(p), j / PHASE_STEPS
    # refine: every cycle of T and a 10x finer phase around the coarse optimum, on the finer samples
    t0, p0 = bt, bp
    best, _ = _cost(hist, count, length, table, t0, p0, SAMPLE_STEP, math.inf)
    for dp in range(-PERIOD_STEP, PERIOD_STEP + 1):
        t = t0 + dp
        if t < p_min or t > p_max:
            continue
        for j in range(-10, 11):
            ph = p0 + j / (10.0 * PHASE_STEPS)
            c, _ = _cost(hist, count, length, table, t, ph, SAMPLE_STEP, best)
            if c < best:
                best, bt, bp = c, t, ph
    c, b = _cost(hist, count, length, table, bt, bp, SAMPLE_STEP, math.inf)
    m = (length + SAMPLE_STEP - 1) // SAMPLE_STEP
    return bt, bp - math.floor(bp), b, math.sqrt(max(c, 0.0) / m)


@njit(cache=True, nogil=True)
def forecast(hist: np.ndarray, count: int, table: np.ndarray, period: float, phi0: float, offset: float, n: int,
             blend: float) -> np.ndarray:
    """theta_e of the next ``n`` cycles from the fitted template (module docstring)."""
    out = np.empty(n)
    now = hist[(count - 1) % hist.shape[0]]
    off = now - _at_phase(table, phi0) - offset
    for j in range(1, n + 1):
        out[j - 1] = _at_phase(table, phi0 + j / period) + offset + off * np.exp(-j / blend)
    return out
