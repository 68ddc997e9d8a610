"""The preview plan in the drive's command space (core/preview_drive.py, its QP core/drive_qp.py): its
drive model against scipy, its QP against scipy's SLSQP, its plan against the position-space plan where
both must agree, and its commands through the plant's own drive (the plan is what the drive does at its
limits)."""

from __future__ import annotations

import math

import numpy as np
from jlo_controller.core import bounds as B
from jlo_controller.core import drive_qp as QP
from jlo_controller.core import preview_drive as PD
from jlo_model.params import PlantParams
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant, discretize, state_space
from scipy import optimize, signal

PP = PlantParams()
M = PP.motor
DT = PP.control_period_ns * 1e-9
DRIVE = (M.tf_a1_per_s, M.tf_a0_per_s2, DT, 4)
SPRING = (PP.spring.power_law_k, PP.spring.power_law_p, M.screw_lead_m / (2.0 * math.pi))
LIMITS = (M.velocity_limit_rad_s, M.acceleration_limit_rad_s2, M.velocity_limit_rad_s)


def _torque(th: np.ndarray, r: np.ndarray, tse: np.ndarray) -> np.ndarray:
    k, p, lam = SPRING
    return r * k * np.maximum(lam * th, 0.0) ** p - tse


def test_the_drive_model_is_the_zero_order_hold_of_eq_3_4() -> None:
    a, b, aj, bj = PD.drive_model(*DRIVE)
    ac = np.array([[0.0, 1.0, 0.0], [0.0, -M.tf_a1_per_s, 1.0], [0.0, -M.tf_a0_per_s2, 0.0]])
    bc = np.array([[0.0], [1.0], [M.tf_a0_per_s2]])
    for dt, (am, bm) in ((DT, (a, b)), (DT / 4, (aj[0], bj[0])), (3 * DT / 4, (aj[2], bj[2]))):
        ad, bd, *_ = signal.cont2discrete((ac, bc, np.zeros((1, 3)), np.zeros((1, 1))), dt, method="zoh")
        assert np.allclose(am, ad, rtol=1e-12, atol=1e-12 * np.abs(ad).max())
        assert np.allclose(bm, bd[:, 0], rtol=1e-12, atol=1e-12 * np.abs(bd).max())
    # the plant's own drive (observer canonical form of the same TF): the same motor positions
    pa, pb = discretize(*state_space(PP), DT)
    assert np.allclose(pa[:3, :3], a, rtol=1e-12, atol=1e-12 * np.abs(a).max())


def test_a_reachable_torque_is_planned_exactly() -> None:
    # torques that smooth commands far from every limit produce: the optimum is exact tracking (cost 0)
    n = 120
    t = np.arange(n) * DT
    u = 40.0 + 30.0 * np.sin(2 * np.pi * 5 * t)
    s0 = np.array([30.0, 40.0, (M.tf_a1_per_s - 1.0) * 40.0])
    th = PD.simulate(u, s0, DRIVE)[1:, 0]
    r, tse = np.full(n, 0.05), np.full(n, 1.0)
    target = _torque(th, r, tse)
    _, thp, fails = PD.plan_commands(target, r, tse, SPRING, s0, DRIVE, LIMITS, max_iter=8)
    assert fails == 0
    assert np.max(np.abs(_torque(thp, r, tse) - target)) < 1e-6 * np.max(np.abs(target))


def test_the_qp_at_the_limits_is_scipys_optimum() -> None:
    # a convex QP with active acceleration rows: its optimum against SLSQP's on the same problem
    n = 12
    a, b, _, _ = PD.drive_model(*DRIVE)
    c, d, lim = PD.stage_rows(*DRIVE[:3], DRIVE[3], *LIMITS)
    s0 = np.array([0.0, 0.0, 0.0])
    want = np.linspace(0.0, 8.0, n) ** 1.5  # positions faster than the acceleration limit allows
    hq, gq = np.full(n, 2.0), -2.0 * want
    hu, gu = np.full(n, 2e-9), np.zeros(n)
    u, st = QP.drive_qp(hq, gq, hu, gu, np.zeros(n), s0, a, b, c, d, lim, 1e-10, 200)
    assert st >= -2 and st != -1

    def states(uu: np.ndarray) -> np.ndarray:
        return PD.simulate(uu, s0, DRIVE)

    def cost(uu: np.ndarray) -> float:
        th = states(uu)[1:, 0]
        return float(0.5 * np.sum(hq * th * th + hu * uu * uu) + np.sum(gq * th + gu * uu))

    def rows(uu: np.ndarray) -> np.ndarray:
        s = states(uu)[:-1]
        return (s @ c.T + uu[:, None] * d[None, :]).ravel()

    cons = [{"type": "ineq", "fun": lambda uu: 1.0 - rows(uu)}, {"type": "ineq", "fun": lambda uu: 1.0 + rows(uu)}]
    ref = optimize.minimize(cost, np.zeros(n), method="SLSQP", constraints=cons,
                            options={"maxiter": 500, "ftol": 1e-14})
    assert ref.success, ref.message
    assert np.max(np.abs(rows(u))) <= 1.0 + 1e-8
    assert np.max(np.abs(rows(u))) > 0.999  # the limits are active: not an unconstrained optimum
    assert cost(u) <= ref.fun + 1e-7 * abs(ref.fun)


def test_a_small_slow_pulse_is_planned_as_the_position_plan_does() -> None:
    # far from the limits both plans track exactly, so they agree (to the solvers' tolerance)
    n = 249
    r = np.full(n, 0.05)
    tse = 2.0 + 0.5 * np.sin(np.arange(n) * DT * 2 * np.pi)
    target = np.where((np.arange(n) > 60) & (np.arange(n) < 180), 1.0, 0.0)
    target = np.convolve(target, np.ones(41) / 41, mode="same")  # smooth edges: far from every limit
    m = B.FloorModel(*LIMITS[:2], *SPRING, DT)
    x1 = float(B.tracking_position(np.array([target[0]]), r[:1], tse[:1], m)[0])
    s0 = np.array([x1, 0.0, 0.0])
    _, th_c, fails = PD.plan_commands(target, r, tse, SPRING, s0, DRIVE, LIMITS, max_iter=4)
    x_p, _ = B.solve_window(target, r, tse, m, (x1, x1), max_iter=4, tol=1e-9, strict=True)
    tau_c, tau_p = _torque(th_c, r, tse), B.torque(x_p, r, tse, m)
    assert fails == 0
    # the first cycles differ: the drive (at rest) cannot jump onto the exact positions, the relaxation can
    assert np.max(np.abs(tau_c[10:] - tau_p[10:])) < 5e-3
    assert np.sqrt(np.mean((tau_c[10:] - tau_p[10:]) ** 2)) < 5e-4
    assert np.max(np.abs(tau_c - target)) < 0.02


def test_the_plans_commands_drive_the_plant_through_a_pulse_at_its_limits() -> None:
    # a 10 Nm step from rest: the plan uses the full acceleration limit, and the plant's own drive (the
    # kernel's sub-steps, limits and all) fed the planned commands open loop moves exactly as planned
    pp = PlantParams(configuration="disconnected")  # the motor alone: no endstops, no spring load
    n = 60
    r, tse = np.full(n, 0.05), np.zeros(n)
    target = np.full(n, 10.0)
    s0 = np.zeros(3)
    lim = (LIMITS[0] * 0.999, LIMITS[1] * 0.999, LIMITS[2])
    u, th, fails = PD.plan_commands(target, r, tse, SPRING, s0, DRIVE, lim, max_iter=6)
    assert fails == 0
    plant = Plant(pp)
    res = run_open_loop(plant, u, columns=(K.Y_THETA_M_TRUE, K.Y_FLAGS, K.Y_ACCEL))
    theta, flags, accel = res.outputs[1:, 0], res.outputs[1:, 1], res.outputs[1:, 2]  # after each command
    motion = K.LIMIT_ACCELERATION | K.LIMIT_VELOCITY | K.LIMIT_POSITION  # (LIMIT_TORQUE only flags)
    assert not np.any(flags.astype(np.int64) & motion)  # no limit acted: the plan is what the drive does
    assert np.max(np.abs(accel)) > 0.95 * LIMITS[1]  # and it runs at the acceleration limit (cycle ends sampled)
    assert np.max(np.abs(theta - th)) < 1e-6 * np.max(np.abs(th))


def test_the_riccati_step_is_the_dense_newton_step() -> None:
    # the interior-point method's Newton system, min 0.5 du'(H + G'WG)du + grad'du over the commands with
    # the states a linear function of them (ds_0 = 0), solved densely against the Riccati factor + solve
    n = 30
    a, b, _, _ = PD.drive_model(*DRIVE)
    c, d, _ = PD.stage_rows(*DRIVE[:3], DRIVE[3], *LIMITS)
    rng = np.random.default_rng(3)
    hq, hu = rng.uniform(0.5, 2.0, n), rng.uniform(1e-3, 1e-2, n)
    w = rng.uniform(0.0, 5.0, (n, d.shape[0]))
    gs, gu = rng.normal(size=(n + 1, 3)), rng.normal(size=n)
    gs[0] = 0.0
    phi = np.zeros((n + 1, 3, n))  # s_k = phi[k] @ du
    for k in range(n):
        phi[k + 1] = a @ phi[k]
        phi[k + 1][:, k] += b
    h = np.diag(hu) + sum(hq[k] * np.outer(phi[k + 1][0], phi[k + 1][0]) for k in range(n))
    for k in range(n):
        g = c @ phi[k] + np.outer(d, np.eye(n)[k])  # the rows of cycle k in du
        h = h + g.T @ (w[k][:, None] * g)
    grad = gu + sum(gs[k] @ phi[k] for k in range(1, n + 1))
    want = np.linalg.solve(h, -grad)
    rus, ruu = QP._riccati_factor(hq, hu, w, c, d, a, b)
    got = QP._riccati_solve(rus, ruu, gs, gu, a, b)
    assert np.allclose(got, want, rtol=1e-8, atol=1e-10 * np.max(np.abs(want)))
