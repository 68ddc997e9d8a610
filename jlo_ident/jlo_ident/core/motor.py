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
   noise alone gave a pole at 25 krad/s at 4 kHz, above the Nyquist frequency).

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
comparison biases zeta by the sampling's half-cycle delay. A transport delay beyond that (a PLC
behind ADS applies a command a cycle or more later) is taken out of each step record before the
fits (:func:`.motor_steps.realign`; none in the plant's data).

The module is split by idea: step records and the acceleration limit (:mod:`.motor_steps`), the
FRF (:mod:`.motor_frf`), the transfer-function models (:mod:`.motor_models`); the fit of Eq. 3.9
and the whole identification are here, and every name stays importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize

from ..errors import DataError
from .motor_frf import FrequencyResponse, estimate_frf
from .motor_models import (
    _zoh_state_space,
    model_response,
    peak_linear_acceleration,
    second_order_tf,
    step_response,
    third_order_tf,
    zoh_tf,
)
from .motor_steps import (
    MIN_PLATEAU_STEPS,
    PLATEAU_TOLERANCE,
    SEGMENTS_PER_RECORD,
    AccelerationLimit,
    StepMetrics,
    StepRecord,
    _crossing_time,
    acceleration_limit,
    damping_from_overshoot,
    extract_step_records,
    initial_guess,
    rise_time_10_90,
    step_metrics,
)
from .pole_test import DEGENERATE_POLE_RATIO, PoleTest, third_pole_test
from .results import FitResult
from .signals import require_length

__all__ = [
    "SEGMENTS_PER_RECORD", "PLATEAU_TOLERANCE", "MIN_PLATEAU_STEPS", "LINEAR_MARGIN", "DEGENERATE_POLE_RATIO",
    "StepRecord", "StepMetrics", "AccelerationLimit", "extract_step_records", "step_metrics",
    "damping_from_overshoot", "initial_guess", "rise_time_10_90", "acceleration_limit", "_crossing_time",
    "FrequencyResponse", "estimate_frf",
    "second_order_tf", "third_order_tf", "_zoh_state_space", "zoh_tf", "model_response", "step_response",
    "peak_linear_acceleration",
    "log_cost_residuals", "eq39_cost", "TfFit", "fit_transfer_function", "MotorIdentification", "identify_motor",
    "motor_results", "PoleTest", "third_pole_test",
]

LINEAR_MARGIN = 0.98  # a step is linear if its model peak acceleration stays below 98 % of the limit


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
    # omega_n or zeta at a bound of the search box is no fit; p at its upper bound means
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
    dead = sorted({r.dead_time for r in ident.records})
    delay = (f", a transport delay of {'/'.join(str(d) for d in dead)} sample(s) taken out of the steps"
             if any(dead) else "")
    for fit in (ident.second, ident.third):
        params: dict[str, Any] = {"tf_a1_per_s": 2.0 * fit.zeta * fit.omega_n, "tf_a0_per_s2": fit.omega_n**2,
                                  "natural_frequency_rad_s": fit.omega_n, "damping_ratio": fit.zeta}
        if fit.order == 3:
            params["third_order_pole_rad_s"] = fit.pole
        name = "motor.second_order" if fit.order == 2 else "motor.third_order"
        msg = (f"Eq. {'3.4' if fit.order == 2 else '3.5'} fitted on the FRF of the steps at {used} rad/s "
               f"({ident.domain} model{delay}): {fit.message}")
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
