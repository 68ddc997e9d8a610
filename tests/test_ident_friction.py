"""Static LuGre friction map identification (appendix B) on plant-core data."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_ident.core import excitation as ex
from jlo_ident.core import friction as F
from jlo_ident.errors import DataError
from jlo_ident.offline import plant_for, simulate_run
from jlo_model.models import friction_force_n

# A Stribeck velocity inside the cable velocities of Sec. B.1's 0.1-10 rad/s (lambda * 0.1 .. 10 =
# 0.08 .. 8 mm/s); the thesis's v0 = 0.54 m/s lies far above them (see test_default_map_...).
TRUE = {"alpha0_n": 20.0, "alpha1_n": 15.0, "alpha2_n_s_m": 40.0, "stribeck_velocity_m_s": 0.002}
EXC = ex.friction_velocities(max_leg_s=2.0)


def identify(*sources):
    params = plant_for(EXC, *sources)
    run = simulate_run(EXC, *sources)
    g = params.geometry
    return F.identify_friction(run.command, run.dtheta_m, run.theta_e, run.tau_m, run.tau_s, run.sample_rate_hz,
                               params.motor.screw_ratio_m_rad, (g.a_m, g.b_m, g.alpha_rad, g.beta_rad)), run


def test_map_matches_the_plants_model_function():
    v = np.linspace(-0.01, 0.01, 41)
    ours = F.friction_map(v, 30.0, 29.0, 14.15, 0.54)
    theirs = [friction_force_n(x, 30.0, 29.0, 14.15, 0.54) for x in v]
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)


def test_friction_parameters_recovered():
    ident, _ = identify({"friction": TRUE})
    res = ident.result
    assert res.success and res.name == "friction.static_lugre"
    for key, value in TRUE.items():
        assert res.params[key] == pytest.approx(value, rel=0.02), key
    assert len(res.folds) == 5 and res.mean_validation_nrmse < 1e-4
    assert not res.warnings


def test_friction_with_sensor_noise():
    ident, _ = identify({"friction": TRUE, "sensors": {"enabled": True, "seed": 3, "loadcell_noise_std_nm": 0.05}})
    p = ident.result.params
    # stated tolerance with 0.05 Nm loadcell noise (0.5 N on F_s): Coulomb + Stribeck within 2 %,
    # the viscous term (0.3 N over the whole velocity range) within 25 %
    assert p["alpha0_n"] + p["alpha1_n"] == pytest.approx(35.0, rel=0.02)
    assert p["alpha0_n"] == pytest.approx(20.0, rel=0.05)
    assert p["stribeck_velocity_m_s"] == pytest.approx(0.002, rel=0.1)
    assert p["alpha2_n_s_m"] == pytest.approx(40.0, rel=0.25)


def test_default_map_warns_that_v0_is_not_identifiable():
    ident, _ = identify()
    res = ident.result
    assert res.params["alpha0_n"] + res.params["alpha1_n"] == pytest.approx(59.0, rel=1e-3)
    assert res.params["alpha2_n_s_m"] == pytest.approx(14.15, rel=0.02)
    assert any("not identifiable" in w for w in res.warnings)


def test_thesis_bounds_hold():
    ident, _ = identify({"friction": TRUE})
    x = np.array([ident.result.params[k] for k in ("alpha0_n", "alpha1_n", "alpha2_n_s_m",
                                                   "stribeck_velocity_m_s")])
    assert np.all(x >= F.LOWER) and np.all(x <= F.UPPER)
    assert F.UPPER.tolist() == [100.0, 100.0, 100.0, 1.0]  # Sec. B.1


def test_refusals():
    _, run = identify({"friction": TRUE})
    lam, geo = 7.96e-4, (0.1, 0.35, 1.7, 0.17)
    args = (run.dtheta_m, run.theta_e, run.tau_m, run.tau_s, 1000.0, lam, geo)
    with pytest.raises(DataError, match="no excitation: no constant nonzero velocity"):
        F.identify_friction(np.zeros_like(run.command), *args)
    first_leg = EXC.segments_of("constant")[0]
    part = run.slice(0, first_leg.stop)  # the bag ends after the first, outward leg
    with pytest.raises(DataError, match="both directions"):
        F.identify_friction(part.command, part.dtheta_m, part.theta_e, part.tau_m, part.tau_s, 1000.0, lam, geo)
    bad = run.tau_m.copy()
    bad[100] = np.inf
    with pytest.raises(DataError, match="motor torque tau_m contains"):
        F.identify_friction(run.command, run.dtheta_m, run.theta_e, bad, run.tau_s, 1000.0, lam, geo)
