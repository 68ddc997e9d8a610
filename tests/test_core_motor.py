"""Plant core, motor: Eq. 3.4 / 3.5 against scipy, the limits of Sec. 3.2 / 5.2, Eq. 2.4 / 2.7."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as sg
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant, transfer_function

from jlo_msgs_py import topics

A_MAX = 24678.0  # Sec. 3.2
V_MAX = 628.0  # Ch. 3 / Sec. 5.2
RPM = 2.0 * math.pi / 60.0
UNLIMITED = {"acceleration_limit_rad_s2": 1e12, "velocity_limit_rad_s": 1e9}


def _plant(**groups: object) -> Plant:
    return Plant(load_plant_params(groups))


def _crossing(t: np.ndarray, v: np.ndarray, level: float) -> float:
    """First time v reaches level, linearly interpolated between samples."""
    i = int(np.argmax(v >= level))
    return t[i - 1] + (level - v[i - 1]) / (v[i] - v[i - 1]) * (t[i] - t[i - 1])


def _bits(result, bit: int) -> np.ndarray:
    return (result.column(K.Y_FLAGS).astype(np.int64) & bit) != 0


@pytest.mark.parametrize("model", ["second_order", "third_order"])
def test_unconstrained_motor_matches_lsim_of_the_transfer_function(model: str) -> None:
    params = load_plant_params({"configuration": "disconnected", "motor": {"model": model, **UNLIMITED}})
    plant = Plant(params)
    rng = np.random.default_rng(7)
    n = 400
    u = np.repeat(rng.uniform(-150.0, 150.0, n // 25), 25)  # 1 kHz commands, held (ZOH)
    result = run_open_loop(plant, u)
    num, den = transfer_function(params)
    dt = 1.0 / params.physics_rate_hz
    t = np.arange(4 * n) * dt
    u_fine = np.repeat(u, params.substeps)
    _, v_ref, _ = sg.lsim((num, den), u_fine, t, interp=False)
    _, pos_ref, _ = sg.lsim((num, np.polymul(den, [1.0, 0.0])), u_fine, t, interp=False)
    v = result.column(K.Y_DTHETA_M)[:n]
    pos = result.column(K.Y_THETA_M)[:n]
    np.testing.assert_allclose(v, v_ref[:: params.substeps], rtol=0, atol=1e-9 * np.max(np.abs(v_ref)))
    np.testing.assert_allclose(pos, pos_ref[:: params.substeps], rtol=0, atol=1e-9 * np.max(np.abs(pos_ref)))
    assert not _bits(result, K.LIMIT_ACCELERATION | K.LIMIT_VELOCITY | K.LIMIT_POSITION).any()


def test_transfer_functions_have_unit_dc_gain_and_identified_coefficients() -> None:
    num, den = transfer_function(load_plant_params())
    np.testing.assert_array_equal(num, [1.0, 3.993e5])  # Sec. 3.2
    np.testing.assert_array_equal(den, [1.0, 666.9, 3.993e5])
    num3, den3 = transfer_function(load_plant_params({"motor": {"model": "third_order"}}))
    assert len(den3) == 4 and len(num3) == 3  # relative degree 1 (Sec. 3.3)
    assert num3[-1] / den3[-1] == pytest.approx(1.0, rel=1e-15)
    # Eq. 3.5 tends to Eq. 3.4 for a fast pole
    num_big, den_big = transfer_function(load_plant_params({"motor": {"model": "third_order",
                                                                      "third_order_pole_rad_s": 1e7}}))
    w = np.logspace(0, 3, 20)
    _, h2 = sg.freqs(num, den, w)
    _, h3 = sg.freqs(num_big, den_big, w)
    np.testing.assert_allclose(h3, h2, rtol=1e-3)


@pytest.mark.parametrize("model", ["second_order", "third_order"])
def test_step_under_acceleration_limit_has_10_to_50_percent_slope_equal_to_the_limit(model: str) -> None:
    # Sec. 3.2: the acceleration is the 10-50 % slope of the step response; it plateaus above
    # ~2000 rpm (Fig. 3.4). 4 kHz output = every physics sub-step.
    for rpm in (2000.0, 5000.0):
        plant = _plant(configuration="disconnected", control_rate_hz=4000.0, motor={"model": model})
        u = rpm * RPM
        result = run_open_loop(plant, np.full(600, u))
        v, t = result.column(K.Y_DTHETA_M), result.t_s

        slope = 0.4 * u / (_crossing(t, v, 0.5 * u) - _crossing(t, v, 0.1 * u))
        assert slope == pytest.approx(A_MAX, rel=1e-9)
        assert np.all(np.abs(np.diff(v)) <= A_MAX * 2.5e-4 * (1 + 1e-9))
        assert np.all(np.abs(result.column(K.Y_ACCEL)) <= A_MAX)
        assert _bits(result, K.LIMIT_ACCELERATION).any()
        assert v[-1] == pytest.approx(u, rel=1e-9)  # no wind-up: it settles on the command
    # A small step stays below the limit: no flag, and its slope is lower.
    plant = _plant(configuration="disconnected", control_rate_hz=4000.0)
    small = run_open_loop(plant, np.full(600, 100.0 * RPM))
    assert not _bits(small, K.LIMIT_ACCELERATION).any()
    assert np.max(np.abs(small.column(K.Y_ACCEL))) < A_MAX


@pytest.mark.parametrize("model", ["second_order", "third_order"])
def test_velocity_limit_holds_without_windup(model: str) -> None:
    plant = _plant(configuration="disconnected", motor={"model": model})
    u = np.r_[np.full(400, 1000.0), np.full(200, 300.0), np.full(200, -1000.0)]
    result = run_open_loop(plant, u)
    v = result.column(K.Y_DTHETA_M)
    assert np.max(np.abs(v)) == V_MAX
    assert np.all(v[300:401] == V_MAX) and np.all(v[750:] == -V_MAX)
    assert _bits(result, K.LIMIT_VELOCITY)[300:401].all()
    # Tracking anti-windup: the drive leaves the limit in the first cycle after the command
    # drops, and settles on the new command as from rest.
    assert v[402] < V_MAX
    assert abs(v[550] - 300.0) < 1e-6
    assert np.all(np.abs(np.diff(v)) <= A_MAX * 1e-3 * (1 + 1e-9))


def test_velocity_limit_position_is_consistent_with_velocity() -> None:
    plant = _plant(configuration="disconnected")
    result = run_open_loop(plant, np.full(300, 2000.0))
    pos, v = result.column(K.Y_THETA_M), result.column(K.Y_DTHETA_M)
    # at the limit the position advances by exactly v_max * T per cycle
    np.testing.assert_allclose(np.diff(pos[200:]), V_MAX * 1e-3, rtol=1e-12)
    assert np.all(v[200:] == V_MAX)


@pytest.mark.parametrize("model", ["second_order", "third_order"])
def test_endstops_hold_and_release(model: str) -> None:
    plant = _plant(motor={"model": model})
    u = np.r_[np.full(700, 300.0), np.full(50, -300.0), np.full(1000, -300.0)]
    result = run_open_loop(plant, u)
    pos, v = result.column(K.Y_THETA_M_TRUE), result.column(K.Y_DTHETA_M)
    assert pos.max() == 90.0 and pos.min() == -40.0
    at_max = pos == 90.0
    assert at_max[500:701].all() and np.all(v[500:701] == 0.0)
    assert _bits(result, K.LIMIT_POSITION)[500:701].all()
    assert pos[702] < 90.0  # leaves the stop at once: nothing wound up while pressing into it
    assert np.all(pos[1500:] == -40.0) and np.all(v[1500:] == 0.0)


def test_disconnected_has_no_endstops_no_spring_no_friction() -> None:
    plant = _plant(configuration="disconnected", motor={"damping_nm_s_rad": 1e-4})
    result = run_open_loop(plant, np.full(1000, 300.0))
    pos = result.column(K.Y_THETA_M)
    assert pos[-1] > 250.0  # far past the 90 rad endstop
    assert not _bits(result, K.LIMIT_POSITION).any()
    for col in (K.Y_TAU_S, K.Y_TAU_SM, K.Y_TAU_SE, K.Y_FRICTION):
        assert np.all(result.column(col) == 0.0)
    expected = 1.4e-4 * result.column(K.Y_ACCEL) + 1e-4 * result.column(K.Y_DTHETA_M)  # Eq. 2.4, screw off
    np.testing.assert_allclose(result.column(K.Y_TAU_M), expected, rtol=1e-15, atol=1e-15)


def test_current_is_torque_over_torque_constant() -> None:
    plant = _plant()
    result = run_open_loop(plant, np.r_[np.full(100, 50.0), np.full(100, -20.0)])
    np.testing.assert_allclose(result.column(K.Y_CURRENT), result.column(K.Y_TAU_M) / 0.40, rtol=1e-15)  # Eq. 2.7


def test_torque_limit_flag() -> None:
    # An acceleration-limited step needs I_c * 24678 = 3.45 Nm > 2.85 Nm (Ch. 7): flagged.
    plant = _plant()
    result = run_open_loop(plant, np.full(50, 2000.0 * RPM))
    torque_over = np.abs(result.column(K.Y_TAU_M)) > 2.85
    flagged = _bits(result, K.LIMIT_TORQUE)
    assert torque_over.any() and np.all(flagged[torque_over])
    # A slow ramp stays under the limit: no flag.
    quiet = run_open_loop(_plant(), np.linspace(0.0, 20.0, 200))
    assert not _bits(quiet, K.LIMIT_TORQUE).any()


def test_substep_limit_flags_equal_those_of_a_4khz_cycle() -> None:
    # The 1 kHz cycle ORs the limit bits of its four sub-steps; the torque check is skipped only
    # where it provably cannot fire. The same physics output at 4 kHz shows every sub-step.
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-400.0, 400.0, 60), 25)
    slow = run_open_loop(_plant(), u)
    fast = run_open_loop(_plant(control_rate_hz=4000.0), np.repeat(u, 4))
    motor_bits = K.LIMIT_ACCELERATION | K.LIMIT_VELOCITY | K.LIMIT_POSITION | K.LIMIT_TORQUE
    f_fast = fast.column(K.Y_FLAGS).astype(np.int64)[1:].reshape(-1, 4)
    f_slow = slow.column(K.Y_FLAGS).astype(np.int64)[1:]
    expected = np.bitwise_or.reduce(f_fast, axis=1) & motor_bits
    np.testing.assert_array_equal(f_slow & motor_bits, expected)
    assert (f_slow & K.LIMIT_TORQUE).any() and (f_slow & K.LIMIT_ACCELERATION).any()
    np.testing.assert_array_equal(slow.column(K.Y_DTHETA_M), fast.column(K.Y_DTHETA_M)[::4])


def test_torque_margin_bounds_everything_but_inertia() -> None:
    plant = _plant(motor={"cable_mass_kg": 0.05, "damping_nm_s_rad": 1e-4})
    margin = plant.data.p[K.P_TORQUE_MARGIN]
    rng = np.random.default_rng(5)
    result = run_open_loop(plant, np.repeat(rng.uniform(-700.0, 700.0, 200), 20))
    rest = np.abs(result.column(K.Y_TAU_M) - 1.4e-4 * result.column(K.Y_ACCEL))
    assert rest.max() <= margin


def test_limit_bits_are_the_topic_contract() -> None:
    assert (K.LIMIT_ACCELERATION, K.LIMIT_VELOCITY, K.LIMIT_POSITION, K.LIMIT_TORQUE, K.LIMIT_LOAD_MODEL_RANGE) == (
        topics.LIMIT_ACCELERATION, topics.LIMIT_VELOCITY, topics.LIMIT_POSITION, topics.LIMIT_TORQUE,
        topics.LIMIT_LOAD_MODEL_RANGE)


def test_zoh_over_the_cycle_physics_rate_choice() -> None:
    # 1 kHz physics (1 sub-step) and 4 kHz physics give the same linear response (exact ZOH).
    u = np.r_[np.full(50, 10.0), np.full(50, -5.0)]
    a = run_open_loop(_plant(configuration="disconnected", physics_rate_hz=1000.0), u)
    b = run_open_loop(_plant(configuration="disconnected", physics_rate_hz=4000.0), u)
    np.testing.assert_allclose(a.column(K.Y_DTHETA_M), b.column(K.Y_DTHETA_M), rtol=0, atol=1e-10)
