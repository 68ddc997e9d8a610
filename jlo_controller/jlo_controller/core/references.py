"""Desired spring-torque references tau_s,des(t) and their time derivatives (pure, no rclpy).

Every shape gives ``(tau_des [Nm], d tau_des / dt [Nm/s])``: the feedback-linearizing law needs
the derivative (Eq. 5.8). Shapes (``ReferenceParams.shape``):

* ``trapezoid_pulses``  the torque pulses of Fig. 1.1 / Sec. 5.2: peak 10 Nm, 0.1 s long, one every
  0.975 s (25 ms shorter than a 1 s stride, the entrainment stimulus of Sec. 1.1); rise and fall
  time are parameters (the thesis does not give them).
* ``logistic_pulses``   the same pulses with logistic edges, whose derivative is continuous (the
  recommendation of Ch. 6). The half-amplitude points coincide with the trapezoid's for equal
  duration and rise/fall times, so the two are drop-in replacements of each other.
* Both pulse shapes can be triggered by time (a fixed period, as in Sec. 5.2) or at a chosen
  percentage of the gait cycle (``pulses.trigger: gait_phase``), from the plant's gait phase.
* ``step``   the Fig. 5.6 step (1 Nm by default); ``sine`` and ``chirp`` for bandwidth measurements;
  ``csv``    replay of a ``time_s,torque_nm`` profile; ``constant``.

One scalar implementation: :func:`reference_value` (numba) evaluates every shape for one instant.
The ROS node calls it once per cycle and :meth:`Reference.sample` loops the same compiled
function over many cycles, so the offline path and the ROS path give the same numbers bit for
bit. Time is always ``t = stamp_ns * 1e-9`` with ``stamp_ns = k * control_period_ns``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from jlo_msgs_py.config import ParameterError, load, param
from numba import njit

from ..errors import TorqueReferenceError

SHAPES = ("constant", "trapezoid_pulses", "logistic_pulses", "step", "sine", "chirp", "csv")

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


# ---- parameters ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PulseParams:
    """Torque pulses (Fig. 1.1, Sec. 5.2)."""

    peak_nm: float = param(10.0, doc="pulse peak above offset_nm [Nm]; Sec. 5.2: 10 Nm (~10 % of the "
                                     "maximal ankle torque in walking)")
    duration_s: float = param(0.1, lo=0.0, lo_open=True,
                              doc="pulse length from the start of the rise to the end of the fall [s]; "
                                  "Sec. 5.2: 0.1 s")
    period_s: float = param(0.975, lo=0.0, lo_open=True,
                            doc="time between pulse starts (trigger 'time') [s]; Sec. 5.2: 0.975 s")
    rise_time_s: float = param(0.02, lo=0.0,
                               doc="rise time [s]: ramp length (trapezoid) or 10-90 % time (logistic); not "
                                   "given by the thesis (assumption)")
    fall_time_s: float = param(0.02, lo=0.0, doc="fall time [s], as rise_time_s")
    first_pulse_start_s: float = param(0.5, lo=0.0, doc="start of the first pulse (trigger 'time') [s]; with "
                                                        "trigger 'gait_phase', no pulse starts before it")
    count: int = param(0, lo=0, doc="number of pulses (trigger 'time'); 0 = unlimited")
    trigger: str = param("time", choices=("time", "gait_phase"),
                         doc="'time': one pulse every period_s; 'gait_phase': one pulse per stride, starting "
                             "when the plant's gait phase passes trigger_phase")
    trigger_phase: float = param(0.5, lo=0.0, hi=1.0, hi_open=True,
                                 doc="gait phase of the pulse start (0 = heel strike) [0, 1)")
    # issue 12 (item 2): the real exoskeleton does not see the treadmill
    phase_source: str = param("truth", choices=("truth", "estimate"),
                              doc="trigger 'gait_phase': the plant's true phase (/jlo/gait/phase) or the controller "
                                  "side's estimate from the ankle angle (/jlo/gait/phase_estimate, "
                                  "core/phase_estimator.py)")


@dataclass(frozen=True)
class StepParams:
    """A step of the desired torque (Fig. 5.6: 1 Nm)."""

    amplitude_nm: float = param(1.0, doc="step height [Nm] (Fig. 5.6: 1 Nm)")
    time_s: float = param(0.1, lo=0.0, doc="time of the step [s]")


@dataclass(frozen=True)
class SineParams:
    amplitude_nm: float = param(1.0, doc="amplitude [Nm] (around offset_nm)")
    frequency_hz: float = param(1.0, lo=0.0, doc="frequency [Hz]")
    phase_rad: float = param(0.0, doc="phase at start_time_s [rad]")
    start_time_s: float = param(0.0, lo=0.0, doc="before it the value at start_time_s is held [s]")


@dataclass(frozen=True)
class ChirpParams:
    amplitude_nm: float = param(1.0, doc="amplitude [Nm] (around offset_nm)")
    start_frequency_hz: float = param(0.1, lo=0.0, lo_open=True, doc="frequency at the start [Hz]")
    end_frequency_hz: float = param(20.0, lo=0.0, lo_open=True, doc="frequency at the end [Hz]")
    duration_s: float = param(10.0, lo=0.0, lo_open=True, doc="sweep duration [s]; offset_nm afterwards")
    start_time_s: float = param(0.0, lo=0.0, doc="start of the sweep [s]; offset_nm before it")
    sweep: str = param("logarithmic", choices=("linear", "logarithmic"), doc="frequency law of the sweep")


@dataclass(frozen=True)
class CsvParams:
    path: str = param("", doc="CSV file of 'time_s,torque_nm' rows (a header line and '#' comments allowed)")
    interpolation: str = param("linear", choices=("linear", "cubic"),
                               doc="'linear' (piecewise-constant derivative) or 'cubic' (not-a-knot spline, "
                                   "continuous derivative)")
    loop: bool = param(False, doc="repeat the profile; otherwise its last value is held")
    start_time_s: float = param(0.0, lo=0.0, doc="time at which the profile's t = 0 is played [s]")


@dataclass(frozen=True)
class ReferenceParams:
    """The torque reference (ROS parameters of the ``reference`` node)."""

    shape: str = param("trapezoid_pulses", choices=SHAPES, doc="reference shape")
    offset_nm: float = param(0.0, doc="constant torque added to the shape [Nm]")
    pulses: PulseParams = field(default_factory=PulseParams)
    step: StepParams = field(default_factory=StepParams)
    sine: SineParams = field(default_factory=SineParams)
    chirp: ChirpParams = field(default_factory=ChirpParams)
    csv: CsvParams = field(default_factory=CsvParams)

    def validate(self) -> None:
        pu = self.pulses
        if self.shape in ("trapezoid_pulses", "logistic_pulses"):
            if pu.rise_time_s + pu.fall_time_s > pu.duration_s:
                raise ParameterError(
                    f"parameter 'pulses.rise_time_s' + 'pulses.fall_time_s' = {pu.rise_time_s + pu.fall_time_s} "
                    f"must not exceed 'pulses.duration_s' = {pu.duration_s}")
            if pu.trigger == "time" and pu.duration_s > pu.period_s:
                raise ParameterError(f"parameter 'pulses.duration_s' = {pu.duration_s} must not exceed "
                                     f"'pulses.period_s' = {pu.period_s}")
        if self.shape == "logistic_pulses" and (pu.rise_time_s <= 0.0 or pu.fall_time_s <= 0.0):
            raise ParameterError(f"parameter 'pulses.rise_time_s' = {pu.rise_time_s} and 'pulses.fall_time_s' = "
                                 f"{pu.fall_time_s} must be > 0 for logistic pulses")
        if self.shape == "csv" and not self.csv.path:
            raise ParameterError("parameter 'csv.path' = '' must name a CSV file when shape is 'csv'")

    @property
    def needs_gait_phase(self) -> bool:
        """True when the reference at cycle k depends on the plant's gait phase at cycle k."""
        return self.shape in ("trapezoid_pulses", "logistic_pulses") and self.pulses.trigger == "gait_phase"

    @property
    def needs_phase_estimate(self) -> bool:
        """True when that gait phase is the estimate (``pulses.phase_source: estimate``)."""
        return self.needs_gait_phase and self.pulses.phase_source == "estimate"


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
    """``out[i] = reference_value(t_k, ...)`` for cycles k = k0 + i, t_k = (k period_ns) * 1e-9."""
    for i in range(out.shape[0]):
        t = float((k0 + i) * period_ns) * 1e-9
        a, b = reference_value(t, phases[i], stride_periods[i], p, breaks, coefs)
        out[i, 0] = a
        out[i, 1] = b


@njit(cache=True)
def sample_times(t: np.ndarray, phases: np.ndarray, stride_periods: np.ndarray, p: np.ndarray,
                 breaks: np.ndarray, coefs: np.ndarray, out: np.ndarray) -> None:
    for i in range(t.shape[0]):
        a, b = reference_value(t[i], phases[i], stride_periods[i], p, breaks, coefs)
        out[i, 0] = a
        out[i, 1] = b


# ---- CSV profiles ------------------------------------------------------------------------------
def read_profile_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, torque_nm) from a CSV of ``time_s,torque_nm`` rows; header and '#' comments allowed."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise TorqueReferenceError(f"cannot read reference profile {p}: {exc.strerror}") from None
    rows: list[tuple[float, float]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].strip().startswith("#"):
            continue
        try:
            rows.append((float(row[0]), float(row[1])))
        except (ValueError, IndexError):
            if not rows and lineno == 1:
                continue  # header line
            raise TorqueReferenceError(f"{p}:{lineno}: expected 'time_s,torque_nm', got {','.join(row)!r}") from None
    if len(rows) < 2:
        raise TorqueReferenceError(f"{p}: a reference profile needs at least 2 rows, found {len(rows)}")
    data = np.array(rows)
    if not np.all(np.isfinite(data)):
        raise TorqueReferenceError(f"{p}: the profile contains NaN or inf")
    if np.any(np.diff(data[:, 0]) <= 0.0):
        i = int(np.argmax(np.diff(data[:, 0]) <= 0.0))
        raise TorqueReferenceError(f"{p}: time must increase strictly from row to row (rows {i + 1} and {i + 2} "
                                   f"of the data: {data[i, 0]} s, {data[i + 1, 0]} s)")
    return data[:, 0].copy(), data[:, 1].copy()


def table_coefficients(times: np.ndarray, torques: np.ndarray, interpolation: str) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise polynomial (breaks, coefs[n, 4]) through the samples, as :func:`_table_value` reads it."""
    x = np.ascontiguousarray(times, dtype=float)
    y = np.ascontiguousarray(torques, dtype=float)
    coefs = np.zeros((x.size - 1, 4))
    if interpolation == "cubic" and x.size >= 4:
        from scipy.interpolate import CubicSpline

        coefs = np.ascontiguousarray(CubicSpline(x, y, bc_type="not-a-knot").c.T)
    else:
        coefs[:, 2] = np.diff(y) / np.diff(x)
        coefs[:, 3] = y[:-1]
    return x, coefs


# ---- the reference object ----------------------------------------------------------------------
_SHAPE_CODE = {"constant": SHAPE_CONSTANT, "trapezoid_pulses": SHAPE_TRAPEZOID, "logistic_pulses": SHAPE_LOGISTIC,
               "step": SHAPE_STEP, "sine": SHAPE_SINE, "chirp": SHAPE_CHIRP, "csv": SHAPE_TABLE}


def pack(params: ReferenceParams) -> np.ndarray:
    """The flat parameter vector (``R_*``) of :func:`reference_value`."""
    p = np.zeros(N_R)
    p[R_SHAPE] = _SHAPE_CODE[params.shape]
    p[R_OFFSET] = params.offset_nm
    s = params.shape
    if s in ("trapezoid_pulses", "logistic_pulses"):
        pu = params.pulses
        p[R_AMPLITUDE] = pu.peak_nm
        p[R_START] = pu.first_pulse_start_s
        p[R_PERIOD] = pu.period_s
        p[R_DURATION] = pu.duration_s
        p[R_RISE] = pu.rise_time_s
        p[R_FALL] = pu.fall_time_s
        p[R_TRIGGER] = 1.0 if pu.trigger == "gait_phase" else 0.0
        p[R_TRIGGER_PHASE] = pu.trigger_phase
        p[R_COUNT] = pu.count
    elif s == "step":
        p[R_AMPLITUDE] = params.step.amplitude_nm
        p[R_START] = params.step.time_s
    elif s == "sine":
        p[R_AMPLITUDE] = params.sine.amplitude_nm
        p[R_F0] = params.sine.frequency_hz
        p[R_PHASE] = params.sine.phase_rad
        p[R_START] = params.sine.start_time_s
    elif s == "chirp":
        c = params.chirp
        p[R_AMPLITUDE] = c.amplitude_nm
        p[R_F0] = c.start_frequency_hz
        p[R_F1] = c.end_frequency_hz
        p[R_DURATION] = c.duration_s
        p[R_START] = c.start_time_s
        p[R_SWEEP] = 0.0 if c.sweep == "linear" else 1.0
    elif s == "csv":
        p[R_START] = params.csv.start_time_s
        p[R_LOOP] = 1.0 if params.csv.loop else 0.0
    return p


class Reference:
    """A torque reference: ``at(t)`` for one instant, ``sample(n, period_ns)`` for many cycles.

    >>> ref = make_reference("step", amplitude_nm=1.0, time_s=0.1)
    >>> ref.at(0.2)
    (1.0, 0.0)
    """

    def __init__(self, params: ReferenceParams | None = None) -> None:
        self.params = params if params is not None else ReferenceParams()
        self.vector = pack(self.params)
        if self.params.shape == "csv":
            times, torques = read_profile_csv(self.params.csv.path)
            self.breaks, self.coefs = table_coefficients(times, torques, self.params.csv.interpolation)
        else:
            self.breaks = np.zeros(2)
            self.coefs = np.zeros((1, 4))

    @property
    def needs_gait_phase(self) -> bool:
        return self.params.needs_gait_phase

    @property
    def needs_phase_estimate(self) -> bool:
        return self.params.needs_phase_estimate

    def at(self, t_s: float, phase: float = math.nan, stride_period_s: float = math.nan) -> tuple[float, float]:
        """(tau_des [Nm], d tau_des/dt [Nm/s]) at ``t_s`` (gait phase/stride period for gait triggers)."""
        return reference_value(float(t_s), float(phase), float(stride_period_s), self.vector, self.breaks,
                               self.coefs)

    def at_stamp(self, stamp_ns: int, phase: float = math.nan, stride_period_s: float = math.nan
                 ) -> tuple[float, float]:
        """As :meth:`at` with ``t = stamp_ns * 1e-9``, the time convention of the whole stack."""
        return self.at(float(int(stamp_ns)) * 1e-9, phase, stride_period_s)

    def sample(self, n_cycles: int, control_period_ns: int, first_cycle: int = 0,
               phases: np.ndarray | None = None, stride_periods_s: np.ndarray | float | None = None) -> np.ndarray:
        """References of cycles ``first_cycle .. first_cycle + n_cycles - 1`` as an (n, 2) array.

        Gait-triggered pulses need the plant's gait phase of each of those cycles (``phases``)
        and the stride period (an array or one number); see :func:`plant_gait_phases`.
        """
        n = int(n_cycles)
        ph, sp = self._gait_arrays(n, phases, stride_periods_s)
        out = np.empty((n, 2))
        sample_cycles(int(first_cycle), int(control_period_ns), ph, sp, self.vector, self.breaks, self.coefs, out)
        return out

    def sample_times(self, t_s: np.ndarray, phases: np.ndarray | None = None,
                     stride_periods_s: np.ndarray | float | None = None) -> np.ndarray:
        t = np.ascontiguousarray(t_s, dtype=float).reshape(-1)
        ph, sp = self._gait_arrays(t.size, phases, stride_periods_s)
        out = np.empty((t.size, 2))
        sample_times(t, ph, sp, self.vector, self.breaks, self.coefs, out)
        return out

    def _gait_arrays(self, n: int, phases: np.ndarray | None, stride: np.ndarray | float | None
                     ) -> tuple[np.ndarray, np.ndarray]:
        if self.needs_gait_phase and phases is None:
            raise TorqueReferenceError("gait-triggered pulses need the plant's gait phase of every cycle")
        ph = np.full(n, math.nan) if phases is None else np.ascontiguousarray(phases, dtype=float).reshape(-1)
        if stride is None:
            sp = np.full(n, math.nan)
        elif np.ndim(stride) == 0:
            sp = np.full(n, float(stride))  # type: ignore[arg-type]
        else:
            sp = np.ascontiguousarray(stride, dtype=float).reshape(-1)
        if ph.size != n or sp.size != n:
            raise TorqueReferenceError(f"need {n} gait phases and stride periods, got {ph.size} and {sp.size}")
        return ph, sp


_GROUP_OF_SHAPE = {"trapezoid_pulses": "pulses", "logistic_pulses": "pulses", "step": "step", "sine": "sine",
                   "chirp": "chirp", "csv": "csv"}


def reference_params(spec: ReferenceParams | Mapping[str, Any] | str | Path | None = None, /,
                     **overrides: Any) -> ReferenceParams:
    """Build validated :class:`ReferenceParams`.

    ``spec`` is a ``ReferenceParams``, a mapping or YAML file (plain or ROS params file of the node
    ``reference``), or a shape name. ``overrides`` are top-level fields (``offset_nm``), dotted
    names (``pulses.peak_nm``) or fields of the chosen shape's group (``peak_nm`` for pulses,
    ``frequency_hz`` for a sine, ...).
    """
    from jlo_msgs_py.config import nest_dotted, read_yaml, strip_ros_params, to_dict

    if spec is None:
        base: dict[str, Any] = {}
    elif isinstance(spec, ReferenceParams):
        base = to_dict(spec)
    elif isinstance(spec, str) and (spec in SHAPES or not (spec.endswith((".yaml", ".yml")) or Path(spec).exists())):
        base = {"shape": spec}  # a shape name (an unknown one is refused below, naming 'shape')
    else:
        data = read_yaml(spec) if isinstance(spec, (str, Path)) else spec
        base = strip_ros_params(data, "reference")
        base.pop("node", None)  # the node's shell parameters (node.*), not the reference's
    top = {f.name for f in fields(ReferenceParams)}
    shape = overrides.get("shape", base.get("shape", ReferenceParams().shape))
    group = _GROUP_OF_SHAPE.get(shape)
    flat: dict[str, Any] = {}
    for key, value in overrides.items():
        if key in top or "." in key or group is None:
            flat[key] = value
        else:
            flat[f"{group}.{key}"] = value
    return load(ReferenceParams, base, nest_dotted(flat))


def make_reference(spec: ReferenceParams | Mapping[str, Any] | str | Path | None = None, /,
                   **overrides: Any) -> Reference:
    """A :class:`Reference` from a spec and overrides (see :func:`reference_params`).

    >>> make_reference("trapezoid_pulses", peak_nm=10.0, rise_time_s=0.025).params.pulses.peak_nm
    10.0
    """
    return Reference(reference_params(spec, **overrides))


def plant_gait_phases(plant: Any, n_cycles: int) -> tuple[np.ndarray, np.ndarray]:
    """Gait phase and stride period of the plant for its next ``n_cycles`` cycles (from the current one).

    The phase is the plant kernel's own output ``y[Y_PHASE]`` (it depends on time only), obtained
    by running a copy of the plant open loop, so it equals bit for bit what the plant node
    publishes on /jlo/gait/phase. The stride period is NaN when the ankle is locked.
    """
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    n = int(n_cycles)
    shadow = Plant(plant.params, getattr(plant, "profile", None))
    shadow.x[:] = plant.x
    shadow.y[:] = plant.y
    shadow.cycle = plant.cycle
    phases = np.empty(n)
    phases[0:1] = plant.y[K.Y_PHASE]
    if n > 1:
        res = run_open_loop(shadow, np.zeros(n - 1))
        phases[1:] = res.outputs[1:, K.Y_PHASE]
    locked = plant.params.gait.mode == "locked"
    stride = np.full(n, math.nan if locked else plant.params.gait.stride_period_s)
    return phases[:n], stride




def plant_estimated_phases(plant: Any, n_cycles: int, estimator: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`plant_gait_phases`, but the controller side's estimate (issue 12): the phase
    estimator core (``core/phase_estimator.py``, fresh, as the node starts with the plant) run
    over the ankle angle and velocity of /jlo/state of those cycles, from a copy of the plant run
    open loop. Equals bit for bit what the ``phase_estimator`` node publishes on
    /jlo/gait/phase_estimate for them. ``estimator``: its parameters (default: the defaults)."""
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    from .phase_estimator import PhaseEstimator

    n = int(n_cycles)
    shadow = Plant(plant.params, getattr(plant, "profile", None))
    shadow.x[:] = plant.x
    shadow.y[:] = plant.y
    shadow.cycle = plant.cycle
    meas = np.empty((n, 2))
    meas[0:1, 0] = plant.y[K.Y_THETA_E]
    meas[0:1, 1] = plant.y[K.Y_DTHETA_E]
    if n > 1:
        res = run_open_loop(shadow, np.zeros(n - 1))
        meas[1:, 0] = res.outputs[1:, K.Y_THETA_E]
        meas[1:, 1] = res.outputs[1:, K.Y_DTHETA_E]
    period_ns = plant.params.control_period_ns
    t = np.array([float((plant.cycle + i) * period_ns) * 1e-9 for i in range(n)])
    est = PhaseEstimator(estimator).run(t, meas[:n, 0], meas[:n, 1])
    return est[:, 0].copy(), est[:, 2].copy()
