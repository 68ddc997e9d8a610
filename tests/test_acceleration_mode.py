"""motor.acceleration_limit_mode: the motion's acceleration limited, or Eq. 3.11 read literally."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from jlo_model.params import PlantParams, load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant, state_space


def _velocity_step(mode: str, u0: float, n: int) -> np.ndarray:
    plant = Plant(load_plant_params({"configuration": "disconnected", "motor": {"acceleration_limit_mode": mode}}))
    return np.array([plant.y[K.Y_DTHETA_M]] + [plant.step(u0).y[K.Y_DTHETA_M] for _ in range(n)])


def test_default_is_motion() -> None:
    assert PlantParams().motor.acceleration_limit_mode == "motion"
    assert Plant(PlantParams()).data.p[K.P_ACC_MODE] == 0.0


def test_command_derivative_is_eq_3_11_with_a_rate_limited_numerator_path() -> None:
    """theta''' = sat(d/dt u) + a0 u - a1 theta'' - a0 theta' (Eq. 3.11): the s-term of the numerator
    sees the command rate-limited to a_max, the a0 term the command itself. The ramp of the rate-
    limited copy ends on a sub-step boundary, so scipy's lsim (linear between samples) is exact."""
    pp = load_plant_params({"configuration": "disconnected",
                            "motor": {"acceleration_limit_mode": "command_derivative"}})
    m = pp.motor
    dt_sub = 1.0 / pp.physics_rate_hz
    ramp_steps = 10
    u0 = ramp_steps * m.acceleration_limit_rad_s2 * dt_sub  # ~62 rad/s: far from the velocity limit
    n = 30
    got = _velocity_step("command_derivative", u0, n)
    a, b = state_space(pp)
    b_rate = np.zeros(4)
    b_rate[1] = b[1]  # the numerator's s-term enters x1' (observer canonical form)
    t = np.arange(n * pp.substeps + 1) * dt_sub
    u_rate = np.minimum(t / dt_sub, ramp_steps) * m.acceleration_limit_rad_s2 * dt_sub
    sys = scipy.signal.StateSpace(a, np.column_stack([b_rate, b - b_rate]), np.eye(4), np.zeros((4, 2)))
    _, _, x = scipy.signal.lsim(sys, np.column_stack([u_rate, np.full(t.size, u0)]), t)
    expected = x[::pp.substeps, 1]
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-9 * u0)
    # ... and the rate limit acted, if little: the saturated term has the coefficient 1 against the
    # other command term's a0 = 3.993e5 (Eq. 3.11), so read literally it limits next to nothing.
    _, _, free = scipy.signal.lsim(scipy.signal.StateSpace(a, b[:, None], np.eye(4), np.zeros((4, 1))),
                                   np.full(t.size, u0), t)
    assert 1e-4 * u0 < np.max(np.abs(free[::pp.substeps, 1] - got)) < 1e-2 * u0


@pytest.mark.parametrize("mode, plateau", [("motion", True), ("command_derivative", False)])
def test_only_the_motion_reading_shows_the_measured_slew_rate(mode: str, plateau: bool) -> None:
    """Why ``motion`` is the default: Sec. 3.2 measured 24678 rad/s^2 as the 10-50 % slope of 2000-7000
    rpm steps (Figs. 3.3, 3.4); read literally, Eq. 3.11 gives a 2000 rpm step a slope far above it."""
    u0 = 2000 * 2 * np.pi / 60
    v = _velocity_step(mode, u0, 60)
    t = np.arange(v.size) * 1e-3
    t10, t50 = np.interp([0.1 * u0, 0.5 * u0], v[: np.argmax(v >= 0.6 * u0) + 1], t[: np.argmax(v >= 0.6 * u0) + 1])
    slope = 0.4 * u0 / (t50 - t10)
    a_max = PlantParams().motor.acceleration_limit_rad_s2
    if plateau:
        assert slope == pytest.approx(a_max, rel=0.02)
    else:
        assert slope > 1.5 * a_max
