"""Stiffness identification (Chapter 4) on data of the plant core with known, non-default models."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_ident.core import excitation as ex
from jlo_ident.core import stiffness as S
from jlo_ident.errors import DataError
from jlo_ident.offline import plant_for, simulate_run

K_M, P_M = 6.0e4, 1.75  # motor side power law (defaults 4.9039e4, 1.6274)
# load side power law, transmission ratio and validity bound (defaults: polynomial, 0.19, 2.5 mm)
K_E, P_E, RATIO, XMAX = 2.0e6, 1.8, 0.3, 0.002
MOTOR_SIDE = {"spring": {"power_law_k": K_M, "power_law_p": P_M}}
LOAD_SIDE = {"load": {"model": "power_law", "power_law_k": K_E, "power_law_p": P_E, "transmission_ratio": RATIO,
                      "deflection_limit_m": XMAX}}
NOISE = {"sensors": {"enabled": True, "seed": 7, "loadcell_noise_std_nm": 0.05, "loadcell_offset_nm": 0.2,
                     "motor_encoder_counts_per_rev": 4096}}
SHORT_STIFFNESS = ex.motor_side_stiffness(sine_amplitudes_rad_s=(5.0,), constant_velocities_rad_s=(5.0, 10.0),
                                          travel_rad=45.0)


def geometry(params):
    g = params.geometry
    return (g.a_m, g.b_m, g.alpha_rad, g.beta_rad)


def motor_side(*sources):
    params = plant_for(SHORT_STIFFNESS, *sources)
    run = simulate_run(SHORT_STIFFNESS, *sources)
    return S.identify_motor_side(run.theta_m, run.theta_e, run.tau_s, run.sample_rate_hz,
                                 params.motor.screw_ratio_m_rad, geometry(params))


@pytest.fixture(scope="module")
def motor_power_law():
    return motor_side(MOTOR_SIDE)


def test_motor_side_power_law_recovered(motor_power_law):
    pl = motor_power_law.power_law
    assert pl.success
    assert pl.params["power_law_k"] == pytest.approx(K_M, rel=0.05)  # brief: within 5 %
    assert pl.params["power_law_p"] == pytest.approx(P_M, rel=0.05)
    assert pl.params["power_law_k"] == pytest.approx(K_M, rel=0.005)  # what noise-free data give
    assert pl.params["power_law_p"] == pytest.approx(P_M, rel=1e-4)
    assert len(pl.folds) == 5 and all(f.validation_nrmse < 1e-4 for f in pl.folds)
    assert "fold" in pl.message and pl.name == "spring.power_law"


def test_motor_side_polynomial_fits_a_power_law(motor_power_law):
    poly = motor_power_law.polynomial
    assert poly.success and len(poly.params["polynomial_k"]) == 5
    assert poly.mean_estimation_nrmse < 0.03 and poly.mean_validation_nrmse < 0.03  # brief: NRMSE < 0.03


def test_motor_side_polynomial_recovered_from_a_polynomial_plant():
    k = (2.0e3, 1.0e5, 5.0e6, 1.0e8, 1.0e9)
    res = motor_side({"spring": {"motor_side_model": "polynomial", "polynomial_k": list(k)}})
    got = res.polynomial.params["polynomial_k"]
    assert res.polynomial.fit_error < 1e-6
    # the low-order terms carry the force over 0..36 mm and are well determined
    assert got[0] == pytest.approx(k[0], rel=0.02) and got[1] == pytest.approx(k[1], rel=0.02)


def test_motor_side_with_sensor_noise_and_offset():
    res = motor_side(MOTOR_SIDE, NOISE)
    pl = res.power_law
    # stated tolerance with 0.05 Nm loadcell noise, a 0.2 Nm offset and a 4096-count encoder: 2 %
    assert pl.params["power_law_k"] == pytest.approx(K_M, rel=0.02)
    assert pl.params["power_law_p"] == pytest.approx(P_M, rel=0.02)
    assert res.data.offset_nm == pytest.approx(0.2, abs=0.02)  # re-zeroed on the slack samples
    assert res.polynomial.mean_validation_nrmse < 0.03


_LOAD_RUNS: dict = {}


def load_side(*sources, flags=True, limit=None, ratio=None):
    """Fit the load side of a 40 s walk; ``ratio`` overrides the transmission ratio the fit assumes
    (default: the plant's, as ``identify`` takes it from the base parameters)."""
    exc = ex.load_side(40.0)
    key = repr(sources)
    if key not in _LOAD_RUNS:
        _LOAD_RUNS[key] = (plant_for(exc, *sources), simulate_run(exc, *sources))
    params, run = _LOAD_RUNS[key]
    exclude = (run.limit_flags & 16) != 0 if flags else None
    c = params.load.transmission_ratio if ratio is None else ratio
    return S.identify_load_side(run.theta_m, run.theta_e, run.tau_s, run.sample_rate_hz, geometry(params),
                                transmission_ratio=c, exclude=exclude, deflection_limit_m=limit, discard_s=10.0)


def test_load_side_power_law_recovered_inside_the_validity_bound():
    res = load_side(LOAD_SIDE)
    pl = res.power_law
    assert pl.params["power_law_k"] == pytest.approx(K_E, rel=0.05)
    assert pl.params["power_law_p"] == pytest.approx(P_E, rel=0.05)
    assert pl.params["power_law_k"] == pytest.approx(K_E, rel=0.01)
    assert res.data.excluded_samples > 0  # the plant's bound was hit, and those samples left out
    assert float(np.max(res.data.deflection_m)) <= XMAX
    assert res.polynomial.mean_validation_nrmse < 0.03
    # the same from the bound alone (hardware bags have no limit bits)
    by_limit = load_side(LOAD_SIDE, flags=False, limit=XMAX)
    assert by_limit.power_law.params["power_law_p"] == pytest.approx(P_E, rel=0.01)
    assert "validity bound" in by_limit.power_law.message
    assert "transmission_ratio" in by_limit.power_law.message


def test_load_side_ratio_is_not_identifiable_and_comes_from_the_base():
    # F(c x) = k c^p x^p: a wrong ratio fits the data just as well with k scaled by (c_true/c)^p
    wrong = 0.5
    res = load_side(LOAD_SIDE, ratio=wrong)
    pl = res.power_law
    assert pl.params["power_law_p"] == pytest.approx(P_E, rel=0.01)
    assert pl.params["power_law_k"] == pytest.approx(K_E * (RATIO / wrong) ** P_E, rel=0.02)
    assert pl.fit_error < 1e-3
    assert pl.details["transmission_ratio"] == wrong
    with pytest.raises(DataError, match="transmission_ratio"):
        load_side(LOAD_SIDE, ratio=0.0)


def test_load_side_with_sensor_noise():
    pl = load_side(LOAD_SIDE, NOISE).power_law
    # stated tolerance (0.05 Nm noise on a ~2 Nm load torque): k within 10 %, p within 3 %
    assert pl.params["power_law_k"] == pytest.approx(K_E, rel=0.10)
    assert pl.params["power_law_p"] == pytest.approx(P_E, rel=0.03)


def test_default_load_polynomial_is_fitted_within_its_bound():
    res = load_side()  # the thesis's Eq. 4.8 polynomial with the plant's 2.5 mm bound
    assert res.polynomial.mean_estimation_nrmse < 0.03
    assert res.polynomial.mean_validation_nrmse < 0.03


def test_clamped_load_model_is_refused_as_saturated():
    with pytest.raises(DataError, match="saturated"):
        load_side(LOAD_SIDE, flags=False)


def test_refusals():
    n = 5000
    geo = (0.1, 0.35, 1.7, 0.17)
    ramp = np.linspace(0, 40, n)
    with pytest.raises(DataError, match="NaN"):
        S.identify_motor_side(np.where(np.arange(n) == 7, np.nan, ramp), np.zeros(n), ramp, 1000.0, 8e-4, geo)
    with pytest.raises(DataError, match="no excitation in motor position"):
        S.identify_motor_side(np.full(n, 3.0), np.zeros(n), np.ones(n), 1000.0, 8e-4, geo)
    with pytest.raises(DataError, match="no excitation in spring torque"):
        S.identify_motor_side(ramp, np.zeros(n), np.zeros(n), 1000.0, 8e-4, geo)
    with pytest.raises(DataError, match="too short"):
        S.identify_motor_side(ramp[:50], np.zeros(50), ramp[:50], 1000.0, 8e-4, geo)
    with pytest.raises(DataError, match="cable never pulls"):
        S.identify_motor_side(-ramp - 1, np.zeros(n), np.sin(ramp), 1000.0, 8e-4, geo)
    gait = 0.1 * np.sin(np.linspace(0, 60, 30000))
    with pytest.raises(DataError, match="motor was not held"):
        S.identify_load_side(np.linspace(0, 5, 30000), gait, gait, 1000.0, geo, transmission_ratio=0.19)
    with pytest.raises(DataError, match="too short"):
        S.identify_load_side(np.zeros(15000), gait[:15000], gait[:15000], 1000.0, geo, transmission_ratio=0.19)


def test_power_law_at_its_optimizer_bound_is_no_success():
    """A stiffer law than Sec. 4.2's box holds (p = 6 > 5): the fit ends at the bound and
    is not a success (a walking bag gave k = 1.93e9 at the 2e9 bound, reported as success)."""
    n = 5000
    geo = (0.1, 0.35, 1.7, 0.17)
    lam = 8e-4
    theta_m = np.linspace(0.0, 50.0, n)
    r = S.moment_arm_array(np.zeros(n), *geo)
    tau = r * 2.5e10 * (lam * theta_m) ** 6.0
    res = S.identify_motor_side(theta_m, np.zeros(n), tau, 1000.0, lam, geo)
    assert not res.power_law.success and "optimizer bound" in res.power_law.message
    assert res.power_law.failed and res.polynomial.success
