"""Gait-phase-triggered pulses against the entraining wearer offline: the reference of
cycle k follows the closed-loop wearer's phase of cycle k (truth: /jlo/gait/phase k; estimate: the
phase estimator stepped on /jlo/state k), as in the lock-step ROS graph, not the phase of an
open-loop copy of the plant (which the pulses never pushed)."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_controller.core import PhaseEstimator, create, make_reference, plant_gait_phases, references_for, simulate
from jlo_controller.experiments import offline
from jlo_controller.experiments.scenario import load_scenario
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant

PLANT = {"gait": {"mode": "entraining", "phase_offset": 0.3}, "wearer": {"seed": 4, "coupling_per_nm_s": 0.2}}
N = 4500  # 4.5 strides: the estimator sees its first push-off in stride 0 and triggers from stride 1


def _reference(source: str):  # noqa: ANN202
    return make_reference({"shape": "trapezoid_pulses",
                           "pulses": {"trigger": "gait_phase", "trigger_phase": 0.4, "first_pulse_start_s": 0.0,
                                      "phase_source": source}})


def _stepped_by_hand(source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the nodes do, cycle by cycle: plant publishes state k and phase k, (the estimator steps on
    state k,) the reference node answers with reference k, the controller with command k."""
    plant = Plant(load_plant_params(PLANT))
    ref = _reference(source)
    ctrl = create("feedback_linearizing", {"feedforward": True})
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    est = PhaseEstimator()
    ys, refs, us = [plant.y.copy()], [], []
    for k in range(N):
        y = ys[-1]
        t = k * plant.params.control_period_ns * 1e-9
        if source == "estimate":
            phase, _, period = est.update(t, y[K.Y_THETA_E], y[K.Y_DTHETA_E])
        else:
            phase, period = y[K.Y_PHASE], y[K.Y_STRIDE_PERIOD]
        r = np.array(ref.at(t, phase, period))
        u = ctrl.update(t, 1e-3, y[:K.N_MEAS].copy(), r)
        refs.append(r)
        us.append(u)
        ys.append(plant.step(u).y)
    return np.array(ys), np.array(refs), np.array(us)


@pytest.mark.parametrize("source", ["truth", "estimate"])
def test_offline_gait_triggered_pulses_follow_the_closed_loop_phase(source: str) -> None:
    ys, refs, us = _stepped_by_hand(source)
    run = simulate(Plant(load_plant_params(PLANT)), create("feedback_linearizing", {"feedforward": True}),
                   _reference(source), N)
    assert np.array_equal(run.references, refs)
    assert np.array_equal(run.commands, us)
    assert np.array_equal(run.outputs, ys)
    # the pulses were delivered and moved the wearer: an open-loop copy of the plant (what the
    # offline path sampled the trigger from before) has another phase, so the old references differ
    assert np.max(ys[:, K.Y_TAU_S_TRUE]) > 8.0
    open_loop, _ = plant_gait_phases(Plant(load_plant_params(PLANT)), N)
    assert np.max(np.abs(open_loop - ys[:-1, K.Y_PHASE])) > 0.01
    assert int(np.count_nonzero(np.diff((refs[:, 0] > 5.0).astype(int)) == 1)) >= 3  # a pulse per stride


def test_references_cannot_be_sampled_ahead_for_the_entraining_wearer() -> None:
    with pytest.raises(ValueError, match="closed loop"):
        references_for(Plant(load_plant_params(PLANT)), _reference("truth"), 100)


def test_experiment_runs_compute_their_references_in_the_loop() -> None:
    over = {"plant": PLANT, "duration_s": 3.0, "short_duration_s": 3.0,
            "reference": {"shape": "trapezoid_pulses",
                          "pulses": {"trigger": "gait_phase", "trigger_phase": 0.4, "first_pulse_start_s": 0.0}}}
    sc = load_scenario("pulses", over)
    traces = offline.run_offline(sc)
    assert [t.label for t in traces] == ["PD*", "FL", "FL+FF"]
    trace = traces[2]
    ref = offline.make_scenario_reference(sc)
    assert ref.needs_gait_phase and offline.scenario_phase_in_loop(sc, sc.plant_params())
    run = simulate(Plant(sc.plant_params()), create("feedback_linearizing", {"feedforward": True}), ref,
                   trace.tau_des.size)
    assert trace.tau_des.size == 3000
    assert np.array_equal(trace.tau_des, run.references[:, 0])
    assert np.array_equal(trace.tau_s, run.outputs[:-1, K.Y_TAU_S])
    assert np.max(trace.tau_des) > 5.0
