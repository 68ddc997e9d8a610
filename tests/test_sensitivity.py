"""The sensitivity study: the thesis's numbers against the unknowns, offline."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from jlo_controller.experiments import metrics as M
from jlo_controller.experiments import offline
from jlo_controller.experiments.scenario import load_scenario
from jlo_controller.experiments.sensitivity import (
    distance,
    markdown,
    nominal_levels,
    overrides,
    run_sensitivity,
    targets,
)
from jlo_model.params import load_plant_params


def test_distance_is_the_rms_of_the_log_ratios() -> None:
    assert distance([1.0, 2.0], [1.0, 2.0]) == 0.0
    assert distance([2.0, 0.5], [1.0, 1.0]) == pytest.approx(math.log(2.0))
    assert math.isnan(distance([0.0, 1.0], [1.0, 1.0]))


def test_targets_are_the_base_scenarios_thesis_numbers() -> None:
    sc = load_scenario("sensitivity")
    got = {(t.label, t.metric): t.value for t in targets(sc)}
    pulses, step = load_scenario("pulses"), load_scenario("step_disturbance")
    want = {(lab, m): v for s in (pulses, step) for lab, d in s.thesis.items() for m, v in d.items()}
    assert got == want and len(got) == 5


def test_the_default_levels_give_the_default_plant_and_model() -> None:
    sc = load_scenario("sensitivity")
    base = load_scenario("pulses").plant_params()
    plant, ref_p, ref_s, fl = overrides(nominal_levels(sc), base)
    pp = load_plant_params(plant)
    assert pp == base  # r at its default level: the default geometry, exactly
    assert ref_p == {"offset_nm": 0.0, "pulses": {"rise_time_s": 0.02, "fall_time_s": 0.02}}
    assert fl["linearization_point"] == "larger"


def test_a_small_study_runs_and_its_nominal_row_is_the_base_scenario() -> None:
    sc = load_scenario("sensitivity", {"duration_s": 1.5})
    sc = dataclasses.replace(sc, sensitivity=dataclasses.replace(
        sc.sensitivity.shortened(), acceleration_limit_mode=("motion", "command_derivative")))
    res = run_sensitivity(sc, batch=offline.BatchOptions(workers=0, progress=False))
    assert len(res.grid) == 4  # 2 edges x 2 readings
    # The nominal pulse numbers are the base scenario's own runs.
    base = load_scenario("pulses", {"duration_s": 1.5})
    for i, t in enumerate(res.targets):
        if t.metric == "rmse_nm":
            tr = offline.run_controller(base, base.controller(t.label))
            assert res.nominal_values[i] == M.rmse(tr.tau_s, tr.tau_des)
    # The literal reading of Eq. 3.11 moves the pulse numbers; the edge moves only the pulse numbers.
    rows = {(s["edge_s"], s["acceleration_limit_mode"]): v for s, v, _ in res.grid}
    assert rows[(0.01, "motion")] != rows[(0.01, "command_derivative")]
    assert rows[(0.01, "motion")][3:] == rows[(0.02, "motion")][3:]
    assert np.all(np.isfinite([v for _, v, _ in res.grid]))
    # Model error: the wearer model's ratio moves FL's numbers only (PD* has no model); a lower
    # acceleration limit on the plant moves the pulse numbers of every controller.
    names = [t.name for t in res.targets]
    nominal = dict(zip(names, res.nominal_values, strict=True))
    ratio = dict(res.tornado["model_load_ratio_scale"])
    acc = dict(res.tornado["acceleration_limit_scale"])
    wrong_wearer = dict(zip(names, ratio[0.8], strict=True))
    assert wrong_wearer["PD* pulses"] == nominal["PD* pulses"] and wrong_wearer["FL+FF step"] != nominal["FL+FF step"]
    slower = dict(zip(names, acc[min(acc)], strict=True))
    assert slower["PD* pulses"] != nominal["PD* pulses"] and slower["FL pulses"] != nominal["FL pulses"]
    # The closest set rerun under the seeded draws, each draw named (its scales) and scored
    (row,) = res.model_error
    assert row["levels"] == res.ranked()[0][0] and len(row["draws"]) == 2
    lo, hi = res.model_error_ranges["model_load_ratio_scale"]
    for d in row["draws"]:
        assert set(d["scales"]) == {"model_load_ratio_scale", "model_load_bound_scale", "drive_omega_scale",
                                    "drive_zeta_scale", "acceleration_limit_scale"}
        assert lo <= d["scales"]["model_load_ratio_scale"] <= hi and d["values"] != row["values"]
    text = markdown(res)
    assert "matches all five numbers" in text and "None of these sets becomes a default" in text
    assert "under model error" in text and "Every draw" in text
