"""``experiment ... --plant external``: the runner against a plant it did not start.

The "external" plant is a real plant process, our simulator started here by hand (``ros2 run
jlo_sim plant``), the way a lab starts the hardware bridge before the runner. Two runs (FL, then
FL+FF) on that one plant: the runner starts the reference and the controllers, enables the drive,
records a bag without any simulator-only topic, scores it, disables the drive for the next run.
"""

from __future__ import annotations

import json
import signal
import subprocess

import pytest
import yaml
from jlo_controller.experiments import metrics as M
from jlo_controller.experiments.bagtrace import trace_from_bag
from jlo_controller.experiments.scenario import load_scenario, scenario_path
from jlo_msgs_py.bag import BagReader
from jlo_msgs_py.config import to_dict
from rosutil import REPO, VENV_BIN, ros_env, start_process

from jlo_msgs_py import topics as T

SHORT_S = 1.0
PERIOD_NS = 1_000_000  # the pulses scenario's 1 kHz control period
SETTLE_CYCLES = 250  # a run's first 0.25 s after the drive is enabled: see the lock-step test


def _scenario(out, controllers: tuple[str, ...], extra: dict | None = None) -> str:
    doc = yaml.safe_load(scenario_path("pulses").read_text())
    doc["controllers"] = [c for c in doc["controllers"] if c["label"] in controllers]
    doc.update(extra or {})
    doc["thesis"] = {k: v for k, v in doc.get("thesis", {}).items() if k in controllers}
    doc["short_duration_s"] = SHORT_S
    path = out / "pulses.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def _plant(out, scenario: str, mode: str) -> subprocess.Popen:
    values = to_dict(load_scenario(scenario).plant_params())
    # (realtime_priority 0: no SCHED_FIFO plant on the machine the tests share)
    values["node"] = {"mode": mode, "publish_clock": False, "realtime_priority": 0}
    # realtime on the loaded 2-core test machine: a controller process that stalls for 100 ms must
    # not fault the drive mid-run (the runner would refuse that run)
    values["drive"] = {"watchdog_cycles": 5000}
    params = out / "plant.yaml"
    params.write_text(yaml.safe_dump({"plant": {"ros__parameters": values}}, sort_keys=False))
    return start_process([str(VENV_BIN / "ros2"), "run", "jlo_sim", "plant", "--ros-args", "--params-file",
                          str(params)])


def _run_external(out, scenario: str, mode: str) -> tuple[subprocess.CompletedProcess, dict]:
    plant = _plant(out, scenario, mode)
    try:
        cmd = [str(VENV_BIN / "ros2"), "run", "jlo_controller", "experiment", scenario, "--short", "--plant",
               "external", "-o", str(out), "--timeout", "120"]
        proc = subprocess.run(cmd, env=ros_env(), cwd=REPO, capture_output=True, text=True, timeout=400)
    finally:
        plant.send_signal(signal.SIGINT)
        plant_out = plant.communicate(timeout=30)[0]
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:] + plant_out[-2000:]
    data = json.loads((out / "results.json").read_text())
    return proc, next(s for s in data["scenarios"] if s["name"] == "pulses")


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path_factory.mktemp("external_lockstep")
    return _run_external(out, _scenario(out, ("FL", "FL+FF")), "lockstep")


@pytest.mark.e2e
def test_runs_on_an_external_plant_are_scored_and_reported_not_compared(lockstep) -> None:
    proc, sc = lockstep
    assert sc["scored_from"] == "external" and sc["agreement"] == {}
    assert len(sc["notes"]) == 2
    for note in sc["notes"]:
        assert "not compared with the offline core bit for bit" in note and "(lockstep)" in note
        assert "cycles without a state 0, without a command 0" in note, note
    assert "started no plant (external)" in proc.stdout
    # each run finds the drive disabled: at the plant's start, and after the first run (the runner
    # disabled it before it stopped that run's controller, so its watchdog did not fault it)
    starts = [ln for ln in proc.stdout.splitlines() if ": external plant on /jlo/state, mode lockstep" in ln]
    assert len(starts) == 2 and all(ln.endswith("drive disabled") for ln in starts), starts
    firsts = []
    for label, bag in sc["bags"].items():
        with BagReader(bag) as b:
            assert not any(t in b.topics for t in T.SIM_ONLY), (label, sorted(b.topics))
            assert b.topics[T.STATE].message_count >= SHORT_S * 1000
        firsts.append(int(next(ln for ln in proc.stdout.splitlines()
                               if f"/ {label}:" in ln and "scored from cycle" in ln)
                          .split("scored from cycle ")[1].split(";")[0]))
    assert firsts[1] > firsts[0] + SHORT_S * 1000  # the second run went on where the plant was
    # The feedforward's effect (Eq. 5.3) holds on the external plant as on ours, once each run has
    # settled. The second run starts wherever the plant walked to while it ran free between the
    # runs, its motor stopped by the disabled drive, its cable out of place: the catch-up after the
    # drive is enabled grows with that gap, which is the machine's speed (the first 0.1 s of the
    # second run: 0.28 Nm at load ~4, its whole between-pulse RMSE 1.10 Nm once on a loaded CI
    # machine), not the controller's. So both are compared from 0.25 s into their runs.
    settled = {}
    for (label, bag), k0 in zip(sc["bags"].items(), firsts, strict=True):
        trace, _ = trace_from_bag(bag, label, PERIOD_NS, int(SHORT_S * 1000), first_cycle=k0, gaps_allowed=True)
        between = ~M.pulse_mask(trace.tau_des, int(round(load_scenario("pulses").metrics.pulse_tail_s * 1000)))
        between[:SETTLE_CYCLES] = False
        settled[label] = M.rmse(trace.tau_s, trace.tau_des, between)
    assert settled["FL+FF"] < 0.5 * settled["FL"], settled


@pytest.mark.e2e
def test_a_run_on_a_realtime_plant_is_scored_from_where_the_plant_is(tmp_path) -> None:
    # our plant on its wall clock: it runs from its start, the run is scored from the first commanded
    # cycle after the enable, cycles it missed are counted, not fatal
    proc, sc = _run_external(tmp_path, _scenario(tmp_path, ("FL+FF",)), "realtime")
    (note,) = sc["notes"]
    assert "external plant (realtime)" in note, note
    first = int(note.split("scored from its cycle ")[1].split(";")[0])
    assert first > 0  # the plant was already running
    (ctrl,) = sc["controllers"]
    assert ctrl["rmse_nm"] is not None and ctrl["late_plans"] == 0.0


def test_rows_a_wall_clock_plant_missed_are_gaps_not_errors() -> None:
    import numpy as np
    from jlo_controller.experiments import bagtrace

    stamps = np.array([10, 11, 11, 13]) * 1_000_000  # cycle 12 missing; a window from cycle 10
    vals = np.array([[0.0], [1.0], [1.0], [3.0]])
    out, counts = bagtrace._by_cycle("/jlo/command", stamps, vals, 1_000_000, 4, k0=10, gaps_allowed=True)
    assert counts.tolist() == [1, 2, 0, 1]
    assert out[[0, 1, 3], 0].tolist() == [0.0, 1.0, 3.0] and np.isnan(out[2, 0])
    with pytest.raises(bagtrace.IncompleteRecordingError, match="cycle 12"):
        bagtrace._by_cycle("/jlo/command", stamps, vals, 1_000_000, 4, k0=10)


def test_scenarios_that_need_the_simulator_are_refused_in_one_line(tmp_path, capsys) -> None:
    from jlo_controller.experiments.cli import main

    for name, why in (("entrainment", "simulated wearer"), ("robustness", "offline only")):
        assert main([name, "--plant", "external", "-o", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and why in err, err
        assert not (tmp_path / name).exists()
