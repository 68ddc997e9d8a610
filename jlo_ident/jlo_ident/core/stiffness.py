"""Identification of the Bowden cable + spring stiffness (Chapter 4).

Both sides relate the loadcell spring torque to a cable deflection (Eq. 4.6,
tau_s = r (F_s,m - F_s,e)):

* motor side (experiment 1, ankle locked, F_s,e = 0): tau_s = r F_s,m(lambda theta_m);
* load side (experiment 2, motor held, F_s,m = 0): -tau_s = r F_s,e(x_e), x_e = c r theta_e with
  c the plant's ``load.transmission_ratio`` (``jlo_model.models.load_deflection_m``: only that
  share of the attachment travel deflects the spring). c and the coefficients of Eq. 4.2 / 4.4 are
  not separately identifiable (F(c x) = k c^p x^p): the fit regresses on x_e with c taken from the
  base parameter file, and the coefficients it returns are only valid with that c.

Per side two models are fitted on the data filtered forward and backward with Eq. 4.1's low-pass
(Sec. 4.1), in 5-fold cross-validation (4 folds estimate, 1 validates):

* the 5th-order polynomial of Eqs. 4.1 / 4.2 by linear least squares (the regressors x .. x^5 for
  x > 0; x <= 0 gives no force);
* the power law of Eqs. 4.3 / 4.4 by bounded nonlinear least squares on Eq. 4.5's mean squared
  torque error (the thesis's fmincon), with the bounds and initial guesses of Sec. 4.2
  (motor side k in [1e3, 2e9] N/m^p, load side k in [1e4, 2e9] N/m^p, p in [1, 5], start at
  k = 1e4, p = 2). k is optimized as log k (it spans six decades).

Errors are NRMSEs normalized by the range of the measured torque (Sec. 4.2, 33 Nm there), for
the estimation and the validation folds. The reported parameters are those of the fold with the
lowest estimation NRMSE (Sec. 4.2 states this for the power laws; we use it for both models).

Loadcell zero: the thesis zeroes the loadcell before every experiment (Sec. 4.1). We re-zero on
the samples where the model predicts no force (theta <= 0), when there are any, and report the
offset; ``zero_offset=False`` turns this off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from jlo_model.models import moment_arm_m
from numba import njit
from scipy import optimize

from ..errors import DataError
from .results import FitResult, FoldError
from .signals import kfold_indices, nrmse, require_excitation, require_finite, require_length, zero_phase_lowpass

POLY_ORDER = 5  # Eqs. 4.1 / 4.2
# Sec. 4.2: bounds and initial guesses of the power-law optimization.
MOTOR_POWER_LAW_BOUNDS = ((1e3, 2e9), (1.0, 5.0))
LOAD_POWER_LAW_BOUNDS = ((1e4, 2e9), (1.0, 5.0))
POWER_LAW_X0 = (1e4, 2.0)
FOLDS = 5  # Sec. 4.1
MIN_SAMPLES = 200


@njit(cache=True)
def moment_arm_array(theta_e: np.ndarray, a: float, b: float, alpha: float, beta: float) -> np.ndarray:
    """Eq. 5.5 for every sample (the plant's own ``models.moment_arm_m``)."""
    out = np.empty(theta_e.size)
    for i in range(theta_e.size):
        out[i] = moment_arm_m(theta_e[i], a, b, alpha, beta)
    return out


def polynomial_force(x: np.ndarray, k: Sequence[float]) -> np.ndarray:
    """Eqs. 4.1 / 4.2: sum_n k_n x^n for x > 0, else 0 (vectorized ``models.polynomial_force_n``)."""
    x = np.asarray(x, dtype=float)
    xp = np.where(x > 0.0, x, 0.0)
    acc = np.zeros_like(xp)
    for kn in reversed(tuple(k)):
        acc = xp * (kn + acc)
    return acc


def power_law_force(x: np.ndarray, k: float, p: float) -> np.ndarray:
    """Eqs. 4.3 / 4.4: k x^p for x > 0, else 0 (vectorized ``models.power_law_force_n``)."""
    x = np.asarray(x, dtype=float)
    return np.where(x > 0.0, k * np.power(np.where(x > 0.0, x, 1.0), p), 0.0)


@dataclass
class SpringData:
    """Filtered fit data of one side: deflection x [m], moment arm r [m], torque r F [Nm]."""

    side: str
    deflection_m: np.ndarray
    moment_arm_m: np.ndarray
    torque_nm: np.ndarray
    offset_nm: float
    sample_rate_hz: float
    excluded_samples: int = 0
    deflection_limit_m: float | None = None


@dataclass
class StiffnessIdentification:
    data: SpringData
    polynomial: FitResult
    power_law: FitResult
    results: list[FitResult] = field(default_factory=list)


def _fold_errors(predict: Any, fit: Any, data: SpringData, folds: int, seed: int
                 ) -> tuple[list[FoldError], list[Any], list[str]]:
    x, r, y = data.deflection_m, data.moment_arm_m, data.torque_nm
    rng = float(np.max(y) - np.min(y))
    val_sets = kfold_indices(x.size, folds, seed)
    errors, params, messages = [], [], []
    for i, val in enumerate(val_sets):
        est = np.ones(x.size, dtype=bool)
        est[val] = False
        theta, msg = fit(x[est], r[est], y[est])
        params.append(theta)
        messages.append(msg)
        e_est = nrmse(y[est], predict(theta, x[est], r[est]), rng)
        e_val = nrmse(y[val], predict(theta, x[val], r[val]), rng)
        errors.append(FoldError(i, e_est, e_val))
    return errors, params, messages


def fit_polynomial(x: np.ndarray, r: np.ndarray, torque: np.ndarray) -> tuple[tuple[float, ...], str]:
    """Linear least squares of torque = r sum_n k_n x^n on the samples with x > 0 (Eqs. 4.1/4.2)."""
    pos = x > 0.0
    require_length("samples with positive deflection", int(pos.sum()), 2 * POLY_ORDER)
    xs = x[pos]
    scale = float(np.max(xs))
    u = xs / scale  # columns scaled to O(1) for conditioning
    a = np.column_stack([r[pos] * u ** n for n in range(1, POLY_ORDER + 1)])
    coef, _, rank, _ = np.linalg.lstsq(a, torque[pos], rcond=None)
    k = tuple(float(c / scale ** n) for c, n in zip(coef, range(1, POLY_ORDER + 1), strict=True))
    msg = "linear least squares" + ("" if rank == POLY_ORDER else f" (rank {rank} < {POLY_ORDER}: "
                                    "the deflections do not determine all coefficients)")
    return k, msg


def predict_polynomial(k: Sequence[float], x: np.ndarray, r: np.ndarray) -> np.ndarray:
    return r * polynomial_force(x, k)


def make_power_law_fit(bounds: tuple[tuple[float, float], tuple[float, float]],
                       x0: tuple[float, float] = POWER_LAW_X0) -> Any:
    (k_lo, k_hi), (p_lo, p_hi) = bounds

    def fit(x: np.ndarray, r: np.ndarray, torque: np.ndarray) -> tuple[tuple[float, float], str]:
        pos = x > 0.0
        require_length("samples with positive deflection", int(pos.sum()), 4)
        xs, rs, ys = x[pos], r[pos], torque[pos]
        lx = np.log(xs)
        # samples with x <= 0 add a constant to Eq. 4.5's cost: they do not move the optimum

        def resid(th: np.ndarray) -> np.ndarray:
            return rs * np.exp(th[0] + th[1] * lx) - ys

        def jac(th: np.ndarray) -> np.ndarray:
            f = rs * np.exp(th[0] + th[1] * lx)
            return np.column_stack((f, f * lx))

        sol = optimize.least_squares(resid, np.array([math.log(x0[0]), x0[1]]), jac=jac,
                                     bounds=([math.log(k_lo), p_lo], [math.log(k_hi), p_hi]), method="trf",
                                     xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=500)
        k, p = float(math.exp(sol.x[0])), float(sol.x[1])
        msg = str(sol.message)
        at = []
        if abs(sol.x[0] - math.log(k_lo)) < 1e-6 or abs(sol.x[0] - math.log(k_hi)) < 1e-6:
            at.append("k")
        if abs(p - p_lo) < 1e-9 or abs(p - p_hi) < 1e-9:
            at.append("p")
        if at:
            msg += "; at its bound: " + ", ".join(at)
        if not sol.success:
            msg = "did not converge: " + msg
        return (k, p), msg
    return fit


def predict_power_law(theta: tuple[float, float], x: np.ndarray, r: np.ndarray) -> np.ndarray:
    return r * power_law_force(x, theta[0], theta[1])


def fit_spring(data: SpringData, power_law_bounds: tuple[tuple[float, float], tuple[float, float]],
               folds: int = FOLDS, seed: int = 0) -> tuple[FitResult, FitResult]:
    """Both models of one side in k-fold cross-validation; parameters of the best estimation fold."""
    prefix = "spring" if data.side == "motor" else "load"
    eq_poly, eq_pow = ("4.1", "4.3") if data.side == "motor" else ("4.2", "4.4")
    out = []
    for model in ("polynomial", "power_law"):
        if model == "polynomial":
            errs, params, msgs = _fold_errors(predict_polynomial, fit_polynomial, data, folds, seed)
        else:
            errs, params, msgs = _fold_errors(predict_power_law, make_power_law_fit(power_law_bounds), data,
                                              folds, seed)
        best = int(np.argmin([e.estimation_nrmse for e in errs]))
        theta = params[best]
        if model == "polynomial":
            named: dict[str, Any] = {"polynomial_k": tuple(theta)}
            eq = eq_poly
        else:
            named = {"power_law_k": theta[0], "power_law_p": theta[1]}
            eq = eq_pow
        success = all("did not converge" not in m for m in msgs)
        mean_est = float(np.mean([e.estimation_nrmse for e in errs]))
        msg = (f"Eq. {eq}, {folds}-fold cross-validation, parameters of fold {best} (lowest estimation NRMSE): "
               f"{msgs[best]}")
        if "at its bound" in msgs[best]:
            # a power law at the edge of Sec. 4.2's search box is the box's answer, not the data's
            # (a walking bag gave k = 1.93e9 at the 2e9 bound): no fit
            success = False
            (k_lo, k_hi), (p_lo, p_hi) = power_law_bounds
            msg = (f"ended at the optimizer bound (Sec. 4.2: k in [{k_lo:g}, {k_hi:g}], p in [{p_lo:g}, {p_hi:g}]), "
                   "the data do not determine the power law: " + msg)
        warnings = tuple(sorted({m for m in msgs if "bound" in m or "rank" in m}))
        out.append(FitResult(f"{prefix}.{model}", success, msg, named, mean_est, tuple(errs), warnings,
                             details={"best_fold": best}))
    return out[0], out[1]


def _offset_on_zero_force(torque: np.ndarray, no_force: np.ndarray) -> float:
    if int(no_force.sum()) < 50:
        return 0.0
    return float(np.median(torque[no_force]))


def _common_checks(theta_m: np.ndarray, theta_e: np.ndarray, tau_s: np.ndarray, sample_rate_hz: float) -> None:
    require_finite("motor position theta_m", theta_m)
    require_finite("ankle angle theta_e", theta_e)
    require_finite("spring torque tau_s", tau_s)
    if not (theta_m.shape == theta_e.shape == tau_s.shape) or theta_m.ndim != 1:
        raise DataError(f"theta_m, theta_e and tau_s must be 1-D of equal length, got {theta_m.shape}, "
                        f"{theta_e.shape}, {tau_s.shape}")
    require_length("stiffness data", theta_m.size, MIN_SAMPLES)
    if not sample_rate_hz > 0:
        raise DataError(f"sample rate {sample_rate_hz!r} Hz is not positive")


def motor_side_data(theta_m: np.ndarray, theta_e: np.ndarray, tau_s: np.ndarray, sample_rate_hz: float,
                    screw_ratio_m_rad: float, geometry: tuple[float, float, float, float],
                    zero_offset: bool = True) -> SpringData:
    """Experiment 1 data: x = lambda theta_m, torque = tau_s (F_s,e = 0, ankle locked)."""
    theta_m, theta_e, tau_s = (np.asarray(a, dtype=float) for a in (theta_m, theta_e, tau_s))
    _common_checks(theta_m, theta_e, tau_s, sample_rate_hz)
    require_excitation("motor position theta_m", theta_m, 0.5, "rad")
    tm = zero_phase_lowpass(theta_m, sample_rate_hz)
    te = zero_phase_lowpass(theta_e, sample_rate_hz)
    ts = zero_phase_lowpass(tau_s, sample_rate_hz)
    x = screw_ratio_m_rad * tm
    offset = _offset_on_zero_force(ts, x <= 0.0) if zero_offset else 0.0
    y = ts - offset
    require_excitation("spring torque tau_s", y, 0.05, "Nm")
    if float(np.max(x)) <= 0.0:
        raise DataError("no excitation: the motor position never exceeds 0 rad, so the cable never pulls "
                        "(Eq. 4.1 / 4.3 need theta_m > 0)")
    r = moment_arm_array(np.ascontiguousarray(te), *geometry)
    data = SpringData("motor", x, r, y, offset, sample_rate_hz)
    _refuse_saturated(data)
    return data


EDGE_TRIM_S = 0.01  # filtered samples this close to an excluded run are dropped


def filter_segments(keep: np.ndarray, sample_rate_hz: float, *signals: np.ndarray, trim_s: float = EDGE_TRIM_S
                    ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Zero-phase filter each run of kept samples on its own (Eq. 4.1's low-pass).

    Filtering across excluded samples (a clamped model, a saturated sensor) would smear their kink
    into the kept neighbours; filtfilt's odd extension at a run's ends keeps value and slope there
    instead, and the ``trim_s`` nearest samples to an excluded run (where the filter's window is
    one-sided) are dropped after filtering. Runs too short to filter are dropped. Returns the mask
    of the samples that remain and the filtered signals at those samples.
    """
    trim = int(round(trim_s * sample_rate_hz))
    change = np.flatnonzero(np.diff(keep.astype(np.int8)) != 0) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [keep.size]))
    out_mask = np.zeros(keep.size, dtype=bool)
    parts: list[list[np.ndarray]] = [[] for _ in signals]
    n = keep.size
    for a, b in zip(starts, stops, strict=True):
        if not keep[a] or b - a <= 12 + 2 * trim:
            continue
        lo = a + (trim if a > 0 else 0)  # the ends of the record are not next to excluded data
        hi = b - (trim if b < n else 0)
        out_mask[lo:hi] = True
        for i, sig in enumerate(signals):
            parts[i].append(zero_phase_lowpass(sig[a:b], sample_rate_hz)[lo - a:hi - a])
    return out_mask, [np.concatenate(p) if p else np.zeros(0) for p in parts]


def _check_ratio(transmission_ratio: float) -> float:
    c = float(transmission_ratio)
    if not (math.isfinite(c) and 0.0 < c <= 1.0):
        raise DataError(f"load.transmission_ratio = {transmission_ratio!r} is not in (0, 1]")
    return c


def load_side_data(theta_m: np.ndarray, theta_e: np.ndarray, tau_s: np.ndarray, sample_rate_hz: float,
                   geometry: tuple[float, float, float, float], transmission_ratio: float,
                   deflection_limit_m: float | None = None, exclude: np.ndarray | None = None,
                   discard_s: float = 10.0, zero_offset: bool = True) -> SpringData:
    """Experiment 2 data: x = c r theta_e (c = ``transmission_ratio``, from the base parameters),
    torque = -tau_s (F_s,m = 0, motor held).

    ``discard_s`` at both ends are dropped (Sec. 4.1 drops the first and last 10 s of walking).
    Samples beyond ``deflection_limit_m`` (the plant's ``load.deflection_limit_m``: its load model is
    held constant beyond it) or flagged in ``exclude`` (the plant's load-model-range bit) are left
    out, and the runs between them are filtered separately (:func:`filter_segments`); a force that
    stays flat over the largest deflections is refused as saturated.
    """
    theta_m, theta_e, tau_s = (np.asarray(a, dtype=float) for a in (theta_m, theta_e, tau_s))
    _common_checks(theta_m, theta_e, tau_s, sample_rate_hz)
    c = _check_ratio(transmission_ratio)
    n_discard = int(round(discard_s * sample_rate_hz))
    if theta_m.size - 2 * n_discard < MIN_SAMPLES:
        raise DataError(f"load-side data too short: {theta_m.size / sample_rate_hz:.1f} s, and {discard_s} s are "
                        f"discarded at each end (Sec. 4.1); need {2 * discard_s + MIN_SAMPLES / sample_rate_hz:.1f} s")
    require_excitation("ankle angle theta_e", theta_e, 0.01, "rad")
    motor_span = float(np.max(theta_m) - np.min(theta_m))
    if motor_span > 0.05:
        raise DataError(f"the motor was not held: theta_m spans {motor_span:.3g} rad (experiment 2 needs "
                        "F_s,m constant, Sec. 4.1)")
    keep = np.zeros(theta_e.size, dtype=bool)
    keep[n_discard:theta_e.size - n_discard] = True
    inside = keep.copy()
    if exclude is not None:
        ex = np.asarray(exclude, dtype=bool)
        if ex.shape != theta_e.shape:
            raise DataError(f"exclusion mask has {ex.size} samples, data has {theta_e.size}")
        keep &= ~ex
    if deflection_limit_m is not None:
        x_raw = c * moment_arm_array(np.ascontiguousarray(theta_e), *geometry) * theta_e
        keep &= ~(x_raw > deflection_limit_m)
    excluded = int((inside & ~keep).sum())
    mask, (te, ts) = filter_segments(keep, sample_rate_hz, theta_e, tau_s)
    r = moment_arm_array(np.ascontiguousarray(te), *geometry)
    x = c * r * te
    offset = _offset_on_zero_force(ts, te <= 0.0) if zero_offset else 0.0
    y = -(ts - offset)
    if int((x > 0.0).sum()) < MIN_SAMPLES // 4:
        raise DataError("too few load-side samples with positive deflection inside the validity range "
                        f"({int((x > 0.0).sum())}; deflection limit {deflection_limit_m} m)")
    data = SpringData("load", x, r, y, offset, sample_rate_hz, excluded, deflection_limit_m)
    _refuse_saturated(data)
    require_excitation("load-side torque", data.torque_nm, 0.05, "Nm")
    return data


PLATEAU_BINS = 50  # deflection bins of the plateau detection (over 0 .. the largest deflection)
PLATEAU_BIN_MIN_SAMPLES = 20  # bins with fewer samples are not used
PLATEAU_BAND = 0.02  # a bin whose median force is within this share of the largest is on the plateau
PLATEAU_MIN_SPAN = 0.1  # ... and a plateau spans at least this share of the deflection range


def load_force_plateau(theta_e: np.ndarray, tau_s: np.ndarray, sample_rate_hz: float,
                       geometry: tuple[float, float, float, float], transmission_ratio: float
                       ) -> tuple[np.ndarray, float | None]:
    """The samples beyond the onset of a plateau of the measured load-side force, from measured
    signals only (for a bag without the plant's load-model-range bit, e.g. from hardware).

    ASSUMPTION (the thesis has no such rule): every model of Eqs. 4.2 / 4.4 with positive
    coefficients grows with the deflection, so a force that stops growing is a model held at its
    validity bound (the simulator) or a clipped loadcell, and the data beyond the deflection where
    it stops are left out. The force -tau_s / r (Eq. 4.6 with F_s,m = 0; loadcell re-zeroed on the
    samples without deflection) is low-passed as the fit's data (Eq. 4.1's filter), its median
    taken in ``PLATEAU_BINS`` deflection bins of x = c r theta_e; the plateau is the run of bins,
    up to the largest deflection, whose median is within ``PLATEAU_BAND`` (2 %) of the largest
    median. A plateau spanning less than ``PLATEAU_MIN_SPAN`` (10 %) of the deflection range is a
    spring's top, not a plateau (a power law with p >= 1 stays within 2 % of its top over its last
    2 % of deflection), and nothing is left out. Returns (mask of the left-out samples, onset
    deflection [m] or None).
    """
    theta_e = np.ascontiguousarray(theta_e, dtype=float)
    tau_s = np.asarray(tau_s, dtype=float)
    none = np.zeros(theta_e.size, dtype=bool)
    c = _check_ratio(transmission_ratio)
    r = moment_arm_array(theta_e, *geometry)
    x = c * r * theta_e
    pos = x > 0.0
    if int(pos.sum()) < PLATEAU_BINS * PLATEAU_BIN_MIN_SAMPLES // 4 or theta_e.size <= 12:
        return none, None
    offset = _offset_on_zero_force(tau_s, ~pos)
    force = zero_phase_lowpass(-(tau_s - offset), sample_rate_hz) / r
    xmax = float(np.max(x))
    edges = np.linspace(0.0, xmax, PLATEAU_BINS + 1)
    idx = np.clip(np.searchsorted(edges, x[pos], side="right") - 1, 0, PLATEAU_BINS - 1)
    fp = force[pos]
    med = np.full(PLATEAU_BINS, np.nan)
    for b in range(PLATEAU_BINS):
        sel = idx == b
        if int(sel.sum()) >= PLATEAU_BIN_MIN_SAMPLES:
            med[b] = float(np.median(fp[sel]))
    used = np.flatnonzero(np.isfinite(med))
    if used.size < 3:
        return none, None
    top = float(np.max(med[used]))
    if not top > 0.0:
        return none, None
    onset = int(used[-1])
    for b in used[::-1]:  # from the largest deflection down, while on the plateau
        if med[b] < (1.0 - PLATEAU_BAND) * top:
            break
        onset = int(b)
    x_onset = float(edges[onset])
    if xmax - x_onset < PLATEAU_MIN_SPAN * xmax:
        return none, None
    return x >= x_onset, x_onset


def _refuse_saturated(data: SpringData) -> None:
    """A force that does not grow over the top 10 % of the deflection range is a clipped model or
    sensor: refuse it rather than fit a power law to a plateau."""
    x = data.deflection_m
    pos = x > 0.0
    if int(pos.sum()) < 50:
        return
    xs = x[pos]
    f = data.torque_nm[pos] / data.moment_arm_m[pos]
    xmax = float(np.max(xs))
    top = xs >= 0.9 * xmax
    mid = (xs >= 0.6 * xmax) & (xs < 0.8 * xmax)
    if int(top.sum()) < 10 or int(mid.sum()) < 10:
        return
    f_top, f_mid = float(np.median(f[top])), float(np.median(f[mid]))
    # any model of Eqs. 4.1-4.4 with positive coefficients grows by >= 0.95/0.7 between the two bands
    if f_top < 1.05 * f_mid:
        hint = ("give the validity bound of the data (--load-deflection-limit, the plant's "
                "load.deflection_limit_m)" if data.side == "load" else "is the loadcell saturated?")
        raise DataError(f"saturated: the {data.side}-side force stays near {f_top:.4g} N for deflections from "
                        f"{0.6 * xmax:.4g} to {xmax:.4g} m; {hint}")


def identify_motor_side(theta_m: np.ndarray, theta_e: np.ndarray, tau_s: np.ndarray, sample_rate_hz: float,
                        screw_ratio_m_rad: float, geometry: tuple[float, float, float, float], *,
                        folds: int = FOLDS, seed: int = 0, zero_offset: bool = True) -> StiffnessIdentification:
    data = motor_side_data(theta_m, theta_e, tau_s, sample_rate_hz, screw_ratio_m_rad, geometry, zero_offset)
    poly, power = fit_spring(data, MOTOR_POWER_LAW_BOUNDS, folds, seed)
    return StiffnessIdentification(data, poly, power, [poly, power])


def identify_load_side(theta_m: np.ndarray, theta_e: np.ndarray, tau_s: np.ndarray, sample_rate_hz: float,
                       geometry: tuple[float, float, float, float], *, transmission_ratio: float,
                       deflection_limit_m: float | None = None, exclude: np.ndarray | None = None,
                       discard_s: float = 10.0, folds: int = FOLDS, seed: int = 0, zero_offset: bool = True
                       ) -> StiffnessIdentification:
    """Both load-side models on x = ``transmission_ratio`` * r * theta_e (the ratio is not identified:
    see the module docstring)."""
    data = load_side_data(theta_m, theta_e, tau_s, sample_rate_hz, geometry, transmission_ratio,
                          deflection_limit_m, exclude, discard_s, zero_offset)
    poly, power = fit_spring(data, LOAD_POWER_LAW_BOUNDS, folds, seed)
    c = float(transmission_ratio)
    for res in (poly, power):
        res.message += (f"; regressed on x = {c:.4g} r theta_e (load.transmission_ratio of the base parameters, "
                        "not identified)")
        res.details["transmission_ratio"] = c
        if deflection_limit_m is not None:
            res.message += f"; fitted on deflections x <= {deflection_limit_m:.4g} m (validity bound)"
        if data.excluded_samples:
            res.message += f"; {data.excluded_samples} samples outside the validity range left out"
    return StiffnessIdentification(data, poly, power, [poly, power])
