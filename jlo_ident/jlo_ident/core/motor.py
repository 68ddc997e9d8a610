"""Identification of the motor's closed-loop velocity dynamics (Chapter 3).

From velocity steps (Sec. 3.1) with the plant disconnected:

1. the acceleration limit: the slope of each step response between 10 % and 50 % of the
   commanded value; the mean over the large steps whose slopes plateau (Sec. 3.2, Fig. 3.4);
2. the nonparametric frequency response H = S_yu / S_uu (Eqs. 3.1-3.3), each record split into 3
   Hann-windowed segments, auto and cross spectra averaged over all segments of all records used,
   with the coherence of Eq. 3.10;
3. initial guesses of zeta and omega_n from the overshoot and the damped frequency of one step
   response (Eqs. 3.6-3.8);
4. the 2nd-order model of Eq. 3.4 and the 3rd-order model of Eq. 3.5 (in the plant's unit-DC
   reading, ``jlo_sim.core.plant.transfer_function``) fitted by nonlinear least squares (the
   thesis's lsqnonlin) on the coherence- and 1/sqrt(f)-weighted log cost of Eq. 3.9, using only
   the steps below the acceleration limit;
5. the 3rd pole is kept only when an F-test on Eq. 3.9's cost supports it (:func:`third_pole_test`;
   issue 9: noise alone gave a pole at 25 krad/s at 4 kHz, above the Nyquist frequency).

Eq. 3.7 as printed reads zeta = sqrt(ln^2 M / (ln^2 M + pi)); the standard relation between the
overshoot and the damping ratio of a 2nd-order system has pi^2 there, and that is what we
implement (the thesis's zeta = 0.691 for M = 18.3 % is what the misprinted formula gives; pi^2
gives 0.475).

Model domain: the bag holds the velocity *sampled* once per control cycle with the command held
over the cycle (ZOH), and the command stamped k answers the state stamped k. The FRF estimated
from such data is that of the ZOH-sampled system, so by default the fit compares it with the
model's ZOH discretization at the data's sample rate (exact for the plant, and for the hardware
drive whose EtherCAT setpoint is held over the cycle). ``domain="continuous"`` compares with
H(j 2 pi f) as the thesis did at 4 kHz, where the two hardly differ; at 1 kHz the continuous
comparison biases zeta by the sampling's half-cycle delay.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, signal

from ..errors import DataError
from .pole_test import DEGENERATE_POLE_RATIO, PoleTest, third_pole_test  # noqa: F401 (re-exported)
from .results import FitResult
from .signals import require_finite, require_length

SEGMENTS_PER_RECORD = 3  # Sec. 3.1
PLATEAU_TOLERANCE = 0.01  # slopes of acceleration-limited steps agree within 1 %
LINEAR_MARGIN = 0.98  # a step is linear if its model peak acceleration stays below 98 % of the limit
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
    return records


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


# ---- nonparametric FRF (Eqs. 3.1-3.3, 3.10) -------------------------------------------------------
@dataclass(frozen=True)
class FrequencyResponse:
    frequency_hz: np.ndarray
    h: np.ndarray  # Eq. 3.1
    coherence: np.ndarray  # Eq. 3.10
    s_uu: np.ndarray
    s_yy: np.ndarray
    s_yu: np.ndarray
    sample_rate_hz: float
    segments: int


def estimate_frf(records: Sequence[StepRecord], segments_per_record: int = SEGMENTS_PER_RECORD
                 ) -> FrequencyResponse:
    """H = S_yu / S_uu with S_yu = (1/N) conj(F(u)) F(y) (Eqs. 3.1-3.3; the conjugate makes Eq. 3.2's
    product a cross spectrum), averaged over the Hann-windowed segments of all records (Sec. 3.1),
    and the coherence gamma^2 = |S_yu|^2 / (S_yy S_uu) (Eq. 3.10). Frequencies 0 < f <= fs/2.

    The spectra are scipy.signal's Welch estimates (``csd``/``welch``: non-overlapping periodic Hann
    segments, no detrending, the mean over segments), scaled back from a one-sided density to
    Eq. 3.2's (1/N)|F|^2 (issue 10: they agree with the former hand-written FFT loop to ~2e-15 of
    their peak, tests/test_scipy_equivalence.py). Each record gives its first
    ``segments_per_record`` segments of the shortest record's segment length."""
    if not records:
        raise DataError("no step records to estimate the frequency response from")
    fs = records[0].sample_rate_hz
    seg = min(r.command.size for r in records) // segments_per_record
    require_length("step record segment", seg, 16)
    win = signal.windows.hann(seg, sym=False)
    used = seg * segments_per_record
    kw: dict[str, Any] = dict(fs=fs, window=win, nperseg=seg, noverlap=0, detrend=False, scaling="density",
                              return_onesided=True, average="mean")
    s_uu = np.zeros(seg // 2 + 1)
    s_yy = np.zeros(seg // 2 + 1)
    s_yu = np.zeros(seg // 2 + 1, dtype=complex)
    for r in records:
        if r.sample_rate_hz != fs:
            raise DataError("step records have different sample rates")
        u, y = r.command[:used], r.velocity[:used]
        f, p_uu = signal.welch(u, **kw)
        s_uu += p_uu
        s_yy += signal.welch(y, **kw)[1]
        s_yu += signal.csd(u, y, **kw)[1]  # conj(F(u)) F(y), as Eq. 3.2 needs
    # density -> (1/N)|F|^2: times fs sum(w^2) / N, and the one-sided doubling undone (not at DC
    # and, for even N, not at Nyquist), averaged over the records
    scale = np.full(f.size, fs * float(np.sum(win * win)) / seg / len(records))
    scale[1:f.size - 1 if seg % 2 == 0 else f.size] *= 0.5
    s_uu *= scale
    s_yy *= scale
    s_yu *= scale
    count = len(records) * segments_per_record
    keep = f > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        h = s_yu / s_uu
        coh = np.abs(s_yu) ** 2 / (s_yy * s_uu)
    coh = np.where(np.isfinite(coh), np.clip(coh, 0.0, 1.0), 0.0)
    return FrequencyResponse(f[keep], h[keep], coh[keep], s_uu[keep], s_yy[keep], s_yu[keep], fs, count)


# ---- parametric models (Eqs. 3.4, 3.5) -------------------------------------------------------------
def second_order_tf(omega_n: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3.4: (s + omega_n^2) / (s^2 + 2 zeta omega_n s + omega_n^2)."""
    a0 = omega_n * omega_n
    return np.array([1.0, a0]), np.array([1.0, 2.0 * zeta * omega_n, a0])


def third_order_tf(omega_n: float, zeta: float, pole: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3.5 in the plant's unit-DC reading (``jlo_sim.core.plant.transfer_function``):
    (s^2 + p s + p omega_n^2) / ((s + p)(s^2 + 2 zeta omega_n s + omega_n^2))."""
    a0 = omega_n * omega_n
    return (np.array([1.0, pole, pole * a0]),
            np.polymul([1.0, pole], [1.0, 2.0 * zeta * omega_n, a0]))


def _zoh_state_space(num: np.ndarray, den: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, C) of the exact ZOH discretization of the strictly proper num/den (controllable
    canonical form), by scipy.signal.cont2discrete (the matrix exponential of [[A, B], [0, 0]] dt;
    bit for bit what the former hand-written expm gave, tests/test_scipy_equivalence.py)."""
    den = np.asarray(den, dtype=float)
    num = np.asarray(num, dtype=float) / den[0]
    den = den / den[0]
    n = den.size - 1
    a = np.zeros((n, n))
    a[0, :] = -den[1:]
    a[1:, : n - 1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0  # B = e_1
    c = np.zeros(n)
    c[n - num.size:] = num
    ad, bd, _c, _d, _dt = signal.cont2discrete((a, b, c[None, :], np.zeros((1, 1))), dt, method="zoh")
    return ad, bd[:, 0], c


def zoh_tf(num: np.ndarray, den: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) in z^-1 of the ZOH discretization (one-sample delay included)."""
    ad, bd, c = _zoh_state_space(num, den, dt)
    dend = np.poly(ad)
    # C adj(zI - Ad) Bd by Leverrier's recursion: numerator coefficients of z^(n-1) .. z^0
    n = ad.shape[0]
    numd = np.zeros(n + 1)
    m = np.eye(n)
    for k in range(1, n + 1):
        numd[k] = c @ m @ bd
        m = ad @ m + dend[k] * np.eye(n)
    return numd, dend


def model_response(num: np.ndarray, den: np.ndarray, frequency_hz: np.ndarray, sample_rate_hz: float,
                   domain: str = "zoh") -> np.ndarray:
    """Frequency response of num/den: continuous H(j 2 pi f) or its ZOH discretization at fs,
    C (z I - Ad)^-1 Bd at z = exp(j 2 pi f / fs)."""
    f = np.asarray(frequency_hz, dtype=float)
    if domain == "continuous":
        s = 2j * math.pi * f
        return np.polyval(num, s) / np.polyval(den, s)
    if domain != "zoh":
        raise ValueError(f"unknown model domain {domain!r} (zoh or continuous)")
    numd, dend = zoh_tf(num, den, 1.0 / sample_rate_hz)
    z = np.exp(2j * math.pi * f / sample_rate_hz)
    return np.polyval(numd, z) / np.polyval(dend, z)


def step_response(num: np.ndarray, den: np.ndarray, command: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """Linear response to a command held over each cycle (ZOH), sampled like the bag's states
    (output k is the state stamped k, which the commands before k produced)."""
    numd, dend = zoh_tf(num, den, 1.0 / sample_rate_hz)
    return signal.lfilter(numd, dend, np.asarray(command, dtype=float))


def peak_linear_acceleration(num: np.ndarray, den: np.ndarray, level: float, duration_s: float,
                             dt: float = 1e-5) -> float:
    """Largest |acceleration| of the linear step response (what the limit would clip): the exact
    step response on a 10 us grid, differentiated."""
    y = step_response(num, den, np.ones(int(duration_s / dt) + 1), 1.0 / dt)
    return float(np.max(np.abs(np.diff(y)))) / dt * abs(level)


def log_cost_residuals(h_measured: np.ndarray, h_model: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Residuals whose mean square is Eq. 3.9's V: w |ln(Hf/Ht)| split into real and imaginary parts
    (|ln z|^2 = ln^2 |z| + arg^2 z), w = gamma^2 / sqrt(f)."""
    lr = np.log(h_measured / h_model)
    return np.concatenate((weight * lr.real, weight * lr.imag))


def eq39_cost(frf: FrequencyResponse, h_model: np.ndarray) -> float:
    """V of Eq. 3.9 = (1/N) sum (gamma^2 / sqrt(f) |ln(Hf / Ht)|)^2."""
    w = frf.coherence / np.sqrt(frf.frequency_hz)
    r = log_cost_residuals(frf.h, h_model, w)
    return float(np.sum(r * r) / frf.frequency_hz.size)


@dataclass
class TfFit:
    order: int
    omega_n: float
    zeta: float
    pole: float | None
    cost: float  # Eq. 3.9
    success: bool
    message: str
    nfev: int = 0
    initial: tuple[float, ...] = ()
    pole_at_bound: bool = False

    def tf(self) -> tuple[np.ndarray, np.ndarray]:
        if self.order == 2:
            return second_order_tf(self.omega_n, self.zeta)
        assert self.pole is not None  # a 3rd-order fit always has its pole
        return third_order_tf(self.omega_n, self.zeta, float(self.pole))


def fit_transfer_function(frf: FrequencyResponse, order: int, omega_n0: float, zeta0: float,
                          pole0: float | None = None, domain: str = "zoh") -> TfFit:
    """Fit Eq. 3.4 (order 2) or Eq. 3.5 (order 3) to the FRF on Eq. 3.9's cost, bounded, in log
    parameters (omega_n, zeta and p are positive and span decades)."""
    if order not in (2, 3):
        raise ValueError("order must be 2 or 3")
    mask = (frf.coherence > 0.0) & np.isfinite(frf.h) & (np.abs(frf.h) > 0.0)
    f = frf.frequency_hz[mask]
    hm = frf.h[mask]
    w = frf.coherence[mask] / np.sqrt(f)
    require_length("coherent FRF points", int(f.size), 2 * order + 2, "frequencies")
    fs = frf.sample_rate_hz
    wn_hi = math.pi * fs * 4.0
    zeta0 = float(np.clip(zeta0, 0.02, 4.0))
    omega_n0 = float(np.clip(omega_n0, 1.0, wn_hi / 2))
    x0 = [math.log(omega_n0), math.log(zeta0)]
    lo = [math.log(0.5), math.log(0.01)]
    hi = [math.log(wn_hi), math.log(5.0)]
    if order == 3:
        pole0 = float(10.0 * omega_n0 if pole0 is None else pole0)
        x0.append(math.log(pole0))
        lo.append(math.log(1.0))
        hi.append(math.log(1e3 * wn_hi))

    def model(x: np.ndarray) -> np.ndarray:
        wn, z = math.exp(x[0]), math.exp(x[1])
        num, den = second_order_tf(wn, z) if order == 2 else third_order_tf(wn, z, math.exp(x[2]))
        return model_response(num, den, f, fs, domain)

    def resid(x: np.ndarray) -> np.ndarray:
        return log_cost_residuals(hm, model(x), w)

    sol = optimize.least_squares(resid, np.array(x0), bounds=(lo, hi), method="trf", x_scale=1.0,
                                 xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    wn, z = math.exp(sol.x[0]), math.exp(sol.x[1])
    pole = math.exp(sol.x[2]) if order == 3 else None
    num, den = second_order_tf(wn, z) if pole is None else third_order_tf(wn, z, pole)
    cost = eq39_cost(frf, model_response(num, den, frf.frequency_hz, fs, domain))
    at_bound = [i for i in range(len(x0)) if min(abs(sol.x[i] - lo[i]), abs(sol.x[i] - hi[i])) < 1e-6]
    msg = str(sol.message)
    names = ["omega_n", "zeta", "p"]
    if at_bound:
        msg += "; at its bound: " + ", ".join(names[i] for i in at_bound)
    # omega_n or zeta at a bound of the search box is no fit (issue 9); p at its upper bound means
    # "no 3rd pole", which the model selection (third_pole_test) decides
    bounded = [names[i] for i in at_bound if i < 2]
    success = bool(sol.success) and not bounded
    if bounded:
        msg = f"ended at the optimizer bound of {', '.join(bounded)}: {msg}"
    return TfFit(order, wn, z, pole, cost, success, msg, int(sol.nfev),
                 tuple(math.exp(v) for v in x0), pole_at_bound=2 in at_bound)


# ---- the whole motor identification ------------------------------------------------------------
@dataclass
class MotorIdentification:
    records: list[StepRecord]
    metrics: list[StepMetrics]
    acceleration: AccelerationLimit
    linear_levels_rad_s: tuple[float, ...]
    reference_level_rad_s: float
    guess: tuple[float, float]
    frf: FrequencyResponse
    second: TfFit
    third: TfFit
    domain: str
    pole_test: PoleTest | None = None
    results: list[FitResult] = field(default_factory=list)


def _select_linear(records: Sequence[StepRecord], metrics: Sequence[StepMetrics], acc: AccelerationLimit,
                   tf: tuple[np.ndarray, np.ndarray] | None) -> list[int]:
    if acc.value_rad_s2 is None:
        # No limit identified: keep the steps whose 10-50 % slope grows in proportion to the level
        # (the signature of linear behaviour) like the smallest ones do.
        ratios = [m.slope_10_50_rad_s2 / abs(m.level_rad_s) for m in metrics]
        order = np.argsort([abs(m.level_rad_s) for m in metrics])
        ref = float(np.median([ratios[i] for i in order[:3]]))
        return [i for i in range(len(metrics)) if abs(ratios[i] - ref) <= 0.02 * ref]
    plateau = set(acc.plateau_levels_rad_s)
    out = []
    for i, (r, m) in enumerate(zip(records, metrics, strict=True)):
        if abs(m.level_rad_s) in plateau:
            continue
        if tf is None:
            # first pass: clearly linear by the measured acceleration
            if m.max_finite_difference_accel_rad_s2 < 0.5 * acc.value_rad_s2:
                out.append(i)
        else:
            peak = peak_linear_acceleration(tf[0], tf[1], m.level_rad_s, r.hold / r.sample_rate_hz)
            if peak < LINEAR_MARGIN * acc.value_rad_s2:
                out.append(i)
    return out


def _fit_selected(records: Sequence[StepRecord], metrics: Sequence[StepMetrics], sel: Sequence[int],
                  domain: str) -> tuple[int, tuple[float, float], TfFit, FrequencyResponse]:
    """FRF of the selected steps and the 2nd-order fit from the guesses of the largest of them
    (best signal-to-noise; the thesis took its guesses from the 500 rpm step)."""
    ref = max(sel, key=lambda i: abs(metrics[i].level_rad_s))
    guess = initial_guess(metrics[ref], rise_time_10_90(records[ref]))
    frf = estimate_frf([records[i] for i in sel])
    return ref, guess, fit_transfer_function(frf, 2, *guess, domain=domain), frf


def identify_motor(command: np.ndarray, velocity: np.ndarray, sample_rate_hz: float, *,
                   domain: str = "zoh", plateau_min_level_rad_s: float | None = None,
                   linear_levels_rad_s: Sequence[float] | None = None) -> MotorIdentification:
    """Chapter 3 from one time series of commands and velocities (one sample per control cycle).

    Raises :class:`DataError` when the data cannot be used (no steps, NaNs, no linear step).
    """
    require_length("motor step data", int(np.asarray(command).size), 100)
    records = extract_step_records(command, velocity, sample_rate_hz)
    metrics = [step_metrics(r) for r in records]
    acc = acceleration_limit(metrics, plateau_min_level_rad_s)
    if linear_levels_rad_s is not None:
        wanted = {float(v) for v in linear_levels_rad_s}
        sel = [i for i, m in enumerate(metrics) if any(abs(abs(m.level_rad_s) - v) <= 1e-6 * max(1.0, v)
                                                       for v in wanted)]
        passes = 1
    else:
        sel = _select_linear(records, metrics, acc, None)
        passes = 2
    if not sel:
        raise DataError("no velocity step below the acceleration limit: the smallest steps already saturate "
                        "(add smaller step levels, Sec. 3.2 used 100-750 rpm)")
    if passes == 2:
        # Second pass: with a first model fitted on the clearly linear steps, keep every step whose
        # linear response would stay below the identified acceleration limit (Sec. 3.2).
        first = _fit_selected(records, metrics, sel, domain)[2]
        sel = _select_linear(records, metrics, acc, first.tf()) or sel
    ref, guess, second, frf = _fit_selected(records, metrics, sel, domain)
    third = fit_transfer_function(frf, 3, *guess, domain=domain)
    ident = MotorIdentification(records, metrics, acc, tuple(abs(metrics[i].level_rad_s) for i in sel),
                                abs(metrics[ref].level_rad_s), guess, frf, second, third, domain,
                                third_pole_test(frf, second, third))
    ident.results = motor_results(ident)
    return ident


def motor_results(ident: MotorIdentification) -> list[FitResult]:
    """FitResults (plant parameter names) of the acceleration limit and both models."""
    acc = ident.acceleration
    out = [FitResult("motor.acceleration_limit", acc.value_rad_s2 is not None, acc.message,
                     {} if acc.value_rad_s2 is None else {"acceleration_limit_rad_s2": acc.value_rad_s2},
                     details={"levels_rad_s": acc.levels_rad_s, "slopes_rad_s2": acc.slopes_rad_s2,
                              "plateau_levels_rad_s": acc.plateau_levels_rad_s},
                     # steps that never reach the limit do not show it: not identified, not a failure
                     rejected=None if acc.value_rad_s2 is not None else "not identified: " + acc.message)]
    used = ", ".join(f"{v:.4g}" for v in ident.linear_levels_rad_s)
    for fit in (ident.second, ident.third):
        params: dict[str, Any] = {"tf_a1_per_s": 2.0 * fit.zeta * fit.omega_n, "tf_a0_per_s2": fit.omega_n**2,
                                  "natural_frequency_rad_s": fit.omega_n, "damping_ratio": fit.zeta}
        if fit.order == 3:
            params["third_order_pole_rad_s"] = fit.pole
        name = "motor.second_order" if fit.order == 2 else "motor.third_order"
        msg = (f"Eq. {'3.4' if fit.order == 2 else '3.5'} fitted on the FRF of the steps at {used} rad/s "
               f"({ident.domain} model): {fit.message}")
        rejected = None
        details: dict[str, Any] = {"initial": fit.initial, "nfev": fit.nfev}
        if fit.order == 3 and ident.pole_test is not None:
            t = ident.pole_test
            details.update(f_statistic=t.f_statistic, f_critical=t.f_critical, dof=t.dof)
            if t.keep:
                msg += f"; kept: {t.reason}"
            else:
                rejected = f"not written: {t.reason}"
                msg += "; Eq. 3.5 not supported by the data, Eq. 3.4 stands (p is not written to the parameter file)"
        out.append(FitResult(name, fit.success, msg, params, fit.cost, details=details, rejected=rejected))
    return out
