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

The module is split by idea: the parameters (:mod:`.reference_params`), the compiled shapes
(:mod:`.reference_shapes`), CSV profiles (:mod:`.reference_table`) and the plant's gait phases for
offline sampling (:mod:`.reference_gait`); every name stays importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import TorqueReferenceError
from .reference_gait import plant_estimated_phases, plant_gait_phases
from .reference_params import (
    SHAPES,
    ChirpParams,
    CsvParams,
    PulseParams,
    ReferenceParams,
    SineParams,
    StepParams,
    reference_params,
)
from .reference_shapes import (
    LOGISTIC_RISE_FACTOR,
    N_R,
    R_AMPLITUDE,
    R_COUNT,
    R_DURATION,
    R_F0,
    R_F1,
    R_FALL,
    R_LOOP,
    R_OFFSET,
    R_PERIOD,
    R_PHASE,
    R_RISE,
    R_SHAPE,
    R_START,
    R_SWEEP,
    R_TRIGGER,
    R_TRIGGER_PHASE,
    SHAPE_CHIRP,
    SHAPE_CONSTANT,
    SHAPE_LOGISTIC,
    SHAPE_SINE,
    SHAPE_STEP,
    SHAPE_TABLE,
    SHAPE_TRAPEZOID,
    pulse_value,
    reference_value,
    sample_cycles,
    sample_times,
)
from .reference_table import read_profile_csv, table_coefficients

__all__ = [
    "SHAPES", "ChirpParams", "CsvParams", "PulseParams", "ReferenceParams", "SineParams", "StepParams",
    "reference_params", "make_reference", "pack", "Reference", "plant_gait_phases", "plant_estimated_phases",
    "LOGISTIC_RISE_FACTOR", "N_R", "R_AMPLITUDE", "R_COUNT", "R_DURATION", "R_F0", "R_F1", "R_FALL", "R_LOOP",
    "R_OFFSET", "R_PERIOD", "R_PHASE", "R_RISE", "R_SHAPE", "R_START", "R_SWEEP", "R_TRIGGER", "R_TRIGGER_PHASE",
    "SHAPE_CHIRP", "SHAPE_CONSTANT", "SHAPE_LOGISTIC", "SHAPE_SINE", "SHAPE_STEP", "SHAPE_TABLE", "SHAPE_TRAPEZOID",
    "pulse_value", "reference_value", "sample_cycles", "sample_times", "read_profile_csv", "table_coefficients",
]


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


def make_reference(spec: ReferenceParams | Mapping[str, Any] | str | Path | None = None, /,
                   **overrides: Any) -> Reference:
    """A :class:`Reference` from a spec and overrides (see :func:`reference_params`).

    >>> make_reference("trapezoid_pulses", peak_nm=10.0, rise_time_s=0.025).params.pulses.peak_nm
    10.0
    """
    return Reference(reference_params(spec, **overrides))
