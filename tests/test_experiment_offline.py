"""Experiments through the offline core: scenarios load and validate, short runs keep the ordering
the physics implies, runs are deterministic, outputs are written."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from jlo_controller.experiments import offline, report, runner
from jlo_controller.experiments.cli import main as experiment_main
from jlo_controller.experiments.offline import run_offline
from jlo_controller.experiments.scenario import available_scenarios, load_scenario, sensing_variants
from jlo_controller.experiments.scoring import score
from jlo_msgs_py.config import ParameterError

EXPECTED = {"headline", "pulses", "ff_on_off", "step_disturbance", "step_1nm", "limits", "switch_walking", "robustness"}


def test_checked_in_scenarios_load_and_build() -> None:
    assert EXPECTED <= set(available_scenarios())
    for name in available_scenarios():
        sc = load_scenario(name)
        runner.check_scenario(sc)  # controllers and reference build with their own validation
        assert sc.name == name and sc.controllers
        short = sc.shortened()
        assert short.duration_s <= sc.duration_s
        if short.switch.enabled:
            assert 0 < short.switch.at_s < short.duration_s


@pytest.mark.parametrize("override, fragment", [
    ({"duration_s": -1.0}, "duration_s"),
    ({"switch": {"enabled": True, "at_s": 1.0, "to": "nobody"}}, "switch.to"),
    ({"thesis": {"FL": {"rmse_typo": 1.0}}}, "rmse_typo"),
    ({"plant": {"motor": {"acceleration_limit_rad_s2": -5.0}}}, "acceleration_limit_rad_s2"),
    ({"metrics": {"phase_bins": 0}}, "phase_bins"),
])
def test_bad_scenario_values_are_refused_by_name(override: dict, fragment: str) -> None:
    with pytest.raises(ParameterError, match=fragment):
        load_scenario("pulses", override)


def test_bad_controller_parameter_is_refused_before_any_run() -> None:
    sc = load_scenario("step_1nm", {"controllers": [{"label": "FL", "kind": "feedback_linearizing",
                                                   "params": {"kp_per_s": -1.0}}]})
    with pytest.raises(ParameterError, match="kp_per_s"):
        runner.check_scenario(sc)


def test_unknown_scenario_exits_2_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert experiment_main(["no_such_scenario", "--offline-only"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown scenario" in err[0] and "pulses" in err[0]


def test_pulses_short_feedforward_helps_under_the_disturbance() -> None:
    sc = load_scenario("pulses").shortened()
    traces = {t.label: t for t in offline.run_offline(sc)}
    scores = {label: score(t, sc) for label, t in traces.items()}
    # The feedforward removes the wearer's share of the error (Eq. 5.3): between the pulses, where
    # the disturbance is the only error source, by far. Inside a pulse both FL variants are held
    # back alike by the motor's velocity and acceleration limits (the 20 ms edges ask for ~35 rad
    # of travel, Fig. 5.5), so the whole-run ordering of Fig. 5.8 is not implied there: see
    # docs/experiments.md for the numbers.
    ff, no_ff = scores["FL+FF"].scalars, scores["FL"].scalars
    assert ff["rmse_between_pulses_nm"] < 0.5 * no_ff["rmse_between_pulses_nm"]
    assert ff["rmse_between_pulses_nm"] < 0.5 * scores["PD*"].scalars["rmse_between_pulses_nm"]
    # and FL (either) beats PD* over the run, as in the thesis
    assert max(ff["rmse_nm"], no_ff["rmse_nm"]) < scores["PD*"].scalars["rmse_nm"]
    # every trace is one row per cycle, with its reference and command
    n = offline.n_cycles(sc, sc.plant_params())
    assert all(t.n == n for t in traces.values())
    assert scores["PD*"].scalars["pulses"] >= 2


def test_step_1nm_rise_time_of_the_linearized_loop() -> None:
    sc = load_scenario("step_1nm").shortened()
    (fl,) = [t for t in offline.run_offline(sc) if t.label == "FL"]
    s = score(fl, sc)
    assert 0.030 <= s.step.rise_time_s <= 0.045  # Eq. 5.13: 2.2 / k_p = 35 ms; thesis ~39 ms
    assert s.step.overshoot_percent < 5.0


def test_offline_runs_are_deterministic() -> None:
    sc = load_scenario("switch_walking").shortened()
    a = offline.run_offline(sc)[0]
    b = offline.run_offline(sc)[0]
    for col, va in a.columns().items():
        assert np.array_equal(va, b.columns()[col]), col
    assert a.switch_cycles == b.switch_cycles == (int(round(sc.switch.at_s * 1000)),)
    assert a.active[a.switch_cycles[0] - 1] == 0 and a.active[a.switch_cycles[0]] == 1


def test_switch_is_bumpless_offline() -> None:
    sc = load_scenario("switch_walking").shortened()
    tr = offline.run_offline(sc)[0]
    s = score(tr, sc)
    # the handover moves the command no more than the run's own cycle-to-cycle changes do
    assert s.switch["command_jump_rad_s"] <= s.switch["command_step_max_rad_s"]
    # and the torque error right after it is no worse than either controller alone makes anywhere
    alone = [offline.run_controller(sc, c) for c in sc.controllers]
    worst_alone = max(float(np.max(np.abs(t.error))) for t in alone)
    assert s.switch["max_abs_error_after_nm"] <= worst_alone


def test_sweep_is_seeded_and_perturbs_only_model_controllers() -> None:
    sc = load_scenario("robustness").shortened()
    d1, d2 = offline.sweep_draws(sc), offline.sweep_draws(sc)
    assert tuple(d1) == offline.DRAWS  # the wearer model and the drive are drawn too
    assert all(np.array_equal(d1[n], d2[n]) and d1[n].size == sc.sweep.runs for n in offline.DRAWS)
    sw = sc.sweep
    assert np.all(np.abs(d1["k_scale"] - 1) <= sw.spring_k_rel)
    assert np.all(np.abs(d1["r_scale"] - 1) <= sw.moment_arm_rel)
    assert np.all(np.abs(d1["load_ratio_scale"] - 1) <= sw.load_ratio_rel)
    assert np.all(np.abs(d1["drive_omega_scale"] - 1) <= sw.drive_omega_rel)
    results, nominal = offline.run_sweep(sc)
    assert {r.label for r in results} == {"FL", "FL+FF"}  # PD* has no model: baseline only
    assert set(nominal) == {"PD*", "FL", "FL+FF"}
    for r in results:
        assert r.rmse_nm.size == sc.sweep.runs and np.all(np.isfinite(r.rmse_nm))
        assert not np.allclose(r.rmse_nm, nominal[r.label])  # a model error changes the result


def test_perturbed_model_scales_the_moment_arm_exactly() -> None:
    from jlo_model.models import moment_arm_m

    pp = load_scenario("robustness").plant_params()
    m = offline.perturbed_model(pp, 1.1, 0.9, 1.07)["model"]
    g = pp.geometry
    for theta_e in (-0.3, 0.0, 0.2):
        r0 = moment_arm_m(theta_e, g.a_m, g.b_m, g.alpha_rad, g.beta_rad)
        r1 = moment_arm_m(theta_e, m["geometry"]["a_m"], m["geometry"]["b_m"], g.alpha_rad, g.beta_rad)
        assert r1 == pytest.approx(1.07 * r0, rel=1e-12)
    assert m["spring"]["power_law_k"] == pytest.approx(1.1 * pp.spring.power_law_k)


def test_cli_offline_short_writes_tables_and_plots(tmp_path) -> None:
    out = tmp_path / "out"
    assert experiment_main(["step_1nm", "limits", "--offline-only", "--short", "--quiet", "-o", str(out)]) == 0
    data = json.loads((out / "results.json").read_text())
    names = [s["name"] for s in data["scenarios"]]
    assert names == ["step_1nm", "limits"]
    step = data["scenarios"][0]
    fl = next(c for c in step["controllers"] if c["label"] == "FL")
    assert 0.030 <= fl["rise_time_s"] <= 0.045
    row = next(r for r in step["comparison"] if r["controller"] == "FL" and r["metric"] == "rise_time_s")
    assert row["thesis"] == 0.039 and math.isclose(row["ratio"], fl["rise_time_s"] / 0.039)
    md = (out / "results.md").read_text()
    assert "| step_1nm | Fig. 5.6 | FL | rise 10-90 % [ms] |" in md
    for png in ("step_1nm_step.png", "limits_limits.png"):
        assert (out / png).stat().st_size > 10_000
    assert report.METRIC_TITLES["rise_time_s"] in md


def test_step_disturbance_short_feedforward_linearization_beats_pd_star() -> None:
    # Fig. 5.4: under the gait disturbance the stride-averaged torque of FL+FF stays closer to the
    # step than PD*'s (thesis 0.1188 vs 0.3748 Nm): FL cancels the spring's nonlinearity and feeds
    # the modelled wearer torque forward, PD* only reacts to the error it causes.
    sc = load_scenario("step_disturbance").shortened()
    scores = {t.label: score(t, sc) for t in offline.run_offline(sc)}
    fl, pd, pd_damping = scores["FL+FF"].scalars, scores["PD*"].scalars, scores["PD* damping"].scalars
    assert fl["rmse_phase_averaged_nm"] < 0.75 * pd["rmse_phase_averaged_nm"]
    assert fl["rmse_nm"] < 0.75 * pd["rmse_nm"]
    # PD* with the damping sign (not the thesis's controller) is far slower still
    assert pd["rmse_phase_averaged_nm"] < 0.5 * pd_damping["rmse_phase_averaged_nm"]
    assert scores["FL+FF"].profile.strides >= 2  # segmented at the heel strikes, averaged


def test_every_scenario_short_offline_writes_its_outputs(tmp_path) -> None:
    # The short version of each checked-in scenario through the command line (offline core):
    # one results entry per scenario, finite scores for every controller, every plot it names.
    out = tmp_path / "all"
    # --workers 0: the sweep in-process (its Dask path, the command line's default, is tests/test_batch.py's).
    # The entrainment scenarios only have to write their folders here; their short runs (60 runs of
    # 40 strides, the slowest part of this test) are tests/test_entrainment.py's, so here one initial
    # phase, 5 strides and one virtual subject (the entrainment.* keys are unused by the others).
    few = ["--set", "entrainment.short_strides=5", "--set", "entrainment.initial_phases=[0.5]",
           "--set", "entrainment.population.short_subjects=1", "--set", "sensing=[ideal]"]
    assert experiment_main(["all", "--offline-only", "--short", "--quiet", "--workers", "0", *few,
                            "-o", str(out)]) == 0
    data = {s["name"]: s for s in json.loads((out / "results.json").read_text())["scenarios"]}
    # the entrainment scenarios write their own folders (tests/test_entrainment.py)
    entrainment = {n for n in available_scenarios() if load_scenario(n).entrainment.detunings_ms}
    # (the realistic variants: test_realistic_sensing_differs_from_ideal_and_repeats)
    assert set(data) == set(available_scenarios()) - entrainment
    for name in entrainment:
        assert (out / name / "results.json").is_file(), name
    for name, sc in data.items():
        assert sc["controllers"], name
        for c in sc["controllers"]:
            assert c["rmse_nm"] is not None and math.isfinite(c["rmse_nm"]), (name, c["label"])
            assert c["strides_averaged"] >= 0
        for png in sc["plots"]:
            assert (out / png.rsplit("/", 1)[-1]).stat().st_size > 10_000, png
        expected = load_scenario(name).plots
        assert len(sc["plots"]) == len(expected), (name, sc["plots"], expected)
    sweep = {s["label"]: s for s in data["robustness"]["sweep"]}
    assert set(sweep) == {"FL", "FL+FF"} and all(s["runs"] >= 1 for s in sweep.values())
    md = (out / "results.md").read_text()
    assert "Robustness sweep" in md and "Limit hits in limits" in md


def test_realistic_sensing_differs_from_ideal_and_repeats() -> None:
    """The realistic variant (sensors_realistic.yaml + the scenario's realistic_plant) scores other
    numbers than the ideal run, the same ones run to run (seeded), against the delivered torque."""
    sc = load_scenario("pulses", {"duration_s": 2.0})
    ideal, real = sensing_variants(sc)
    assert real.name == "pulses_realistic" and real.controllers[2].label == "FL+FF [realistic]"
    assert real.plant_params().sensors.enabled and not ideal.plant_params().sensors.enabled
    a = [score(t, ideal) for t in run_offline(ideal)][2].scalars
    b = [score(t, real) for t in run_offline(real)][2].scalars
    c = [score(t, real) for t in run_offline(real)][2].scalars
    assert b == c
    assert a["rmse_nm"] != b["rmse_nm"]
    assert a["rmse_nm"] == a["rmse_loadcell_nm"]  # ideal: the loadcell is exact
    assert b["rmse_nm"] != b["rmse_loadcell_nm"]  # realistic: scored on the delivered torque


def test_the_headline_runs_its_best_controller_on_the_realistic_plant_too() -> None:
    """``realistic_controllers``: the headline's realistic variant has preview alone, on
    the realistic sensors and the heavier wearer; a label that is no controller is refused on load."""
    ideal, real = sensing_variants(load_scenario("headline"))
    assert [c.label for c in real.controllers] == ["Preview [realistic]"] and len(ideal.controllers) == 4
    assert real.plant_params().sensors.enabled and real.plant_params().load.transmission_ratio == 0.23
    # offline in the main job (realistic_ros: false); --set realistic_ros=true puts it through ROS too
    assert ideal.ros and not real.ros
    assert sensing_variants(load_scenario("headline", {"realistic_ros": True}))[1].ros
    with pytest.raises(ParameterError, match="realistic_controllers"):
        load_scenario("headline", {"realistic_controllers": ["nobody"]})


def test_sweep_draws_include_the_wearer_model_the_drive_and_the_limits() -> None:
    sc = load_scenario("robustness", {"sweep.runs": 4})
    d = offline.sweep_draws(sc)
    assert tuple(d) == offline.DRAWS
    sw = sc.sweep
    assert np.all(np.abs(d["load_ratio_scale"] - 1.0) <= sw.load_ratio_rel)
    assert np.all(np.abs(d["drive_omega_scale"] - 1.0) <= sw.drive_omega_rel)
    assert np.all((d["acceleration_limit_scale"] >= sw.acceleration_limit_min_scale)
                  & (d["acceleration_limit_scale"] <= 1.0))
    scenario, i, scales = offline.sweep_tasks(sc)[-1]
    assert scales is not None and len(scales) == len(offline.DRAWS)
    pp = scenario.plant_params()
    ctrl = offline.make_controller(scenario.controllers[i], offline.perturbed_model(pp, *scales[:5]))
    assert ctrl.params.model.load.transmission_ratio == pytest.approx(0.19 * scales[3])
    assert ctrl.params.model.load.deflection_limit_m == pytest.approx(0.0025 * scales[4])
    motor = offline.perturbed_plant(pp, *scales[5:])["motor"]
    assert math.sqrt(motor["tf_a0_per_s2"]) == pytest.approx(math.sqrt(pp.motor.tf_a0_per_s2) * scales[5])
    assert motor["acceleration_limit_rad_s2"] == pytest.approx(pp.motor.acceleration_limit_rad_s2 * scales[7])
