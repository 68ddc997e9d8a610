"""The floor (jlo_controller.core.bounds) on cases with a known answer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_controller.core import bounds as B

DT = 1e-3
R = 0.096  # moment arm held constant [m]


def model(v_max: float = 628.0, a_max: float = 24678.0) -> B.FloorModel:
    return B.FloorModel(v_max, a_max, 49039.0, 1.6274, 0.005 / (2 * math.pi), DT)


def spring(x: np.ndarray, m: B.FloorModel) -> np.ndarray:
    """Eq. 4.3 written out independently: r k (lambda x)^p."""
    return R * m.spring_k * np.maximum(m.screw_ratio_m_rad * x, 0.0) ** m.spring_p


def run(tau_des: np.ndarray, m: B.FloorModel, mode: str) -> B.FloorResult:
    n = tau_des.size
    return B.floor(tau_des, np.full(n, R), np.zeros(n), m, mode)


@pytest.mark.parametrize("mode", B.MODES)
def test_a_ramp_the_limits_allow_gives_zero(mode: str) -> None:
    m = model()
    n, k0, length = 1200, 300, 200
    x = np.zeros(n)
    s = np.arange(length + 1) / length
    x[k0:k0 + length + 1] = 10.0 * (1.0 - np.cos(math.pi * s))  # 0 -> 20 rad, peak 157 rad/s, 2467 rad/s^2
    x[k0 + length + 1:] = 20.0
    res = run(spring(x, m), m, mode)
    assert res.rmse_nm < 1e-5
    v, a = B.check_feasible(res.theta_m, m, 0.0)
    assert v <= 1.0 + 1e-6 and a <= 1.0 + 1e-6


def test_velocity_limited_step_equals_the_closed_form() -> None:
    # a_max >= v_max / dt: a velocity step is allowed at once, so the best causal motion is the
    # pointwise best one, x_j = min(j v_max dt, x1) from the first cycle after the step is seen.
    m = model(v_max=300.0, a_max=1e6)
    n, k0, x1 = 600, 200, 25.0
    t1 = float(spring(np.array([x1]), m)[0])
    tau_des = np.where(np.arange(n) >= k0, t1, 0.0)
    res = run(tau_des, m, "causal")
    j = np.arange(1, n - k0)
    closed = np.concatenate([[-t1], spring(np.minimum(j * m.velocity_limit_rad_s * DT, x1), m) - t1])
    expected = math.sqrt(float(closed @ closed) / n)
    assert res.rmse_nm == pytest.approx(expected, rel=1e-6)


def test_step_under_both_limits_sits_on_the_bang_bang_closed_form() -> None:
    m = model()
    n, k0, x1 = 800, 200, 28.6
    t1 = float(spring(np.array([x1]), m)[0])
    tau_des = np.where(np.arange(n) >= k0, t1, 0.0)
    causal = run(tau_des, m, "causal")
    preview = run(tau_des, m, "preview")
    # Upper bound: the time-optimal rest-to-rest (bang-bang) motion, sampled: accelerate at a_max to
    # v_max, cruise, brake at a_max to stop at x1 (feasible, so no optimum is worse).
    a, v = m.acceleration_limit_rad_s2, m.velocity_limit_rad_s
    ta = v / a
    tc = (x1 - v * ta) / v
    t = (np.arange(n) - k0) * DT
    tb = np.clip(t - ta - tc, 0.0, ta)
    x_bb = np.where(t <= 0, 0.0, np.where(t < ta, 0.5 * a * t ** 2,
                    np.where(t < ta + tc, 0.5 * v * ta + v * (t - ta),
                             0.5 * v * ta + v * tc + v * tb - 0.5 * a * tb ** 2)))
    e_bb = spring(np.minimum(x_bb, x1), m) - tau_des
    upper = math.sqrt(float(e_bb @ e_bb) / n)
    # Lower bound: every sample at the farthest position the limits let it reach, x1 at most.
    j = np.arange(n - k0 - 1)
    reach = np.concatenate([[0.0], np.cumsum(np.minimum((j + 1) * a * DT * DT, v * DT))])
    e_lo = spring(np.minimum(reach, x1), m) - tau_des[k0:]
    lower = math.sqrt(float(e_lo @ e_lo) / n)
    assert lower <= causal.rmse_nm <= upper
    assert causal.rmse_nm > 0.97 * upper  # the optimum brakes a little later than bang-bang, no more
    assert preview.rmse_nm < 0.5 * causal.rmse_nm  # moving early pays
    for res in (causal, preview):
        vr, ar = B.check_feasible(res.theta_m, m, 0.0)
        assert vr <= 1.0 + 1e-6 and ar <= 1.0 + 1e-6
    # causal: nothing moves before the step is seen
    assert np.all(causal.theta_m[:k0 + 1] == 0.0)


def test_multi_start_finds_nothing_lower_than_the_floor() -> None:
    """The floor is a stationary point of a non-convex problem (the slack branch and the curvature of
    Eq. 4.3), the best trajectory found, not a certified bound. On a small case an independent
    solver (scipy's SLSQP, exact gradients) started from 8 random trajectories, some of them in the
    slack, finds no feasible trajectory with a lower cost, in both modes."""
    from scipy.optimize import minimize

    m = model()
    n = 60
    t = np.arange(n) * DT
    tau_des = 6.0 * np.clip(np.minimum((t - 0.01) / 0.015, (0.045 - t) / 0.015), 0.0, 1.0)  # 6 Nm, 15 ms edges
    lam, p = m.screw_ratio_m_rad, m.spring_p
    for mode in B.MODES:
        res = run(tau_des, m, mode)
        floor_cost = float(np.sum((spring(res.theta_m, m) - tau_des) ** 2))
        vdt, adt = m.velocity_limit_rad_s * DT, m.acceleration_limit_rad_s2 * DT ** 2
        # the plant's state at cycle 0 is given (x_0 = 0); causal: the cycle whose reference departs
        # is seen, the motor moves from the next one on
        first = int(np.argmax(tau_des > 0.0)) + 1 if mode == "causal" else 1
        nz = n - first
        # the limits as A z >= b on the free positions z (x = 0 before them, at rest before the run)
        d1 = np.eye(n) - np.eye(n, k=-1)
        d2 = np.eye(n) - 2 * np.eye(n, k=-1) + np.eye(n, k=-2)
        rows = np.vstack([-d1, d1, -d2, d2])[:, first:] / adt
        lims = np.concatenate([np.full(n, vdt)] * 2 + [np.full(n, adt)] * 2) / adt

        def cost(z: np.ndarray, first: int = first) -> tuple[float, np.ndarray]:
            x = np.concatenate([np.zeros(first), z])
            e = spring(x, m) - tau_des
            slope = R * m.spring_k * p * lam * np.maximum(lam * x, 0.0) ** (p - 1.0)
            return float(e @ e), (2.0 * e * slope)[first:]

        cons = [{"type": "ineq", "fun": lambda z, rows=rows, lims=lims: lims + rows @ z,
                 "jac": lambda z, rows=rows: rows}]
        rng = np.random.default_rng(5)
        best = math.inf
        for _ in range(8):
            acc = rng.uniform(-0.5, 0.5, nz) * adt
            z0 = np.cumsum(np.clip(np.cumsum(acc), -0.5 * vdt, 0.5 * vdt)) + rng.uniform(-5.0, 20.0)
            out = minimize(cost, z0, jac=True, method="SLSQP", constraints=cons,
                           options={"maxiter": 500, "ftol": 1e-12})
            if np.min(lims + rows @ out.x) >= -1e-6:  # feasible (to the solver's tolerance)
                best = min(best, out.fun)
        assert math.isfinite(best)
        assert best >= floor_cost * (1.0 - 1e-6), (mode, best, floor_cost)
