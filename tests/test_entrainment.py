"""Entrainment experiments on the offline core: the basin and the phase locking of the
default wearer with FL+FF, the scoring against hand-made series, the population's seeding, the
command line's outputs and its one-line refusals; and one short lock-step ROS run of the
``entrainment`` scenario that must equal the offline core bit for bit."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from jlo_controller.experiments import entrainment as E
from jlo_controller.experiments import population as P
from jlo_controller.experiments.cli import main as experiment_main
from jlo_controller.experiments.scenario import load_scenario
from rosutil import REPO, VENV_BIN, ros_env

PHASES = (0.0, 0.25, 0.5, 0.75)


@pytest.fixture(scope="module")
def fl_ff_runs() -> dict[tuple[float, float], E.EntrainmentRun]:
    sc = load_scenario("entrainment", {"entrainment": {"strides": 150}})
    spec = sc.controller("FL+FF")
    runs = {}
    for d in (25.0, 50.0):
        for ph in PHASES:
            runs[(d, ph)] = E.run_one(sc, spec, d, ph)
    runs[(200.0, 0.0)] = E.run_one(sc, spec, 200.0, 0.0)
    return runs


def test_default_wearer_entrains_near_the_preferred_period_only(fl_ff_runs: dict) -> None:
    for (d, ph), run in fl_ff_runs.items():
        if d < 100:
            assert run.entrained, (d, ph)
            # converged to the pulse period
            tail = run.stride_periods_s[-30:]
            assert abs(np.mean(tail) - run.pulse_period_s) < 0.002 * run.pulse_period_s
        else:
            assert not run.entrained
            # the gait keeps (roughly) its own cadence instead
            assert np.mean(run.stride_periods_s[-30:]) > run.pulse_period_s + 0.1


def test_locked_phase_is_in_push_off_whatever_the_initial_phase(fl_ff_runs: dict) -> None:
    window = load_scenario("entrainment").entrainment.push_off_window
    for d in (25.0, 50.0):
        locked = np.array([fl_ff_runs[(d, ph)].locked_phase for ph in PHASES])
        assert np.all((locked >= window[0]) & (locked < window[1])), (d, locked)
        assert np.ptp(locked) < 0.05, (d, locked)
    # a bad initial phase takes strides to converge (slow convergence), a good one does not
    starts = [fl_ff_runs[(25.0, ph)].entrained_at_stride for ph in PHASES]
    assert max(starts) >= 10


def _run(periods: list[float], pulse_period: float, phases: list[float]) -> E.EntrainmentRun:
    hs = np.r_[0.0, np.cumsum(periods)]
    onsets = hs[:-1] + np.array(phases) * np.diff(hs)
    t, ph, idx = E.pulse_phases(onsets, hs)
    return E.EntrainmentRun("x", 0.0, 0.0, 1.0, pulse_period, hs, t, ph, idx)


def test_scoring_of_hand_made_series() -> None:
    spec = load_scenario("entrainment").entrainment
    # drifting 0.02 cycles per stride for 30 strides, then locked at 0.5
    phases = [0.1 + 0.02 * i for i in range(30)] + [0.5] * 40
    periods = [1.0] * 30 + [0.975] * 40
    run = E.score(_run(periods, 0.975, phases), spec)
    assert run.entrained and run.locked_phase == pytest.approx(0.5)
    assert 28 <= run.entrained_at_stride <= 30
    # a steady phase at the wrong period is not entrainment
    assert not E.score(_run([1.0] * 70, 0.975, [0.5] * 70), spec).entrained
    # locked, then a slip at the end: not entrained (it did not stay)
    slip = _run([0.975] * 60 + [1.0] * 10, 0.975, [0.5] * 60 + [0.5 - 0.03 * i for i in range(10)])
    assert not E.score(slip, spec).entrained
    # circular mean across the wrap
    assert E.circular_mean(np.array([0.98, 0.02])) == pytest.approx(0.0, abs=1e-12) or \
        E.circular_mean(np.array([0.98, 0.02])) == pytest.approx(1.0, abs=1e-12)


def test_population_subjects_are_seeded_per_subject() -> None:
    sc = load_scenario("entrainment_population")
    a = P.draw_subject(sc, 17)
    assert a == P.draw_subject(sc, 17)
    assert a != P.draw_subject(sc, 18)
    big = load_scenario("entrainment_population", {"entrainment": {"population": {"subjects": 50}}})
    assert P.tasks_for(big)[17 * 5].subject == a  # the same subject whatever the population size
    draws = [P.draw_subject(sc, i) for i in range(200)]
    t0 = np.array([s["preferred_period_s"] for s in draws])
    assert abs(np.mean(t0) - 1.0) < 0.02 and 0.03 < np.std(t0) < 0.07


def test_population_on_dask_equals_in_process(tmp_path) -> None:
    # A small population (3 subjects x 2 detunings, FL+FF, 30 strides) on an existing one-worker
    # Dask cluster gives exactly the in-process rows, in the same order.
    import logging

    from dask.distributed import LocalCluster
    from jlo_controller.experiments.offline import BatchOptions

    sc = load_scenario("entrainment_population", {
        "controllers": [{"label": "FL+FF", "kind": "feedback_linearizing", "params": {"feedforward": True}}],
        "entrainment": {"strides": 30, "window_strides": 8, "detunings_ms": [25.0, 200.0],
                        "population": {"subjects": 3}}})
    here = P.run_population(sc, batch=BatchOptions(workers=0, progress=False))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      silence_logs=logging.ERROR, scheduler_port=0) as cluster:
        there = P.run_population(sc, batch=BatchOptions(scheduler=cluster.scheduler_address, progress=False))
    assert len(here) == 6 and there == here
    assert [r["subject"] for r in here] == [0, 0, 1, 1, 2, 2]
    assert any(r["entrained"] for r in here)


def test_cli_short_offline_writes_tables_and_plots(tmp_path) -> None:
    out = tmp_path / "out"
    common = ["--offline-only", "--short", "--quiet", "--set", "entrainment.strides=25",
              "--set", "entrainment.detunings_ms=[25, 200]", "-o", str(out)]
    assert experiment_main(["entrainment", "--set", "entrainment.initial_phases=[0.5]", *common]) == 0
    assert experiment_main(["entrainment_population", "--set", "entrainment.population.subjects=2", "--workers", "0",
                            *common]) == 0
    res = json.loads((out / "entrainment" / "results.json").read_text())
    assert len(res["runs"]) == 3 * 2 and {r["detuning_ms"] for r in res["runs"]} == {25.0, 200.0}
    for name in ("runs.csv", "strides.csv", "pulses.csv", "stride_period.png", "pulse_phase.png"):
        assert (out / "entrainment" / name).stat().st_size > 100, name
    # the realistic rows: the sensor model on, scored on the phase estimator's heel strikes
    real = json.loads((out / "entrainment_realistic" / "results.json").read_text())
    assert [r["controller"] for r in real["runs"]] == [r["controller"] + " [realistic]" for r in res["runs"]]
    assert all(r["phase_source"] == "estimate" and "entrained_truth" in r for r in real["runs"])
    # periods from the estimated heel strikes of a noisy, quantized ankle: close to, not equal to, the truth
    ideal_t = [r["mean_period_last_50_s"] for r in res["runs"]]
    real_t = [r["mean_period_last_50_s"] for r in real["runs"]]
    assert real_t != ideal_t and np.allclose(real_t, ideal_t, rtol=0.02), (real_t, ideal_t)
    assert "realistic: entrained" in (out / "entrainment" / "sensing.md").read_text()
    pop = json.loads((out / "entrainment_population" / "results.json").read_text())
    assert len(pop["basin"]) == 3 * 2 and pop["run"]["runs"] == 2 * 2 * 3
    rows = (out / "entrainment_population" / "population.csv").read_text().splitlines()
    assert len(rows) == 1 + 12
    for name in ("basin.csv", "fraction_entrained.png", "time_to_entrain.png"):
        assert (out / "entrainment_population" / name).stat().st_size > 100, name


@pytest.mark.parametrize("sets, fragment", [
    (["plant.wearer.coupling_per_nm_s=-1"], "wearer.coupling_per_nm_s"),
    (["entrainment.push_off_window=[0.7, 0.2]"], "push_off_window"),
    (["entrainment.population.noise_cv_min=0.1"], "noise_cv_min"),
])
def test_bad_entrainment_values_exit_2_with_one_line(sets: list[str], fragment: str, tmp_path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    args = ["entrainment_population", "--offline-only", "--quiet", "--workers", "0", "-o", str(tmp_path / "o")]
    for s in sets:
        args += ["--set", s]
    assert experiment_main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0], err
    assert not (tmp_path / "o").exists()


def test_plant_node_refuses_bad_wearer_parameter_with_one_line() -> None:
    cmd = [str(VENV_BIN / "ros2"), "run", "jlo_sim", "plant", "--ros-args", "-p", "gait.mode:=entraining",
           "-p", "wearer.prc_concentration:=0.0"]
    proc = subprocess.run(cmd, env=ros_env(), cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "wearer.prc_concentration" in lines[0], proc.stderr


@pytest.mark.e2e
def test_lockstep_ros_run_of_entrainment_equals_the_offline_core(tmp_path) -> None:
    # One short lock-step run (FL+FF, d = 25 ms, 3 strides) through plant, reference and controller
    # processes, recorded and compared cycle by cycle with the offline core.
    out = tmp_path / "ros"
    cmd = [str(VENV_BIN / "ros2"), "run", "jlo_controller", "experiment", "entrainment",
           "--set", "controllers=[{label: FL+FF, kind: feedback_linearizing, params: {feedforward: true}}]",
           "--set", "entrainment.detunings_ms=[25]", "--set", "entrainment.strides=3",
           "--set", "entrainment.initial_phases=[0.3]", "--set", "entrainment.ros_strides=3",
           "-o", str(out), "--timeout", "120"]
    proc = subprocess.run(cmd, env=ros_env(), cwd=REPO, capture_output=True, text=True, timeout=280)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    res = json.loads((out / "entrainment" / "results.json").read_text())
    check = res["ros_check"]["FL+FF"]
    assert check["agree"] and check["cycles"] >= 3000
    assert all(v == 0.0 for v in check["max_abs_diff"].values())
    assert "theta_e" in check["max_abs_diff"]  # the oscillator's ankle angle is compared
