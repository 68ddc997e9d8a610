"""The floor: the best RMSE of tau_s found for a motor trajectory within the drive's limits.

What it is: a stationary point (local optimum) of a non-convex problem, i.e. an achievable RMSE
(the trajectory is feasible), an upper bound of the true minimum, not a certified lower bound.
tests/test_bounds.py checks on a small case that an independent solver (SLSQP) started from 8
random trajectories finds nothing lower; no convex relaxation bounds it from below yet.

Pure (numpy + numba; never rclpy). What is computed, exactly:

Plant reduced to what limits every controller (Sec. 5.1: the motor as a velocity source):
the motor position x_k = theta_m at the control cycles k (period dt) is free, subject to

    |x_k - x_{k-1}| <= v_max dt                    (velocity limit, 628 rad/s, Sec. 5.2)
    |x_k - 2 x_{k-1} + x_{k-2}| <= a_max dt^2      (acceleration limit, 24678 rad/s^2, Sec. 3.2)

Every continuous trajectory with |dtheta_m/dt| <= v_max and |d2theta_m/dt2| <= a_max satisfies
these at its samples (a difference is an integral of the bounded derivative), so the discrete
problem is a relaxation: its global optimum would be a lower bound for the sampled continuous
problem (what the solver finds is a local one, above). The
drive's own dynamics (Eq. 3.4), friction and the sensors are left out: they only make it worse.

The spring torque on the loadcell (Eq. 4.6 / 5.2) with the motor-side power law (Eq. 4.3):

    tau_s,k(x_k) = r_k k_m (lambda x_k)_+^p - tau_se,k

r_k (Eq. 5.5) and the wearer's torque tau_se,k = r_k F_s,e(r_k theta_e,k) (Eq. 4.2 with the
load-side assumptions of docs/plant_model.md) follow from the prescribed ankle angle and do not
depend on the motor. The floor is  min_x sqrt(mean_k (tau_s,k(x_k) - tau_des,k)^2).

Solution method (a nonlinear least-squares problem with linear constraints): Gauss-Newton SQP.
The residual is linearized at the iterate, res_k(x) ~ res_k(x^j) + T'_k(x^j_k)(x_k - x^j_k), giving a
convex QP (a banded interior-point solver, :mod:`.banded_qp`) with a Levenberg-Marquardt term
mu |x - x^j|^2; a step is taken only if the true
cost falls (mu shrinks), else mu grows. Started from the exact-tracking positions
x*_k = T_k^{-1}(tau_des,k + tau_se,k) clipped into the limits by a first QP in position space.
The result is a stationary point of the non-convex problem (it is non-convex only through the
curvature of Eq. 4.3); the tests check it against closed-form optima.

Structure: the pulses are separated by ~0.9 s in which the wearer alone is tracked, so the run is
solved window by window, each window starting from the two positions the previous window ended
on (so the trajectory of the whole run is feasible, and its RMSE is an achievable value):

* ``preview``: windows split half-way between pulses; the motor is free to move before a pulse.
* ``causal``: windows split at the first cycle whose reference departs from the baseline; that
  cycle's position still belongs to the window before (a controller that sees the departure at
  cycle k moves the motor from cycle k + 1 on), so nothing anticipates the pulse.

Both are the optimum of the windowed problem; the only approximation is the neglected coupling
across a split (the window's end is free), which with ~0.45 s either side of a split is nil.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .banded_qp import difference_rows, qp_solve

MODES = ("causal", "preview")


@dataclass(frozen=True)
class FloorModel:
    """The limits and the motor-side spring (Eq. 4.3) the floor is computed for."""

    velocity_limit_rad_s: float
    acceleration_limit_rad_s2: float
    spring_k: float  # k_s,m [N/m^p]
    spring_p: float  # p_m
    screw_ratio_m_rad: float  # lambda = lead / 2 pi
    dt_s: float

    @staticmethod
    def from_plant(plant_params: object) -> FloorModel:
        pp = plant_params
        return FloorModel(pp.motor.velocity_limit_rad_s, pp.motor.acceleration_limit_rad_s2,  # type: ignore[attr-defined]
                          pp.spring.power_law_k, pp.spring.power_law_p,  # type: ignore[attr-defined]
                          pp.motor.screw_lead_m / (2.0 * math.pi), pp.control_period_ns * 1e-9)  # type: ignore[attr-defined]


@dataclass
class FloorResult:
    """The floor of one mode: RMSE over the run and the trajectory that reaches it."""

    mode: str
    rmse_nm: float
    theta_m: np.ndarray  # optimal motor positions [rad], per cycle
    tau_s: np.ndarray  # the spring torque they give [Nm]
    windows: list[tuple[int, int]] = field(default_factory=list)
    iterations: int = 0

    def rmse_over(self, tau_des: np.ndarray, mask: np.ndarray) -> float:
        e = (self.tau_s - tau_des)[mask]
        return float(math.sqrt(np.mean(e * e))) if e.size else math.nan


# ---- the spring law -------------------------------------------------------------------------------
def torque(x: np.ndarray, r: np.ndarray, tau_se: np.ndarray, m: FloorModel) -> np.ndarray:
    """tau_s = r k (lambda x)_+^p - tau_se (Eqs. 4.3, 4.6)."""
    s = np.maximum(m.screw_ratio_m_rad * x, 0.0)
    return r * m.spring_k * s ** m.spring_p - tau_se


def torque_slope(x: np.ndarray, r: np.ndarray, m: FloorModel) -> np.ndarray:
    """d tau_s / d x = p r k lambda (lambda x)_+^(p-1)."""
    s = np.maximum(m.screw_ratio_m_rad * x, 0.0)
    return m.spring_p * r * m.spring_k * m.screw_ratio_m_rad * s ** (m.spring_p - 1.0)


def tracking_position(target_nm: np.ndarray, r: np.ndarray, tau_se: np.ndarray, m: FloorModel) -> np.ndarray:
    """x* with tau_s(x*) = target (Eq. 4.3's analytic inverse, Sec. 4.3); 0 (just taut) where the
    motor side must carry nothing."""
    f = np.maximum(np.asarray(target_nm, float) + tau_se, 0.0) / r
    return (f / m.spring_k) ** (1.0 / m.spring_p) / m.screw_ratio_m_rad


@njit(cache=True)
def _torque(x: np.ndarray, r: np.ndarray, tau_se: np.ndarray, k: float, p: float, lam: float) -> np.ndarray:
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        s = lam * x[i]
        out[i] = (r[i] * k * s ** p if s > 0.0 else 0.0) - tau_se[i]
    return out


@njit(cache=True)
def _slope(x: np.ndarray, r: np.ndarray, k: float, p: float, lam: float) -> np.ndarray:
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        s = lam * x[i]
        out[i] = p * r[i] * k * lam * s ** (p - 1.0) if s > 0.0 else 0.0
    return out


@njit(cache=True, nogil=True)
def gauss_newton(target: np.ndarray, r: np.ndarray, tau_se: np.ndarray, k: float, p: float, lam: float,
                 vdt: float, adt: float, h2: float, h1: float, t0: float, t1: float, n_tail: int,
                 max_iter: int, tol: float, qp_tol: float) -> tuple[np.ndarray, int, int]:
    """The window's optimal free positions: Gauss-Newton / Levenberg-Marquardt on
    sum (tau_s(x) - target)^2, each step the banded QP above. Returns (x, GN iterations, QP failures)."""
    n = target.shape[0]
    cols, coef, const, lim = difference_rows(n, h2, h1, t0, t1, n_tail, vdt, adt)
    xs = np.empty(n)
    for i in range(n):
        f = target[i] + tau_se[i]
        xs[i] = (f / r[i] / k) ** (1.0 / p) / lam if f > 0.0 else 0.0
    # start: x* projected into the limits in position space, weighted by the squared slope at x*
    j0 = _slope(xs, r, k, p, lam)
    wmax = 1e-12
    for i in range(n):
        wmax = max(wmax, j0[i] * j0[i])
    w = np.maximum(j0 * j0, 1e-6 * wmax)
    fails = 0
    x, st = qp_solve(2.0 * w, -2.0 * w * xs, xs, cols, coef, const, lim, qp_tol, 100)
    if st == -1:
        fails += 1
    e = _torque(x, r, tau_se, k, p, lam) - target
    c = np.dot(e, e)
    jac = _slope(x, r, k, p, lam)
    mu = 1e-4 * max(1e-12, np.mean(jac * jac))
    it = 0
    for _ in range(max_iter):
        it += 1
        res = _torque(x, r, tau_se, k, p, lam) - target
        jac = _slope(x, r, k, p, lam)
        b = jac * x - res
        improved = False
        x_new = x
        c_new = c
        for _ in range(12):
            x_new, st = qp_solve(2.0 * (jac * jac + mu), -2.0 * (jac * b + mu * x), x, cols, coef, const, lim,
                                 qp_tol, 100)
            if st == -1:
                fails += 1
            e = _torque(x_new, r, tau_se, k, p, lam) - target
            c_new = np.dot(e, e)
            if c_new <= c:
                improved = True
                break
            mu *= 4.0
        if not improved:
            break
        step = np.max(np.abs(x_new - x))
        done = c - c_new <= tol * max(c, 1e-12) and step < 1e-7
        x = x_new
        c = c_new
        mu = max(mu / 3.0, 1e-14)
        if done:
            break
    return x, it, fails


def solve_window(target_nm: np.ndarray, r: np.ndarray, tau_se: np.ndarray, m: FloorModel,
                 hist: tuple[float, float], *, head: int = 0, tail: tuple[float, ...] = (),
                 head_values: np.ndarray | None = None, max_iter: int = 60, tol: float = 1e-12,
                 strict: bool = True, qp_tol: float = 1e-8) -> tuple[np.ndarray, int]:
    """The motor positions of one window minimizing sum (tau_s(x) - target)^2 under the limits.

    ``hist`` = (x_{-2}, x_{-1}), the two positions before the window; the first ``head`` positions
    are given (``head_values``, e.g. the no-pulse motion before a causal controller sees a pulse);
    ``tail`` (0-2 values) pins the last positions (the window rejoins a given trajectory).
    Returns (x over the whole window, Gauss-Newton iterations). ``strict``: raise if an
    interior-point solve failed (else keep the best feasible iterate, as a controller must).
    """
    target = np.ascontiguousarray(target_nm, dtype=np.float64)
    n = target.shape[0]
    x = np.empty(n)
    h2, h1 = float(hist[0]), float(hist[1])
    if head:
        assert head_values is not None
        x[:head] = head_values[:head]
        z = np.concatenate([[h2, h1], x[:head]])
        h2, h1 = float(z[-2]), float(z[-1])
    nt = len(tail)
    a, b = head, n - nt
    if nt:
        x[b:] = tail
    if b <= a:
        return x, 0
    t = list(tail) + [0.0, 0.0]
    xf, it, fails = gauss_newton(target[a:b], np.ascontiguousarray(r[a:b], dtype=np.float64),
                                 np.ascontiguousarray(tau_se[a:b], dtype=np.float64), m.spring_k, m.spring_p,
                                 m.screw_ratio_m_rad, m.velocity_limit_rad_s * m.dt_s,
                                 m.acceleration_limit_rad_s2 * m.dt_s ** 2, h2, h1, t[0], t[1], nt, max_iter, tol,
                                 qp_tol)
    if fails and strict:
        raise RuntimeError(f"floor: {fails} interior-point solves did not converge")
    x[a:b] = xf
    return x, int(it)


# ---- a whole run ----------------------------------------------------------------------------------
def departures(tau_des: np.ndarray, threshold: float = 1e-9) -> list[tuple[int, int]]:
    """Half-open ranges [i0, i1) where the reference departs from its value at cycle 0 (the pulses)."""
    d = np.abs(np.asarray(tau_des, float) - float(tau_des[0])) > threshold
    if d.size == 0:
        return []
    edges = np.diff(d.astype(np.int8))
    starts = [int(i) for i in np.flatnonzero(edges == 1) + 1]
    ends = [int(i) for i in np.flatnonzero(edges == -1) + 1]
    if d[0]:
        starts.insert(0, 0)
    if d[-1]:
        ends.append(d.size)
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def _merge(spans: list[tuple[int, int]], n: int) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for a, b in sorted((max(0, a), min(n, b)) for a, b in spans):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _infeasible_spans(x: np.ndarray, m: FloorModel, x_initial: float, pad: int) -> list[tuple[int, int]]:
    """Cycles where following ``x`` exactly would break a limit, padded by ``pad`` cycles."""
    z = np.concatenate([[x_initial, x_initial], x])
    v = np.abs(np.diff(z))[1:] > m.velocity_limit_rad_s * m.dt_s * (1.0 + 1e-12)
    a = np.abs(np.diff(z, 2)) > m.acceleration_limit_rad_s2 * m.dt_s ** 2 * (1.0 + 1e-12)
    return [(int(k) - pad, int(k) + pad) for k in np.flatnonzero(v | a)]


def _solve_spans(spans: list[tuple[int, int]], target: np.ndarray, r: np.ndarray, tau_se: np.ndarray,
                 m: FloorModel, base: np.ndarray, x_initial: float, free_from: dict[int, int] | None = None
                 ) -> tuple[np.ndarray, int, list[tuple[int, int]]]:
    """``base`` with every span [a, b) re-optimized: history = base before a, the last two positions
    pinned to base (so the trajectory joins base again), ``free_from[a]`` positions pinned to base at
    the span's start (causal)."""
    x = base.copy()
    n = x.shape[0]
    iters = 0
    done: list[tuple[int, int]] = []
    for a, b in spans:
        if b - a < 3:
            continue
        head = 1 if a == 0 else 0  # the plant's state at cycle 0 is given
        head_values = np.array([x_initial]) if a == 0 else None
        if free_from and a in free_from:
            head = free_from[a] - a
            head_values = base[a:a + head]
        tail = tuple(float(v) for v in base[b - 2:b]) if b < n else ()
        hist = (float(base[a - 2]) if a >= 2 else x_initial, float(base[a - 1]) if a >= 1 else x_initial)
        xw, it = solve_window(target[a:b], r[a:b], tau_se[a:b], m, hist, head=head, tail=tail,
                              head_values=head_values)
        x[a:b] = xw
        iters += it
        done.append((a, b))
    return x, iters, done


def no_pulse_trajectory(tau_des: np.ndarray, r: np.ndarray, tau_se: np.ndarray, m: FloorModel,
                        x_initial: float = 0.0, pad: int = 40) -> tuple[np.ndarray, int]:
    """The best trajectory for the reference's baseline alone (the wearer only): the exact tracking
    positions x*, re-optimized around the few cycles where following them would break a limit."""
    n = tau_des.shape[0]
    baseline = np.full(n, float(tau_des[0]))
    xs = tracking_position(baseline, r, tau_se, m)
    spans = _merge(_infeasible_spans(xs, m, x_initial, pad), n)
    x, it, _ = _solve_spans(spans, baseline, r, tau_se, m, xs, x_initial)
    return x, it


def floor(tau_des: np.ndarray, r: np.ndarray, tau_se: np.ndarray, m: FloorModel, mode: str,
          x_initial: float = 0.0, *, pre_s: float = 0.15, post_s: float = 0.25,
          base: tuple[np.ndarray, int] | None = None) -> FloorResult:
    """The floor of ``mode`` ('causal' or 'preview') over a run; the motor starts at rest at ``x_initial``.

    ``tau_des``, ``r``, ``tau_se`` per control cycle (the reference and the wearer, see
    :func:`wearer_of_plant`). Each pulse is optimized over [start - pre_s (preview only), end +
    post_s), joining the no-pulse trajectory (:func:`no_pulse_trajectory`, or ``base``) at both ends.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    tau_des = np.asarray(tau_des, float)
    n = tau_des.shape[0]
    x_np, iters = base if base is not None else no_pulse_trajectory(tau_des, r, tau_se, m, x_initial)
    pre = int(round(pre_s / m.dt_s)) if mode == "preview" else 0
    post = int(round(post_s / m.dt_s))
    spans = []
    free_from: dict[int, int] = {}
    for i0, i1 in departures(tau_des):
        a = max(0, i0 - pre)
        if mode == "causal":
            # the departure is seen at cycle i0: positions up to i0 are the no-pulse ones (history)
            a = max(0, i0 - 2)
            free_from[a] = min(i0 + 1, n)
        spans.append((a, min(n, i1 + post)))
    merged = _merge(spans, n)
    if len(merged) != len(spans):
        raise ValueError("pulses closer than the floor's windows (pre_s + post_s); shorten them")
    x, it, done = _solve_spans(merged, tau_des, r, tau_se, m, x_np, x_initial, free_from)
    tau = torque(x, r, tau_se, m)
    e = tau - tau_des
    return FloorResult(mode, float(math.sqrt(np.mean(e * e))) if n else math.nan, x, tau, done, iters + it)


def check_feasible(x: np.ndarray, m: FloorModel, x_initial: float, slack: float = 1e-6) -> tuple[float, float]:
    """Largest velocity and acceleration of a trajectory relative to the limits (<= 1 + slack: feasible)."""
    z = np.concatenate([[x_initial, x_initial], np.asarray(x, float)])
    v = np.abs(np.diff(z)) / m.dt_s
    a = np.abs(np.diff(z, 2)) / m.dt_s ** 2
    return float(v.max() / m.velocity_limit_rad_s), float(a.max() / m.acceleration_limit_rad_s2)


def wearer_of_plant(plant: object, n_cycles: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(r_k, tau_se,k, theta_m at cycle 0) of the plant's prescribed gait for the next ``n_cycles``
    cycles: the plant is stepped open loop on a copy (the wearer does not depend on the motor)."""
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    src: Plant = plant  # type: ignore[assignment]
    twin = Plant(src.params)
    twin.x[:] = src.x
    twin.y[:] = src.y
    twin.cycle = src.cycle
    x0 = float(src.y[K.Y_THETA_M_TRUE])
    res = run_open_loop(twin, np.zeros(n_cycles), columns=(K.Y_R, K.Y_TAU_SE))
    rec = res.outputs
    return rec[:n_cycles, 0].copy(), rec[:n_cycles, 1].copy(), x0
