"""identify on bags without the simulator-only /jlo/plant/internals (what a hardware bridge records).

The same offline runs of a plant with known parameters, written twice as real MCAP bags: once as a
lock-step recording of our plant holds them (with /jlo/plant/internals and its load-model-range
bit) and once without that topic, as from hardware. Without the bit, the load side's validity
range comes from the measured signals (jlo_ident.core.stiffness.load_force_plateau); the fits
must agree with those of the bags with the bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_ident.bagwrite import experiment_marker, write_run_bag
from jlo_ident.core import excitation as ex
from jlo_ident.core.stiffness import identify_load_side, load_force_plateau
from jlo_ident.errors import DataError
from jlo_ident.identify import geometry_of
from jlo_ident.offline import simulate
from jlo_ident.params_io import plant_params_from
from jlo_ident.rundata import load_run
from jlo_sim.core.plant import DEFAULT_PARAMS_FILE
from test_ident_roundtrip import NOISE, plant_file

from jlo_ident import identify_main
from jlo_msgs_py import topics

EXPERIMENTS = {
    "motor": ex.motor_steps(),
    "stiffness": ex.motor_side_stiffness(sine_amplitudes_rad_s=(5.0,), constant_velocities_rad_s=(5.0, 10.0),
                                         travel_rad=45.0),
    "load": ex.load_side(40.0),
}


@pytest.fixture(scope="module", params=["noise_free", "sensor_noise"])
def both(request, tmp_path_factory):
    """(params identified from the bags with internals, from the bags without, the load bag without)."""
    root = tmp_path_factory.mktemp(request.param)
    pfile = plant_file(root / "plant.yaml", *([NOISE] if request.param == "sensor_noise" else []))
    out = {}
    for with_internals in (True, False):
        tag = "sim" if with_internals else "hw"
        bags = []
        for name, exc in EXPERIMENTS.items():
            params, res = simulate(exc, pfile)
            period = params.control_period_ns
            bags.append(str(write_run_bag(root / f"{tag}_{name}", res.outputs, res.commands, period,
                                          marker=experiment_marker(exc, 0, period), internals=with_internals)))
        code = identify_main.main([*bags, "-o", str(root / f"out_{tag}"), "--base-params", str(pfile), "-q",
                                   "--no-report"])
        assert code == 0
        out[tag] = plant_params_from(DEFAULT_PARAMS_FILE, root / f"out_{tag}" / "identified.yaml")
    return out["sim"], out["hw"], root / "hw_load", pfile


def test_bags_without_internals_give_the_same_models(both) -> None:
    sim, hw, load_bag, _ = both
    assert math.sqrt(hw.motor.tf_a0_per_s2) == pytest.approx(math.sqrt(sim.motor.tf_a0_per_s2), rel=0.02)  # omega_n
    assert hw.motor.damping_ratio == pytest.approx(sim.motor.damping_ratio, rel=0.02)  # zeta
    assert hw.motor.acceleration_limit_rad_s2 == pytest.approx(sim.motor.acceleration_limit_rad_s2, rel=0.02)
    for grp in ("spring", "load"):
        a, b = getattr(sim, grp), getattr(hw, grp)
        assert b.power_law_k == pytest.approx(a.power_law_k, rel=0.02), grp
        assert b.power_law_p == pytest.approx(a.power_law_p, rel=0.02), grp
    # the load polynomial's force over the fitted range (its coefficients are ill-conditioned)
    x = np.linspace(0.2, 1.0, 9) * sim.load.deflection_limit_m
    force = [np.polynomial.polynomial.polyval(x, [0.0, *p.load.polynomial_k]) for p in (sim, hw)]
    assert np.allclose(force[1], force[0], rtol=0.02), force


def test_the_plateau_rule_is_what_keeps_the_load_fit_without_internals(both) -> None:
    _, _, load_bag, pfile = both
    run = load_run(load_bag)
    assert run.limit_flags is None and topics.PLANT_INTERNALS in topics.SIM_ONLY
    base = plant_params_from(pfile)
    geo = geometry_of(base)
    c = base.load.transmission_ratio
    mask, onset = load_force_plateau(run.theta_e, run.tau_s, run.sample_rate_hz, geo, c)
    # the plant holds its load model beyond load.deflection_limit_m (2 mm): the rule finds that
    # bound within a bin (2 % of the deflection range) from the measured angle and torque alone
    assert onset is not None and onset == pytest.approx(base.load.deflection_limit_m, rel=0.05)
    assert mask.any()
    with pytest.raises(DataError, match="saturated"):  # without it, the plateau is refused
        identify_load_side(run.theta_m, run.theta_e, run.tau_s, run.sample_rate_hz, geo, transmission_ratio=c)
    # a spring without a bound has no plateau: nothing is left out
    x = np.linspace(0.0, 1.0, 20000)
    theta = 0.3 * np.sin(2 * np.pi * 3 * x)
    from jlo_ident.core.stiffness import moment_arm_array

    r = moment_arm_array(np.ascontiguousarray(theta), *geo)
    xd = np.maximum(c * r * theta, 0.0)
    tau = -r * 2.0e6 * xd ** 1.8
    none, at = load_force_plateau(theta, tau, 1000.0, geo, c)
    assert at is None and not none.any()
