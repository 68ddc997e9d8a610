"""The online fit of the wearer's transmission ratio (feedback_linearizing.py, point 6) and the
preview planner's wearer plans between the pulses (preview.py): a wearer the model does not match
is found from the loadcell and the motor encoder, an exact model stays exact, the fit stays within
its range under a spring-model error, and the planner plans for the wearer only when asked."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_controller.core import create, make_reference, simulate
from jlo_controller.core.preview import horizon_values
from jlo_model.params import load_plant_params
from jlo_sim.core.plant import Plant

PULSES = {"shape": "trapezoid_pulses", "pulses": {"peak_nm": 10.0, "duration_s": 0.1, "period_s": 0.975,
                                                    "rise_time_s": 0.02, "fall_time_s": 0.02,
                                                    "first_pulse_start_s": 0.5}}
REALISTIC = {"enabled": True, "seed": 3, "loadcell_noise_std_nm": 0.05, "motor_encoder_counts_per_rev": 8192,
             "ankle_encoder_counts_per_rev": 4096}


def _fit(plant_ratio: float, n: int, sensors: dict | None = None, **params: object) -> float:
    pp = load_plant_params({"load": {"transmission_ratio": plant_ratio}, "sensors": sensors or {}})
    ctrl = create("feedback_linearizing", {"feedforward": True, **params})
    simulate(Plant(pp), ctrl, make_reference(PULSES), n)
    return ctrl.wearer_ratio


def test_the_fit_finds_a_heavier_wearer_and_an_exact_model_stays_exact() -> None:
    assert _fit(0.23, 5000) == pytest.approx(0.23, abs=0.002)
    assert _fit(0.23, 5000, wearer_fit_time_constant_s=0.0) == 0.19  # off: the model as given
    assert _fit(0.19, 5000) == pytest.approx(0.19, abs=1e-12)  # exact model, exact sensors: rounding only


def test_the_fit_with_realistic_sensing_and_its_range_under_a_spring_model_error() -> None:
    assert _fit(0.23, 5000, REALISTIC) == pytest.approx(0.23, abs=0.005)
    # a spring-model error (p 20 % low) makes the observed wearer torque several times too large: the
    # fit runs to its bound, R x the model's ratio, and no further
    wrong_spring = {"model": {"spring": {"power_law_p": 1.6274 * 0.8}}}
    assert _fit(0.19, 3000, **wrong_spring) == pytest.approx(0.19 * 1.3, rel=1e-12)
    assert _fit(0.19, 3000, wearer_fit_range=1.1, **wrong_spring) == pytest.approx(0.19 * 1.1, rel=1e-12)


def _preview(threshold: float, n: int = 3500) -> tuple[object, float]:
    pp = load_plant_params({"load": {"transmission_ratio": 0.23}})
    ref = make_reference(PULSES)
    ctrl = create("preview", {"wearer_plan_threshold_nm": threshold})
    ahead = horizon_values(ref, 0, n + 250, pp.control_period_ns)
    run = simulate(Plant(pp), ctrl, ref, n, horizon=lambda k: ahead[k:k + 250])
    y = run.result.outputs[1:n + 1]
    from jlo_sim.core import kernel as K

    late = slice(2000, n)  # after the first strides (the stride estimate needs 1.9 s of history)
    e = run.references[late, 0] - y[late, K.Y_TAU_S_TRUE]
    return ctrl, float(np.sqrt(np.mean(e ** 2)))


def test_preview_plans_for_the_wearer_only_when_asked_and_that_lowers_the_error() -> None:
    with_plans, rmse_with = _preview(0.5)
    without, rmse_without = _preview(0.0)
    assert with_plans.counters()["wearer_plans"] > 0 and without.counters()["wearer_plans"] == 0
    assert with_plans.wearer_ratio == pytest.approx(0.23, abs=0.002)  # the plans use the fitted ratio
    assert rmse_with < rmse_without
