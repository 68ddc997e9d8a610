"""Gait-phase estimation from the ankle alone (pure, no rclpy).

The real exoskeleton does not see the treadmill: it measures the ankle angle theta_e and its
velocity (``/jlo/state`` position[1], velocity[1]) and nothing that marks the heel strike. This
core estimates the gait phase (0 = heel strike, as on ``/jlo/gait/phase``) once per control cycle
from those two numbers, with the event-plus-timing scheme of the gait-phase estimators of
exoskeleton controllers (a once-per-stride kinematic event, then the time since it divided by the
recent stride period; e.g. Ding et al. 2018, Sci. Robot. 3 eaar5438; reviewed in Yan et al. 2015,
Robot. Auton. Syst. 64:120-136; the cited literature is in docs/controllers.md):

1. **Event.** The push-off plantarflexion peak: the minimum of theta_e at the end of stance, where
   the ankle velocity crosses zero from negative to positive while theta_e is below a level. It is
   the largest, sharpest feature of the sagittal ankle angle (Winter's Table A.4: -19.4 deg at
   62.1 % of the cycle, against -7.5 deg for the only other minimum, at 6.7 %). The crossing time
   is interpolated linearly between the two cycles around it (error O(dt^2)). The level is
   ``min + level_fraction (max - min)`` of the previous stride (``initial_level_rad`` until one
   stride is seen); a refractory time of ``refractory_fraction`` stride periods rejects a second
   crossing of the same minimum (sensor quantization).
2. **Stride period.** The mean of the last ``average_strides`` event-to-event intervals inside
   [``min_stride_period_s``, ``max_stride_period_s``] (``initial_stride_period_s`` before the
   first); an interval outside, or one of about m >= 2 stride periods (m - 1 missed events: the
   stride index then advances by m), is not used.
3. **Phase.** ``event_phase + (t - t_event) / T + c``, held just below the next event's phase when
   the next event is late (no pulse is triggered twice). ``c`` is 0 with ``correction: none``
   (the default, chosen by measurement: on gaits other than the template the correction below errs
   by 25-28 % of the cycle where timing alone errs by at most 3.1 %, bench/bench_phase_estimators.py).
   With ``correction: template``, ``c`` (reset to 0 at each event) is the template correction: each
   sample moves it by a
   Gauss-Newton step towards the phase where the gait template has the measured angle,
   ``gain * s (theta - theta_T(phi)) / (s^2 + reg^2)`` with the template slope s = d theta_T / d phi,
   at most ``correction_max_step``; where the ankle hardly moves (s small) it fades out. A pulse
   that advances the wearer's gait inside a stride (an entraining wearer) is thus followed, where
   timing alone interpolates linearly between push-offs. The template is the wearer's unperturbed
   ankle angle over the cycle (on a person: the stride average of a calibration walk; here
   Winter's profile, which the simulated wearer plays: ASSUMPTION). ``event_phase`` is the gait
   phase of the push-off peak (ASSUMPTION: 0.621 from Winter's profile, the wearer model's own
   profile; on a person it is calibrated once, e.g. against a foot switch). No event for
   ``max_stride_period_s``: the gait is lost (standing, locked ankle) and the output is NaN until
   the next event.

Output per cycle, the layout of ``/jlo/gait/phase``: (phase [0, 1) or NaN, stride index (estimated
heel strikes since the first event, counting the stride of the first event as 0) or NaN, stride
period [s] or NaN). One compiled step function, :func:`estimator_step`, serves the ROS node
(once per received state) and the offline path (:func:`estimate_phases` loops it), so both give
the same numbers bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from jlo_model.gait import eval_profile_all, winter_profile
from jlo_msgs_py.config import ParameterError, load, param
from numba import njit

from . import adaptive_oscillator as AO

# ---- flat parameter vector ---------------------------------------------------------------------
E_EVENT_PHASE = 0
E_LEVEL_FRACTION = 1
E_INITIAL_LEVEL = 2
E_INITIAL_PERIOD = 3
E_MIN_PERIOD = 4
E_MAX_PERIOD = 5
E_AVERAGE = 6
E_REFRACTORY = 7
E_CORRECTION = 8  # 0 none, 1 template
E_GAIN = 9
E_MAX_STEP = 10
E_SLOPE_REG = 11
# Method (0 push_off, 1 adaptive_oscillator) and the oscillator's block
E_METHOD = 12
E_AO = 13  # adaptive_oscillator.N_A entries (A_*)
N_E = E_AO + AO.N_A

MAX_AVERAGE = 16  # longest history of stride intervals

# ---- state vector ------------------------------------------------------------------------------
S_PREV_T = 0  # time of the previous sample [s]
S_PREV_V = 1  # ankle velocity of the previous sample [rad/s]
S_HAVE_PREV = 2
S_EVENT_T = 3  # time of the latest event [s]
S_EVENTS = 4  # events so far (0 = none since the start or since the gait was lost)
S_PERIOD = 5  # current stride-period estimate [s]
S_LEVEL = 6  # theta_e below which a velocity zero crossing counts [rad]
S_MIN = 7  # theta_e extremes since the latest event [rad]
S_MAX = 8
S_HIST_N = 9  # intervals in the history
S_HIST_I = 10  # next slot of the ring buffer
S_STRIDE_BASE = 11  # stride index of the latest event's stride
S_CORR = 12  # template correction accumulated since the latest event [cycles]
S_HIST = 13  # MAX_AVERAGE interval slots
S_AO = S_HIST + MAX_AVERAGE  # the adaptive oscillator's state (adaptive_oscillator.B_*)
N_S = S_AO + AO.N_B

HOLD = 1.0 - 1e-9  # the phase advance is held here when the next event is late


@dataclass(frozen=True)
class PhaseEstimatorParams:
    """Gait-phase estimator (``ros2 run jlo_controller phase_estimator``; the offline reference's
    ``pulses.phase_source: estimate``). Defaults from Winter's normative ankle angle (assumptions)."""

    event_phase: float = param(0.621, lo=0.0, hi=1.0, hi_open=True,
                               doc="gait phase of the push-off plantarflexion peak (the minimum of theta_e); "
                                   "ASSUMPTION: 0.621 = the minimum of Winter's Table A.4 profile")
    level_fraction: float = param(0.3, lo=0.0, lo_open=True, hi=1.0, hi_open=True,
                                  doc="a minimum counts below min + level_fraction (max - min) of the previous "
                                      "stride; Winter: -11.3 deg, between the 6.7 % minimum (-7.5) and push-off "
                                      "(-19.4)")
    initial_level_rad: float = param(-0.2, doc="level before one stride is seen [rad] (-11.5 deg)")
    initial_stride_period_s: float = param(1.0, lo=0.2, hi=5.0, doc="stride period before two events [s]")
    min_stride_period_s: float = param(0.4, lo=0.1, hi=5.0, doc="shorter event intervals are not strides [s]")
    max_stride_period_s: float = param(2.5, lo=0.2, hi=10.0,
                                       doc="longer intervals are not strides; no event for this long = gait "
                                           "lost, output NaN [s]")
    average_strides: int = param(3, lo=1, hi=MAX_AVERAGE, doc="stride period = mean of this many last intervals")
    refractory_fraction: float = param(0.5, lo=0.0, hi=0.95,
                                       doc="no second event within this fraction of a stride period")
    correction: str = param("none", choices=("none", "template"),
                            doc="'none' (the default): timing only; 'template': between push-offs, pull the phase "
                                "towards where the gait template (the wearer's unperturbed ankle angle over the "
                                "cycle; here Winter's profile, an ASSUMPTION) has the measured angle: better on the "
                                "template's own gait, 27-28 % of the cycle off on others "
                                "(bench/bench_phase_estimators.py)")
    correction_gain: float = param(0.05, lo=0.0, hi=1.0, doc="fraction of the template's phase error corrected "
                                                               "per sample")
    correction_max_step: float = param(0.002, lo=0.0, hi=0.1, doc="largest correction per sample [cycles]")
    correction_slope_reg: float = param(0.25, lo=0.0, lo_open=True,
                                        doc="regularization of the template slope [rad/cycle]: where the ankle "
                                            "angle hardly changes with the phase, the correction fades out")
    # An adaptive-oscillator estimator as an alternative (core/adaptive_oscillator.py)
    method: str = param("push_off", choices=("push_off", "adaptive_oscillator"),
                        doc="'push_off': the push-off event plus timing and template correction (above); "
                            "'adaptive_oscillator': a pool of adaptive frequency oscillators on theta_e (Righetti "
                            "et al. 2006; Ronsse et al. 2011), phase from the fundamental's phase against the "
                            "template's (Winter; ASSUMPTION)")
    ao_harmonics: int = param(6, lo=1, hi=AO.MAX_HARMONICS, doc="adaptive_oscillator: oscillators in the pool "
                                                                  "(harmonics of the waveform); ASSUMPTION")
    ao_phase_gain: float = param(20.0, lo=0.0, hi=1000.0, doc="adaptive_oscillator: nu_phi [1/s]; ASSUMPTION")
    ao_frequency_gain: float = param(20.0, lo=0.0, hi=1000.0, doc="adaptive_oscillator: nu_omega [1/s^2]; "
                                                                   "ASSUMPTION")
    ao_amplitude_gain: float = param(1.0, lo=0.0, hi=100.0, doc="adaptive_oscillator: eta [1/s]; ASSUMPTION")
    ao_warmup_strides: float = param(5.0, lo=0.0, hi=100.0,
                                     doc="adaptive_oscillator: no output (NaN) for this many initial stride periods "
                                         "while the oscillators converge")

    def validate(self) -> None:
        if not self.min_stride_period_s < self.max_stride_period_s:
            raise ParameterError(f"parameter 'min_stride_period_s' = {self.min_stride_period_s} must be below "
                                 f"'max_stride_period_s' = {self.max_stride_period_s}")
        if not self.min_stride_period_s <= self.initial_stride_period_s <= self.max_stride_period_s:
            raise ParameterError(f"parameter 'initial_stride_period_s' = {self.initial_stride_period_s} must lie in "
                                 f"[min_stride_period_s, max_stride_period_s] = [{self.min_stride_period_s}, "
                                 f"{self.max_stride_period_s}]")


def pack(params: PhaseEstimatorParams) -> np.ndarray:
    p = np.zeros(N_E)
    p[E_EVENT_PHASE] = params.event_phase
    p[E_LEVEL_FRACTION] = params.level_fraction
    p[E_INITIAL_LEVEL] = params.initial_level_rad
    p[E_INITIAL_PERIOD] = params.initial_stride_period_s
    p[E_MIN_PERIOD] = params.min_stride_period_s
    p[E_MAX_PERIOD] = params.max_stride_period_s
    p[E_AVERAGE] = params.average_strides
    p[E_REFRACTORY] = params.refractory_fraction
    p[E_CORRECTION] = 1.0 if params.correction == "template" else 0.0
    p[E_GAIN] = params.correction_gain
    p[E_MAX_STEP] = params.correction_max_step
    p[E_SLOPE_REG] = params.correction_slope_reg
    p[E_METHOD] = 1.0 if params.method == "adaptive_oscillator" else 0.0
    p[E_AO + AO.A_HARMONICS] = params.ao_harmonics
    p[E_AO + AO.A_NU_PHI] = params.ao_phase_gain
    p[E_AO + AO.A_NU_OMEGA] = params.ao_frequency_gain
    p[E_AO + AO.A_ETA] = params.ao_amplitude_gain
    p[E_AO + AO.A_OFFSET] = _template_offset()
    p[E_AO + AO.A_WARMUP] = params.ao_warmup_strides * params.initial_stride_period_s
    p[E_AO + AO.A_INITIAL_PERIOD] = params.initial_stride_period_s
    return p


_OFFSET: list[float] = []


def _template_offset() -> float:
    """Phase of the fundamental of Winter's profile (the template), computed once per process."""
    if not _OFFSET:
        g = winter_profile()
        _OFFSET.append(AO.template_offset(g.breaks, g.coefficients))
    return _OFFSET[0]


@njit(cache=True)
def estimator_reset(p: np.ndarray, s: np.ndarray) -> None:
    s[:] = 0.0
    s[S_EVENT_T] = math.nan
    s[S_PERIOD] = p[E_INITIAL_PERIOD]
    s[S_LEVEL] = p[E_INITIAL_LEVEL]
    s[S_MIN] = math.inf
    s[S_MAX] = -math.inf
    AO.ao_reset(p, E_AO, s, S_AO)


@njit(cache=True)
def estimator_step(t: float, theta: float, dtheta: float, p: np.ndarray, s: np.ndarray, breaks: np.ndarray,
                   coefs: np.ndarray, out: np.ndarray) -> None:
    """One control cycle: measurement at time ``t`` [s] in, ``out[:] = (phase, stride, period)``.

    ``breaks``/``coefs``: the gait template (``jlo_model.gait`` layout) of ``correction: template``.
    ``method: adaptive_oscillator`` hands the sample to :func:`adaptive_oscillator.ao_step` instead."""
    if p[E_METHOD] > 0.5:
        AO.ao_step(t, theta, p, E_AO, s, S_AO, out)
        return
    if s[S_HAVE_PREV] > 0.5 and math.isfinite(theta) and math.isfinite(dtheta):
        v0 = s[S_PREV_V]
        if v0 < 0.0 <= dtheta and theta < s[S_LEVEL]:
            t0 = s[S_PREV_T]
            tc = t0 + (t - t0) * (-v0) / (dtheta - v0)  # the velocity's zero crossing
            events = int(s[S_EVENTS])
            if events == 0 or tc - s[S_EVENT_T] >= p[E_REFRACTORY] * s[S_PERIOD]:
                if events >= 1:
                    interval = tc - s[S_EVENT_T]
                    # strides since the previous event: more than one when events were missed
                    # (judged once a stride period has been measured)
                    strides = 1
                    if s[S_HIST_N] > 0.5:
                        strides = max(1, int(math.floor(interval / s[S_PERIOD] + 0.5)))
                    if strides == 1 and p[E_MIN_PERIOD] <= interval <= p[E_MAX_PERIOD]:
                        i = int(s[S_HIST_I])
                        s[S_HIST + i] = interval
                        n_avg = int(p[E_AVERAGE])
                        s[S_HIST_I] = (i + 1) % n_avg
                        n = min(int(s[S_HIST_N]) + 1, n_avg)
                        s[S_HIST_N] = n
                        total = 0.0
                        for j in range(n):
                            total += s[S_HIST + j]
                        s[S_PERIOD] = total / n
                    lo = min(s[S_MIN], theta)
                    hi = s[S_MAX]
                    if hi > lo:
                        s[S_LEVEL] = lo + p[E_LEVEL_FRACTION] * (hi - lo)
                    # the stride this event falls in
                    s[S_STRIDE_BASE] += strides
                s[S_EVENT_T] = tc
                s[S_EVENTS] = events + 1
                s[S_CORR] = 0.0
                s[S_MIN] = math.inf
                s[S_MAX] = -math.inf
    if math.isfinite(theta):
        if theta < s[S_MIN]:
            s[S_MIN] = theta
        if theta > s[S_MAX]:
            s[S_MAX] = theta
    if math.isfinite(dtheta):
        s[S_PREV_T] = t
        s[S_PREV_V] = dtheta
        s[S_HAVE_PREV] = 1.0
    if s[S_EVENTS] > 0.5 and t - s[S_EVENT_T] > p[E_MAX_PERIOD]:
        # no push-off for longer than any stride: the gait is lost; start over at the next event
        level = s[S_LEVEL]
        estimator_reset(p, s)
        s[S_LEVEL] = level
        s[S_PREV_T] = t
        s[S_PREV_V] = dtheta
        s[S_HAVE_PREV] = 1.0 if math.isfinite(dtheta) else 0.0
    if s[S_EVENTS] < 0.5:
        out[0] = math.nan
        out[1] = math.nan
        out[2] = math.nan
        return
    period = s[S_PERIOD]
    advance = (t - s[S_EVENT_T]) / period
    if p[E_CORRECTION] > 0.5 and math.isfinite(theta):
        # Gauss-Newton step towards the template phase with the measured angle (slope-regularized)
        ph = p[E_EVENT_PHASE] + advance + s[S_CORR]
        ph -= math.floor(ph)
        a, slope, _ = eval_profile_all(breaks, coefs, ph)
        reg = p[E_SLOPE_REG]
        step = p[E_GAIN] * slope * (theta - a) / (slope * slope + reg * reg)
        lim = p[E_MAX_STEP]
        if step > lim:
            step = lim
        elif step < -lim:
            step = -lim
        s[S_CORR] += step
    advance += s[S_CORR]
    if advance > HOLD:
        advance = HOLD
    elif advance < 0.0:
        advance = 0.0
    u = p[E_EVENT_PHASE] + advance
    wraps = math.floor(u)
    out[0] = u - wraps
    out[1] = s[S_STRIDE_BASE] + wraps
    out[2] = period


@njit(cache=True)
def estimate_series(t: np.ndarray, theta: np.ndarray, dtheta: np.ndarray, p: np.ndarray, s: np.ndarray,
                    breaks: np.ndarray, coefs: np.ndarray, out: np.ndarray) -> None:
    """``estimator_step`` over samples ``i`` (state ``s`` carried in and out); ``out[i] = (phase, stride, period)``."""
    row = np.empty(3)
    for i in range(t.shape[0]):
        estimator_step(t[i], theta[i], dtheta[i], p, s, breaks, coefs, row)
        out[i, 0] = row[0]
        out[i, 1] = row[1]
        out[i, 2] = row[2]


def estimator_params(spec: PhaseEstimatorParams | dict[str, Any] | None = None, /, **overrides: Any
                     ) -> PhaseEstimatorParams:
    """Validated :class:`PhaseEstimatorParams` from a dataclass, a mapping and/or keyword overrides."""
    from jlo_msgs_py.config import to_dict

    base = to_dict(spec) if isinstance(spec, PhaseEstimatorParams) else dict(spec or {})
    return load(PhaseEstimatorParams, base, overrides)


class PhaseEstimator:
    """The estimator with its state: ``update(t, theta_e, dtheta_e) -> (phase, stride, period)``.

    >>> est = PhaseEstimator()
    >>> est.update(0.0, 0.0, 0.0)[0]  # no push-off seen yet
    nan
    """

    def __init__(self, params: PhaseEstimatorParams | None = None) -> None:
        self.params = params if params is not None else PhaseEstimatorParams()
        self.vector = pack(self.params)
        template = winter_profile()
        self.breaks = np.ascontiguousarray(template.breaks, dtype=np.float64)
        self.coefs = np.ascontiguousarray(template.coefficients, dtype=np.float64)
        self.state = np.zeros(N_S)
        self._row = np.empty(3)
        self.reset()

    def reset(self) -> None:
        estimator_reset(self.vector, self.state)

    def update(self, t_s: float, theta_e_rad: float, dtheta_e_rad_s: float) -> tuple[float, float, float]:
        estimator_step(float(t_s), float(theta_e_rad), float(dtheta_e_rad_s), self.vector, self.state, self.breaks,
                       self.coefs, self._row)
        return float(self._row[0]), float(self._row[1]), float(self._row[2])

    def run(self, t_s: np.ndarray, theta_e_rad: np.ndarray, dtheta_e_rad_s: np.ndarray) -> np.ndarray:
        """(n, 3) rows of (phase, stride, period) for the samples, continuing from the current state."""
        t = np.ascontiguousarray(t_s, dtype=np.float64).reshape(-1)
        th = np.ascontiguousarray(theta_e_rad, dtype=np.float64).reshape(-1)
        dth = np.ascontiguousarray(dtheta_e_rad_s, dtype=np.float64).reshape(-1)
        if not t.size == th.size == dth.size:
            raise ValueError(f"need as many times, angles and velocities, got {t.size}, {th.size}, {dth.size}")
        out = np.empty((t.size, 3))
        estimate_series(t, th, dth, self.vector, self.state, self.breaks, self.coefs, out)
        return out


def estimate_phases(t_s: np.ndarray, theta_e_rad: np.ndarray, dtheta_e_rad_s: np.ndarray,
                    params: PhaseEstimatorParams | None = None) -> np.ndarray:
    """A fresh estimator over a whole recording: (n, 3) rows of (phase, stride, period)."""
    return PhaseEstimator(params).run(t_s, theta_e_rad, dtheta_e_rad_s)


def phase_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Signed phase error wrapped into [-0.5, 0.5) cycles (NaN where the estimate is NaN)."""
    d = np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)
    return d - np.floor(d + 0.5)
