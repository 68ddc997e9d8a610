"""Identification of the static LuGre (Stribeck) friction map of the Bowden cable (appendix B).

At constant velocity the acceleration terms of Eq. 2.4 vanish and, with the cable mass neglected,
Eq. B.6 gives the friction force from the motor torque and the spring force:

    F_f = tau_m / lambda - F_s,   F_s = tau_s / r   (Eq. 4.6 with F_s = F_s,m - F_s,e)

which is fitted to the steady-state map of Eq. B.3,
F = (alpha0 + alpha1 exp(-(v / v0)^2)) sgn(v) + alpha2 v, on Eq. B.8's mean squared error of
Eq. B.7, bounded as in Sec. B.1 (all parameters >= 0 and <= 100, v0 <= 1 m/s; v0 > 0 needs a
strictly positive lower bound, we use 1e-6 m/s). The signals are filtered forward and backward
with Eq. 4.1's low-pass, the data split into 5 folds, and the parameters are those of the fold
with the lowest estimation NRMSE. The viscous term B_c of the motor is lumped into alpha2
(Eq. B.5).

The velocity is the cable velocity v = lambda dtheta_m [m/s], the unit of Table B.1 and of the
plant's ``models.friction_force_n``. For a fixed v0 the map is linear in (alpha0, alpha1, alpha2): we solve that bounded
linear problem exactly and search v0 in one dimension (variable projection, :func:`fit_friction`),
which needs no initial guess and costs a few passes over the data.
When the data's velocities do not span v0 the Stribeck term cannot be told apart from the
Coulomb term; the result then carries a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from scipy import optimize

from ..errors import DataError
from .results import FitResult, FoldError
from .signals import kfold_indices, nrmse, require_finite, require_length, zero_phase_lowpass
from .stiffness import moment_arm_array

# Sec. B.1 bounds: [alpha0, alpha1, alpha2, v0]
LOWER = np.array([0.0, 0.0, 0.0, 1e-6])
UPPER = np.array([100.0, 100.0, 100.0, 1.0])
X0 = np.array([1.0, 1.0, 1.0, 1.0])  # Sec. B.1 initial guesses
FOLDS = 5
SETTLE_S = 0.05  # skip the velocity transient after each change of the command
MIN_RUN_S = 0.2


def friction_map(v: np.ndarray, alpha0: float, alpha1: float, alpha2: float, v0: float) -> np.ndarray:
    """Eq. B.3 (vectorized ``jlo_model.models.friction_force_n``)."""
    v = np.asarray(v, dtype=float)
    return (alpha0 + alpha1 * np.exp(-(v / v0) ** 2)) * np.sign(v) + alpha2 * v


@dataclass
class FrictionData:
    velocity_m_s: np.ndarray
    force_n: np.ndarray
    sample_rate_hz: float
    runs: int


@dataclass
class FrictionIdentification:
    data: FrictionData
    result: FitResult
    results: list[FitResult] = field(default_factory=list)


def steady_samples(command: np.ndarray, sample_rate_hz: float, settle_s: float = SETTLE_S,
                   min_run_s: float = MIN_RUN_S) -> tuple[np.ndarray, int]:
    """Mask of samples inside runs of a constant nonzero command, ``settle_s`` away from both ends
    (Sec. B.1's constant-velocity data: the acceleration terms vanish there; the zero-phase filter
    spreads the next transient backwards in time, hence the margin at the end too)."""
    u = np.asarray(command, dtype=float)
    n = u.size
    change = np.flatnonzero(np.diff(u) != 0.0) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [n]))
    mask = np.zeros(n, dtype=bool)
    settle = int(round(settle_s * sample_rate_hz))
    runs = 0
    for a, b in zip(starts, stops, strict=True):
        if u[a] == 0.0 or (b - a) < max(min_run_s * sample_rate_hz, 3 * settle):
            continue
        mask[a + settle:b - settle] = True
        runs += 1
    return mask, runs


def run_mean_velocity(dtheta_m: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The motor velocity of each constant-velocity run (``mask``'s stretches) as the run's mean.

    The velocity is constant there by design, and the mean of a drive's per-cycle velocity is the
    encoder's count over the run divided by its duration, exact to one count; a per-sample
    velocity from a coarse encoder is not (at 0.1 rad/s a 4096-count encoder moves one count
    every 15 ms, a pulse train that a 100 Hz filter passes)."""
    out = np.zeros_like(dtheta_m)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    for a, b in zip(edges[0::2], edges[1::2], strict=True):
        out[a:b] = float(np.mean(dtheta_m[a:b]))
    return out


def friction_data(command: np.ndarray, dtheta_m: np.ndarray, theta_e: np.ndarray, tau_m: np.ndarray,
                  tau_s: np.ndarray, sample_rate_hz: float, screw_ratio_m_rad: float,
                  geometry: tuple[float, float, float, float]) -> FrictionData:
    """F_f = tau_m / lambda - tau_s / r on the constant-velocity samples (Eq. B.6)."""
    arrays = [np.asarray(a, dtype=float) for a in (command, dtheta_m, theta_e, tau_m, tau_s)]
    names = ("motor velocity command", "motor velocity", "ankle angle", "motor torque tau_m", "spring torque tau_s")
    for name, a in zip(names, arrays, strict=True):
        require_finite(name, a)
    if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1:
        raise DataError("friction signals must be 1-D of equal length")
    u, v, te, tm, ts = arrays
    require_length("friction data", u.size, 200)
    mask, runs = steady_samples(u, sample_rate_hz)
    if runs == 0:
        raise DataError(f"no excitation: no constant nonzero velocity command lasting {MIN_RUN_S} s "
                        "(Sec. B.1 uses constant velocities 0.1-10 rad/s)")
    tm_f = zero_phase_lowpass(tm, sample_rate_hz)
    ts_f = zero_phase_lowpass(ts, sample_rate_hz)
    r = moment_arm_array(np.ascontiguousarray(te), *geometry)
    force = tm_f / screw_ratio_m_rad - ts_f / r
    vel = screw_ratio_m_rad * run_mean_velocity(v, mask)
    vel, force = vel[mask], force[mask]
    if not (np.any(vel > 0) and np.any(vel < 0)):
        raise DataError("no excitation: friction needs constant velocities in both directions (the map is odd "
                        "in v, Eq. B.3)")
    if float(np.ptp(force)) <= 1e-9:
        raise DataError("no excitation: the friction force is constant (is tau_m recorded?)")
    return FrictionData(vel, force, sample_rate_hz, runs)


@njit(cache=True)
def _stribeck_sums(vv: np.ndarray, av: np.ndarray, sgf: np.ndarray, inv_v0_sq: float
                   ) -> tuple[float, float, float, float]:
    """sum w, sum w^2, sum w |v|, sum w sgn(v) f for w = exp(-v^2 / v0^2), in one pass (no BLAS:
    OpenBLAS's threaded dot products crawl on a loaded machine)."""
    sw = sww = swv = swf = 0.0
    for i in range(vv.size):
        x = vv[i] * inv_v0_sq
        if x > 700.0:
            continue  # w underflows to 0
        w = math.exp(-x)
        sw += w
        sww += w * w
        swv += w * av[i]
        swf += w * sgf[i]
    return sw, sww, swv, swf


class _Profile:
    """The bounded linear problem for (alpha0, alpha1, alpha2) at a fixed v0, from sufficient statistics.

    The regressors are sgn(v), w sgn(v) and v with w = exp(-(v/v0)^2). Their Gram matrix A^T A and
    A^T f are sums that only involve w through sum w, sum w^2, sum w |v| and sum w sgn(v) f, so one
    v0 costs one exp and four dot products over the data. The bounded problem is solved on the
    3 x 3 normal equations (A^T A = R^T R, min ||R x - R^-T A^T f||, the same minimizer as the
    N-row problem).
    """

    def __init__(self, v: np.ndarray, f: np.ndarray) -> None:
        self.n = v.size
        self.sg = np.sign(v)
        self.av = np.abs(v)
        self.vv = v * v
        self.sgf = self.sg * f
        s_ss = float(np.sum(self.sg * self.sg))
        self.fixed = (s_ss, float(np.sum(self.av)), float(self.vv.sum()), float(self.sgf.sum()), float(np.sum(v * f)))
        self.ff = float(np.sum(f * f))
        self.v, self.f = v, f

    def solve(self, v0: float) -> tuple[np.ndarray, float]:
        s_ss, s_av, s_vv, s_sf, s_vf = self.fixed
        sw, sww, swv, swf = _stribeck_sums(self.vv, self.av, self.sgf, 1.0 / (v0 * v0))
        ata = np.array([[s_ss, sw, s_av], [sw, sww, swv], [s_av, swv, s_vv]])
        atf = np.array([s_sf, swf, s_vf])
        scale = np.sqrt(np.diag(ata))
        scale[scale == 0.0] = 1.0
        g = ata / np.outer(scale, scale) + 1e-12 * np.eye(3)  # column-scaled, regularized for Cholesky
        r = np.linalg.cholesky(g).T
        rhs = np.linalg.solve(r.T, atf / scale)
        sol = optimize.lsq_linear(r, rhs, bounds=(LOWER[:3] * scale, UPPER[:3] * scale), method="bvls")
        x = sol.x / scale
        cost = (float(x @ ata @ x) - 2.0 * float(x @ atf) + self.ff) / self.n
        return np.append(x, v0), max(cost, 0.0)

    def exact_cost(self, x: np.ndarray) -> float:
        return float(np.mean((friction_map(self.v, *x) - self.f) ** 2))


def _linear_given_v0(v: np.ndarray, f: np.ndarray, v0: float) -> tuple[np.ndarray, float]:
    """Bounded linear least squares for (alpha0, alpha1, alpha2) at a fixed v0: ([a0, a1, a2, v0], MSE)."""
    prof = _Profile(v, f)
    x, _ = prof.solve(v0)
    return x, prof.exact_cost(x)


V0_GRID_POINTS = 49  # log-spaced v0 over the Sec. B.1 bounds, 4 points per decade


def fit_friction(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, str]:
    """Bounded fit of Eq. B.3 on Eq. B.8's cost; returns ([alpha0, alpha1, alpha2, v0], message).

    Variable projection: the cost profiled over v0, c(v0) = min over the bounded alphas (exact, by
    :func:`_linear_given_v0`), is evaluated on a log grid over v0's bounds, then minimized by a
    bounded Brent search on log v0 between the best grid point's neighbours. Each evaluation is one
    pass over the data (no N x 4 Jacobians), so a 10-minute bag fits in about a second, and no
    initial guess is needed (the thesis's all-ones guess of Sec. B.1 is not used).
    """
    require_length("constant-velocity samples", v.size, 20)
    lo, hi = float(np.log(LOWER[3])), float(np.log(UPPER[3]))
    grid = np.linspace(lo, hi, V0_GRID_POINTS)
    prof = _Profile(v, f)
    costs = np.array([prof.solve(float(np.exp(g)))[1] for g in grid])
    k = int(np.argmin(costs))
    a, b = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, grid.size - 1)])
    sol = optimize.minimize_scalar(lambda g: prof.solve(float(np.exp(g)))[1], bounds=(a, b),
                                   method="bounded", options={"xatol": 1e-7})
    g_best = float(sol.x) if sol.fun <= costs[k] else float(grid[k])
    x, _ = prof.solve(float(np.exp(g_best)))
    x[3] = float(np.clip(x[3], LOWER[3], UPPER[3]))
    msg = (f"variable projection (bounded linear least squares in alpha0..alpha2, bounded Brent search in "
           f"log v0 after a {V0_GRID_POINTS}-point grid): {sol.message}")
    if not sol.success:
        msg = "did not converge: " + msg
    return x, msg


def identify_friction(command: np.ndarray, dtheta_m: np.ndarray, theta_e: np.ndarray, tau_m: np.ndarray,
                      tau_s: np.ndarray, sample_rate_hz: float, screw_ratio_m_rad: float,
                      geometry: tuple[float, float, float, float], *, folds: int = FOLDS, seed: int = 0
                      ) -> FrictionIdentification:
    data = friction_data(command, dtheta_m, theta_e, tau_m, tau_s, sample_rate_hz, screw_ratio_m_rad, geometry)
    v, f = data.velocity_m_s, data.force_n
    rng = float(np.ptp(f))
    errs: list[FoldError] = []
    params: list[np.ndarray] = []
    msgs: list[str] = []
    for i, val in enumerate(kfold_indices(v.size, folds, seed)):
        est = np.ones(v.size, dtype=bool)
        est[val] = False
        x, msg = fit_friction(v[est], f[est])
        params.append(x)
        msgs.append(msg)
        errs.append(FoldError(i, nrmse(f[est], friction_map(v[est], *x), rng),
                              nrmse(f[val], friction_map(v[val], *x), rng)))
    best = int(np.argmin([e.estimation_nrmse for e in errs]))
    x = params[best]
    named: dict[str, Any] = {"alpha0_n": float(x[0]), "alpha1_n": float(x[1]), "alpha2_n_s_m": float(x[2]),
                             "stribeck_velocity_m_s": float(x[3])}
    warnings = []
    vmax = float(np.max(np.abs(v)))
    vmin = float(np.min(np.abs(v)))
    if vmax < 0.5 * x[3]:  # exp(-(v/v0)^2) ~ 1 on all data: alpha0 and alpha1 act as one
        warnings.append(f"Stribeck velocity v0 = {x[3]:.3g} m/s is not identifiable: the data's cable velocities "
                        f"span {vmin:.3g}-{vmax:.3g} m/s; only alpha0 + alpha1 = {x[0] + x[1]:.4g} N and alpha2 "
                        "are determined")
    elif vmin > 2.0 * x[3]:  # exp(-(v/v0)^2) ~ 0 on all data: alpha1 does not act
        warnings.append(f"Stribeck velocity v0 = {x[3]:.3g} m/s is not identifiable: the data's cable velocities "
                        f"span {vmin:.3g}-{vmax:.3g} m/s, where the Stribeck term has decayed; only alpha0 = "
                        f"{x[0]:.4g} N (the Coulomb level at these velocities) and alpha2 are determined")
    for name, val, lo, hi in zip(("alpha0", "alpha1", "alpha2", "v0"), x, LOWER, UPPER, strict=True):
        if min(abs(val - lo), abs(val - hi)) <= 1e-6 * max(1.0, abs(hi)):
            warnings.append(f"{name} = {val:.4g} is at its bound [{lo:g}, {hi:g}] (Sec. B.1)")
    success = all("did not converge" not in m for m in msgs)
    # alpha0..alpha2 at the upper edge of Sec. B.1's box (100) is the box's answer, not the data's:
    # no fit. The lower bounds 0 are the physical sign constraints and v0 at a bound is
    # the non-identifiable case warned about above, so neither fails the fit.
    at_upper = [n for n, val, hi in zip(("alpha0", "alpha1", "alpha2"), x[:3], UPPER[:3], strict=True)
                if abs(val - hi) <= 1e-6 * hi]
    prefix = ""
    if at_upper:
        success = False
        prefix = f"ended at the optimizer bound of {', '.join(at_upper)} (Sec. B.1: <= 100): "
    result = FitResult("friction.static_lugre", success,
                       f"{prefix}Eq. B.3 on Eq. B.8, {folds}-fold cross-validation over {data.runs} constant-velocity "
                       f"runs, parameters of fold {best} (lowest estimation NRMSE): {msgs[best]}",
                       named, float(np.mean([e.estimation_nrmse for e in errs])), tuple(errs), tuple(warnings),
                       details={"best_fold": best})
    return FrictionIdentification(data, result, [result])
