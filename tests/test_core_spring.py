"""Plant core, Bowden cable + spring: Eqs. 4.1-4.8, moment arm Eq. 5.5, friction Eq. B.3, Eq. 2.4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_model.params import PlantParams, load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant

from jlo_model import models as M

LAMBDA = 0.005 / (2.0 * math.pi)  # Table 2.1
K_M, P_M = 4.9039e4, 1.6274  # Sec. 4.2
POLY_M = (1.1713e3, 1.1622e5, 4.2222e6, 1.4824e8, 1.3460e9)  # Eq. 4.7
POLY_E = (1.8620e4, 5.7695e6, 1.1860e9, 5.4640e10, 1.6704e9)  # Eq. 4.8
K_E, P_E = 4.9256e5, 1.6668  # Sec. 4.2
GEOMETRY = PlantParams().geometry


RATIO = 0.37  # a non-default transmission ratio, so the tests see it act

def _r(theta_e: float) -> float:
    g = GEOMETRY
    return M.moment_arm_m(theta_e, g.a_m, g.b_m, g.alpha_rad, g.beta_rad)


def test_power_law_and_its_inverse() -> None:
    for x in (1e-4, 3e-3, 0.05):
        assert M.power_law_force_n(x, K_M, P_M) == pytest.approx(K_M * x**P_M, rel=1e-14)  # Eq. 4.3
        assert M.power_law_inverse_m(M.power_law_force_n(x, K_M, P_M), K_M, P_M) == pytest.approx(x, rel=1e-12)
    assert M.power_law_force_n(0.0, K_M, P_M) == 0.0 and M.power_law_force_n(-1e-3, K_M, P_M) == 0.0
    assert M.power_law_inverse_m(-5.0, K_M, P_M) == 0.0


def test_polynomial_force() -> None:
    for x in (1e-4, 2e-3, 0.02):
        expected = sum(k * x ** (n + 1) for n, k in enumerate(POLY_M))  # Eq. 4.1
        assert M.polynomial_force_n(x, *POLY_M) == pytest.approx(expected, rel=1e-13)
    assert M.polynomial_force_n(-0.01, *POLY_M) == 0.0


def test_moment_arm_is_the_distance_of_the_axis_from_the_cable_line() -> None:
    # Independent geometry: foot attachment at distance a, cable exit on the shank at distance b,
    # angle alpha - beta - theta_e between them at the ankle axis; r = |A x B| / |A - B|.
    g = GEOMETRY
    for theta_e in np.linspace(-0.70, 0.52, 13):  # range of motion, Sec. 5.4
        phi = g.alpha_rad - g.beta_rad - theta_e
        a_pt = np.array([g.a_m, 0.0])
        b_pt = g.b_m * np.array([math.cos(phi), math.sin(phi)])
        cross = a_pt[0] * b_pt[1] - a_pt[1] * b_pt[0]
        assert _r(theta_e) == pytest.approx(cross / np.linalg.norm(a_pt - b_pt), rel=1e-13)
    assert 0.08 <= _r(0.0) <= 0.10  # r of about 0.08-0.10 m at neutral (the geometry the model assumes)


def test_moment_arm_derivative_matches_finite_differences() -> None:
    g = GEOMETRY
    h = 1e-6
    for theta_e in np.linspace(-0.6, 0.5, 12):
        fd = (_r(theta_e + h) - _r(theta_e - h)) / (2 * h)
        an = M.moment_arm_derivative_m_rad(theta_e, g.a_m, g.b_m, g.alpha_rad, g.beta_rad)
        assert an == pytest.approx(fd, rel=1e-7, abs=1e-12)
    other = (0.12, 0.30, 1.9, 0.2)
    fd = (M.moment_arm_m(0.1 + h, *other) - M.moment_arm_m(0.1 - h, *other)) / (2 * h)
    assert M.moment_arm_derivative_m_rad(0.1, *other) == pytest.approx(fd, rel=1e-7)


def test_friction_map_eq_b3() -> None:
    a0, a1, a2, v0 = 30.0, 29.0, 14.15, 0.54  # Eq. B.9
    for v in (1e-3, 0.1, 0.54, 2.0):
        expected = a0 + a1 * math.exp(-((v / v0) ** 2)) + a2 * v
        assert M.friction_force_n(v, a0, a1, a2, v0) == pytest.approx(expected, rel=1e-14)
        assert M.friction_force_n(-v, a0, a1, a2, v0) == -M.friction_force_n(v, a0, a1, a2, v0)
    assert M.friction_force_n(0.0, a0, a1, a2, v0) == 0.0


def _output_at(theta_m: float, **groups: object) -> np.ndarray:
    plant = Plant(load_plant_params({"initial_motor_position_rad": theta_m, **groups}))
    return plant.y.copy()


@pytest.mark.parametrize("spring_model", ["power_law", "polynomial"])
@pytest.mark.parametrize("load_model", ["polynomial", "power_law", "none"])
def test_spring_torque_eq_4_6(spring_model: str, load_model: str) -> None:
    # gait locked, so theta_e = 0 and the load side is 0; then a played-back angle.
    for theta_m in (-3.0, 0.0, 5.0, 40.0):
        y = _output_at(theta_m, spring={"motor_side_model": spring_model}, load={"model": load_model},
                       gait={"mode": "locked"})
        x = LAMBDA * theta_m
        f_m = M.power_law_force_n(x, K_M, P_M) if spring_model == "power_law" else M.polynomial_force_n(x, *POLY_M)
        assert y[K.Y_TAU_S] == pytest.approx(_r(0.0) * f_m, rel=1e-14, abs=1e-300)
        assert y[K.Y_TAU_SE] == 0.0
    plant = Plant(load_plant_params({"initial_motor_position_rad": 20.0, "spring": {"motor_side_model": spring_model},
                                     "load": {"model": load_model, "deflection_limit_m": 1.0,
                                              "transmission_ratio": RATIO}}))
    result = run_open_loop(plant, np.zeros(600))
    th = result.column(K.Y_THETA_E)
    r = result.column(K.Y_R)
    x_m = LAMBDA * result.column(K.Y_THETA_M)
    f_m = np.array([M.power_law_force_n(x, K_M, P_M) if spring_model == "power_law" else
                    M.polynomial_force_n(x, *POLY_M) for x in x_m])
    if load_model == "polynomial":
        f_e = np.array([M.polynomial_force_n(x, *POLY_E) for x in RATIO * r * th])  # Eq. 4.2 / 4.8
    elif load_model == "power_law":
        f_e = np.array([M.power_law_force_n(x, K_E, P_E) for x in RATIO * r * th])  # Eq. 4.4
    else:
        f_e = np.zeros_like(th)
    np.testing.assert_allclose(result.column(K.Y_TAU_S), r * (f_m - f_e), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(result.column(K.Y_TAU_SE), r * f_e, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r, [_r(t) for t in th], rtol=1e-14)


def test_load_side_bound_holds_the_model_at_its_validity_limit() -> None:
    limit = 0.0025
    # Ratio 1: the full r * theta_e deflects the spring, so the default gait crosses the bound.
    plant = Plant(load_plant_params({"load": {"transmission_ratio": 1.0}}))
    result = run_open_loop(plant, np.zeros(1000))
    th, r, tau_se = result.column(K.Y_THETA_E), result.column(K.Y_R), result.column(K.Y_TAU_SE)
    held = (result.column(K.Y_FLAGS).astype(np.int64) & K.LIMIT_LOAD_MODEL_RANGE) != 0
    beyond = r * th > limit
    np.testing.assert_array_equal(held, beyond)
    assert beyond.any() and (~beyond).any()
    np.testing.assert_allclose(tau_se[beyond], r[beyond] * M.polynomial_force_n(limit, *POLY_E), rtol=1e-14)
    inside = ~beyond
    np.testing.assert_allclose(tau_se[inside], [ri * M.polynomial_force_n(ri * t, *POLY_E)
                                                for ri, t in zip(r[inside], th[inside], strict=True)], rtol=1e-14)
    # The unbounded, unscaled polynomial would give hundreds of Nm on the default gait.
    unscaled = {"load": {"deflection_limit_m": 1.0, "transmission_ratio": 1.0}}
    unbounded = run_open_loop(Plant(load_plant_params(unscaled)), np.zeros(1000))
    assert unbounded.column(K.Y_TAU_SE).max() > 300.0
    assert M.load_deflection_m(0.2, 0.1, 1.0, limit) == limit
    assert M.load_deflection_m(0.01, 0.1, 1.0, limit) == 0.1 * 0.01
    assert M.load_deflection_m(0.01, 0.1, 0.5, limit) == 0.5 * 0.1 * 0.01


def test_default_load_disturbance_is_realistic_and_follows_the_gait() -> None:
    """Defaults (ratio 0.19): a ~10 Nm peak (5-15 Nm), never held at the bound, smooth."""
    ratio = PlantParams().load.transmission_ratio
    result = run_open_loop(Plant(load_plant_params()), np.zeros(2000))
    th, r, tau_se = result.column(K.Y_THETA_E), result.column(K.Y_R), result.column(K.Y_TAU_SE)
    flags = result.column(K.Y_FLAGS).astype(np.int64)
    assert not np.any(flags & K.LIMIT_LOAD_MODEL_RANGE)
    x = ratio * r * th
    expected = np.where(x > 0.0, r * np.array([M.polynomial_force_n(v, *POLY_E) for v in x]), 0.0)
    np.testing.assert_allclose(tau_se, expected, rtol=1e-14, atol=1e-300)
    assert 9.0 <= tau_se.max() <= 11.0
    # Smooth: no jump between two cycles above 3 % of the peak (the clamp at ratio 1 jumps ~10 %).
    assert np.abs(np.diff(tau_se)).max() < 0.03 * tau_se.max()
    # Periodic with the stride (1 s = 1000 cycles).
    np.testing.assert_allclose(tau_se[1000:2000], tau_se[0:1000], atol=1e-9)


def test_motor_torque_eq_2_4_with_all_terms() -> None:
    mc, bc = 0.08, 2e-4
    plant = Plant(load_plant_params({"initial_motor_position_rad": 5.0,
                                     "motor": {"cable_mass_kg": mc, "damping_nm_s_rad": bc}}))
    rng = np.random.default_rng(11)
    result = run_open_loop(plant, np.repeat(rng.uniform(-60.0, 120.0, 40), 25))
    col = result.column
    acc, vel, r, dde = col(K.Y_ACCEL), col(K.Y_DTHETA_M), col(K.Y_R), col(K.Y_DDTHETA_E)
    f_s = (col(K.Y_TAU_SM) - col(K.Y_TAU_SE)) / r
    f_f = np.array([M.friction_force_n(LAMBDA * v, 30.0, 29.0, 14.15, 0.54) for v in vel])  # Eq. B.3 / B.9
    expected = 1.4e-4 * acc + bc * vel + LAMBDA * (mc * (LAMBDA * acc - r * dde) + f_s + mc * 9.81 + f_f)
    np.testing.assert_allclose(col(K.Y_TAU_M), expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(col(K.Y_FRICTION), f_f, rtol=1e-14)
    assert np.any(f_f > 0) and np.any(f_f < 0)


def test_spring_torques_for_recorded_angles_equal_the_plant() -> None:
    """kernel.spring_torques_nm (identification replays recorded angles through it) is the plant's
    own Eq. 4.6: equal to the simulated loadcell torque bit for bit, slack and loaded cable alike."""
    params = load_plant_params({"initial_motor_position_rad": 20.0, "load": {"transmission_ratio": RATIO}})
    result = run_open_loop(Plant(params), np.repeat([-100.0, -100.0, 60.0, 60.0, 0.0, -40.0, 40.0, 10.0], 100))
    theta_m, theta_e = result.column(K.Y_THETA_M), result.column(K.Y_THETA_E)
    assert theta_m.min() < 0.0 < theta_m.max()
    replayed = K.spring_torques_nm(theta_m.copy(), theta_e.copy(), Plant(params).data.p)
    np.testing.assert_array_equal(replayed, result.column(K.Y_TAU_S))
