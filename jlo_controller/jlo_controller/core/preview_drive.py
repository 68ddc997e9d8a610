"""The ``preview`` plan in the drive's command space: the motor velocity commands of the next cycles,
optimized through the drive's own velocity loop and the zero-order hold of the command. Pure
(numpy + numba; never rclpy).

Why. The position-space plan (:mod:`.bounds`) bounds the first and second differences of the motor
positions at the control cycles. A drive cannot follow every such trajectory: its velocity loop
(Eq. 3.4, H(s) = (s + omega_n^2) / (s^2 + 2 zeta omega_n s + omega_n^2), identified a1 = 2 zeta omega_n
= 666.9 1/s, a0 = omega_n^2 = 3.993e5 1/s^2, Sec. 3.2) gets one velocity setpoint per 1 kHz cycle,
held for the cycle (the EtherCAT drive sees one setpoint per cycle), so its acceleration cannot jump
from 0 to the limit between two cycles as a position plan at the limits asks. Planned at the full
limits, the motor falls behind the plan and cannot catch up (the acceleration is already at its
limit); a position plan therefore keeps a margin. Here the commands themselves are the decision
variables, and the motion is the drive's response to them, so a plan is what the drive does.

The model (the controller's copy of the drive; ASSUMPTION: the identified loop is known, the same
assumption as preview's ``drive_lag_compensation``). State s = [theta_m, v, x2] (observer canonical
form of Eq. 3.4, v = dtheta_m/dt):

    theta_m' = v,   v' = -a1 v + x2 + b1 u,   x2' = -a0 v + b0 u     (b1 = 1, b0 = a0: Eq. 3.4)

with u the command, constant over each cycle; the exact zero-order-hold discretization gives
s_{k+1} = A s_k + B u_k over a cycle and s(k + j/m) = A_j s_k + B_j u_k at its ``m`` sub-steps.

The limits (Sec. 3.2: acceleration 24678 rad/s^2; Sec. 5.2: velocity 628 rad/s), each scaled by the
plan's ``margin``, hold at every sub-step j = 1..m of every cycle (ASSUMPTION: the drive enforces
them at its internal rate, taken as the 4 kHz at which Sec. 3.1 sampled it): the velocity, the mean
acceleration over the sub-step, (v_j - v_{j-1}) / (dt / m), and the acceleration at its end,
-a1 v_j + x2_j + b1 u; and the command itself stays within the controller's command limit.
Every row is linear in (s_k, u_k).

The cost: the spring torque at the cycles, tau_s,k = r_k k (lambda theta_m,k)_+^p - tau_se,k
(Eqs. 4.3, 4.6, 5.5, 4.2/5.2: the wearer along its forecast), against the target,
sum_k (tau_s,k - target_k)^2, as in :mod:`.bounds`.

The solver: Gauss-Newton / Levenberg-Marquardt on the commands (the residual linearized in theta_m,
a term mu |u - u^j|^2), each step a convex QP (:mod:`.drive_qp`) solved by a primal-dual interior-point
method (Mehrotra predictor-corrector, as :mod:`.banded_qp`) whose Newton systems are solved by a Riccati
recursion over the cycles (the linear dynamics as constraints: O(n) per iteration, 3 x 3 matrices).
Started like the position plan: the exact-tracking positions x* = T^-1(target + tau_se) projected
into what the drive can do (a first QP weighted by the squared slope of Eq. 4.3 at x*).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from .bounds import _slope, _torque  # the spring law of Eqs. 4.3/4.6 and its slope, as the position plan
from .drive_qp import _simulate, drive_qp  # the convex QP of one step

DRIVE_B1 = 1.0  # the numerator's s coefficient of Eq. 3.4 (the identified TF: (s + 3.993e5) / ...)
ROWS_PER_SUBSTEP = 3  # velocity, mean acceleration over the sub-step, acceleration at its end


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices; checked against
    scipy.linalg.expm in tests/test_preview_drive.py)."""
    nrm = float(np.max(np.sum(np.abs(m), axis=1)))
    s = max(0, int(math.ceil(math.log2(nrm))) + 1) if nrm > 0.5 else 0
    a = m / (2.0 ** s)
    out = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for i in range(1, 30):
        term = term @ a / i
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


@functools.lru_cache(maxsize=16)
def drive_model(a1: float, a0: float, dt: float, substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                          np.ndarray]:
    """(A, B) of one cycle and (A_j, B_j), j = 1..substeps, of the zero-order-held Eq. 3.4 (module
    docstring). Cached: the same drive every plan."""
    ac = np.array([[0.0, 1.0, 0.0], [0.0, -a1, 1.0], [0.0, -a0, 0.0]])
    bc = np.array([0.0, DRIVE_B1, a0])
    aug = np.zeros((4, 4))
    aug[:3, :3] = ac
    aug[:3, 3] = bc
    e = _expm(aug * (dt / substeps))
    a_sub, b_sub = e[:3, :3], e[:3, 3]
    aj = np.empty((substeps, 3, 3))
    bj = np.empty((substeps, 3))
    a_acc, b_acc = np.eye(3), np.zeros(3)
    for j in range(substeps):
        a_acc, b_acc = a_sub @ a_acc, a_sub @ b_acc + b_sub
        aj[j], bj[j] = a_acc, b_acc
    return aj[-1].copy(), bj[-1].copy(), aj, bj


def stage_rows(a1: float, a0: float, dt: float, substeps: int, v_max: float, a_max: float, u_max: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constraint rows of one cycle, |c's_k + d u_k| <= L: (c [R x 3], d [R], L [R]), R = 3 substeps + 1,
    each scaled to L = 1."""
    _, _, aj, bj = drive_model(a1, a0, dt, substeps)
    rows = ROWS_PER_SUBSTEP * substeps + 1
    c = np.zeros((rows, 3))
    d = np.zeros(rows)
    lim = np.zeros(rows)
    hs = dt / substeps
    prev_c, prev_d = np.array([0.0, 1.0, 0.0]), 0.0  # the velocity at the cycle's start
    for j in range(substeps):
        r = ROWS_PER_SUBSTEP * j
        vc, vd = aj[j][1], bj[j][1]
        c[r], d[r], lim[r] = vc, vd, v_max  # velocity
        c[r + 1], d[r + 1], lim[r + 1] = (vc - prev_c) / hs, (vd - prev_d) / hs, a_max  # mean acceleration
        c[r + 2] = -a1 * aj[j][1] + aj[j][2]  # acceleration at the sub-step's end
        d[r + 2] = -a1 * bj[j][1] + bj[j][2] + DRIVE_B1
        lim[r + 2] = a_max
        prev_c, prev_d = vc, vd
    d[-1], lim[-1] = 1.0, u_max  # the command
    # each row divided by its limit (|row| <= 1: the interior-point method's slacks and duals on one scale)
    return c / lim[:, None], d / lim, np.ones(rows)


@njit(cache=True, nogil=True)
def drive_gauss_newton(target: np.ndarray, r: np.ndarray, tau_se: np.ndarray, k: float, p: float, lam: float,
                       s0: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, lim: np.ndarray,
                       max_iter: int, tol: float, qp_tol: float) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The commands of the window minimizing sum (tau_s(theta_m) - target)^2 through the drive (module
    docstring): :func:`.bounds.gauss_newton`'s iteration with the commands as the variables. Returns (u [n],
    theta_m of the cycles after each command [n], GN iterations, QP failures)."""
    n = target.shape[0]
    dt2 = 1e-6  # (1 ms)^2: scales a position weight to a command weight (theta ~ u dt over a cycle)
    xs = np.empty(n)
    for i in range(n):
        f = target[i] + tau_se[i]
        xs[i] = (f / r[i] / k) ** (1.0 / p) / lam if f > 0.0 else 0.0
    j0 = _slope(xs, r, k, p, lam)
    wmax = 1e-12
    for i in range(n):
        wmax = max(wmax, j0[i] * j0[i])
    w = np.maximum(j0 * j0, 1e-6 * wmax)
    fails = 0
    hu = np.full(n, 2.0 * 1e-9 * wmax * dt2)
    u0 = np.full(n, s0[1])
    # the QP's iteration cap as an int64, not the literal 100: numba compiles a function once per
    # argument type, and a literal is a type of its own (drive_qp called from Python takes an int64)
    qp_iter = int(np.int64(100))
    u, st = drive_qp(2.0 * w, -2.0 * w * xs, hu, np.zeros(n), u0, s0, a, b, c, d, lim, qp_tol, qp_iter)
    if st == -1:
        fails += 1
    th = _simulate(u, s0, a, b)[1:, 0].copy()
    e = _torque(th, r, tau_se, k, p, lam) - target
    cost = np.dot(e, e)
    jac = _slope(th, r, k, p, lam)
    mu = 1e-4 * max(1e-12, np.mean(jac * jac)) * dt2
    it = 0
    for _ in range(max_iter):
        it += 1
        res = _torque(th, r, tau_se, k, p, lam) - target
        jac = _slope(th, r, k, p, lam)
        bb = jac * th - res
        improved = False
        u_new = u
        th_new = th
        c_new = cost
        for _ in range(12):
            u_new, st = drive_qp(2.0 * jac * jac, -2.0 * jac * bb, np.full(n, 2.0 * mu), -2.0 * mu * u, u, s0, a, b,
                                 c, d, lim, qp_tol, qp_iter)
            if st == -1:
                fails += 1
            th_new = _simulate(u_new, s0, a, b)[1:, 0].copy()
            e = _torque(th_new, r, tau_se, k, p, lam) - target
            c_new = np.dot(e, e)
            if c_new <= cost:
                improved = True
                break
            mu *= 4.0
        if not improved:
            break
        step = np.max(np.abs(th_new - th))
        done = cost - c_new <= tol * max(cost, 1e-12) and step < 1e-7
        u = u_new
        th = th_new
        cost = c_new
        mu = max(mu / 3.0, 1e-14 * dt2)
        if done:
            break
    return u, th, it, fails


def plan_commands(target: np.ndarray, r: np.ndarray, tau_se: np.ndarray, spring: tuple[float, float, float],
                  s0: np.ndarray, drive: tuple[float, float, float, int], limits: tuple[float, float, float], *,
                  max_iter: int, tol: float = 1e-6, qp_tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray, int]:
    """The commands u_0..u_{n-1} (u_0: the cycle of s0) and the motor positions theta_m,1..n they give.

    ``spring`` = (k, p, lambda) of Eq. 4.3; ``drive`` = (a1, a0, dt, substeps) of Eq. 3.4; ``limits``
    = (velocity, acceleration, command) as planned (already scaled by the margin). Returns (u, theta_m,
    QP failures: the best feasible iterate is kept, as a controller must)."""
    a1, a0, dt, m = drive
    a, b, _, _ = drive_model(float(a1), float(a0), float(dt), int(m))
    c, d, lim = stage_rows(float(a1), float(a0), float(dt), int(m), *limits)
    u, th, _, fails = drive_gauss_newton(np.ascontiguousarray(target, dtype=np.float64),
                                         np.ascontiguousarray(r, dtype=np.float64),
                                         np.ascontiguousarray(tau_se, dtype=np.float64), float(spring[0]),
                                         float(spring[1]), float(spring[2]), np.ascontiguousarray(s0, dtype=np.float64),
                                         a, b, c, d, lim, int(max_iter), float(tol), float(qp_tol))
    return u, th, int(fails)


def simulate(u: np.ndarray, s0: np.ndarray, drive: tuple[float, float, float, int]) -> np.ndarray:
    """States s_0..s_n of the drive model under the commands u (for checks and the bench)."""
    a1, a0, dt, m = drive
    a, b, _, _ = drive_model(float(a1), float(a0), float(dt), int(m))
    return _simulate(np.ascontiguousarray(u, dtype=np.float64), np.ascontiguousarray(s0, dtype=np.float64), a, b)
