"""``identify`` on bags as users record them: several experiments in one bag (with the plant
free-running in between), the progress bar on long bags, and ``excite --offline``."""

from __future__ import annotations

import io

import numpy as np
import pytest
import yaml
from jlo_ident.bagwrite import experiment_marker, write_run_bag
from jlo_ident.core import excitation as ex
from jlo_ident.offline import plant_for
from jlo_ident.progress import LogProgress, ProgressBar
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant

from jlo_ident import excite_main, identify_main, rundata

# three velocities: with two, alpha2 trades against the Stribeck term and ends at its bound (a failed fit)
FRICTION = ex.friction_velocities(velocities_rad_s=(1.0, 5.0, 10.0), max_leg_s=1.0)
STIFFNESS = ex.motor_side_stiffness(sine_amplitudes_rad_s=(5.0,), constant_velocities_rad_s=(10.0,), travel_rad=20.0)
GAP = 2000  # cycles the plant free-runs unanswered between the two experiments (watchdog tripped)


@pytest.fixture(scope="module")
def two_experiment_bag(tmp_path_factory):
    """One plant run: friction, 2 s unanswered, stiffness (same set-up), each with its marker."""
    params = plant_for(FRICTION)
    u = np.concatenate([FRICTION.commands_rad_s, np.zeros(GAP), STIFFNESS.commands_rad_s])
    res = run_open_loop(Plant(params), u)
    answered = np.ones(u.size, dtype=bool)
    answered[FRICTION.n_cycles:FRICTION.n_cycles + GAP] = False
    period = params.control_period_ns
    markers = [experiment_marker(FRICTION, 0, period),
               experiment_marker(STIFFNESS, FRICTION.n_cycles + GAP, period)]
    path = tmp_path_factory.mktemp("two") / "two"
    return write_run_bag(path, res.outputs, res.commands, period, marker=markers, answered=answered)


def test_load_runs_splits_by_experiment(two_experiment_bag):
    runs = rundata.load_runs(two_experiment_bag)
    assert [r.marker["experiment"] for r in runs] == ["friction", "stiffness"]
    assert [r.n for r in runs] == [FRICTION.n_cycles, STIFFNESS.n_cycles]
    np.testing.assert_array_equal(runs[1].command, STIFFNESS.commands_rad_s)
    assert runs[1].stamp_ns[0] == (FRICTION.n_cycles + GAP) * 1_000_000
    assert "holds 2 experiments" in runs[0].notes[0]


def test_identify_all_and_one_experiment_of_a_shared_bag(two_experiment_bag, tmp_path, capsys):
    out = tmp_path / "all"
    assert identify_main.main([str(two_experiment_bag), "-o", str(out), "-q", "--no-report"]) == 0
    summary = yaml.safe_load((out / "identification.yaml").read_text())["identification"]
    assert [e["experiment"] for e in summary] == ["friction", "stiffness"] and all(e["ok"] for e in summary)
    assert all(e["closed_loop"]["nrmse_identified"] < 0.01 for e in summary)
    one = tmp_path / "one"
    assert identify_main.main([str(two_experiment_bag), "--experiment", "stiffness", "-o", str(one), "-q",
                               "--no-validate", "--no-report"]) == 0
    summary = yaml.safe_load((one / "identification.yaml").read_text())["identification"]
    assert [e["experiment"] for e in summary] == ["stiffness"]
    capsys.readouterr()
    assert identify_main.main([str(two_experiment_bag), "--experiment", "motor", "-o", str(tmp_path / "m"),
                               "-q"]) == 2
    err = capsys.readouterr().err
    assert "holds no motor experiment (it holds: friction, stiffness)" in err


def test_progress_bar_on_a_long_bag(two_experiment_bag, tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(rundata, "PROGRESS_MIN_MESSAGES", 10_000)  # the bag has ~90k messages
    rundata.load_runs(two_experiment_bag, progress=lambda f, label: calls.append((f, label)))
    fractions = [f for f, _ in calls]
    assert len(calls) > rundata.READ_WINDOWS and fractions[-1] == 1.0
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False))
    assert identify_main.main([str(two_experiment_bag), "--experiment", "friction", "-o", str(tmp_path),
                               "--no-validate", "--no-report"]) == 0
    err = capsys.readouterr().err
    assert "reading two: 0 %" in err and "reading two: 100 %" in err


def test_progress_bar_renders():
    pipe = io.StringIO()
    bar = ProgressBar(pipe)
    for i in range(11):
        bar(i / 10, "reading x")
    assert pipe.getvalue().splitlines() == [f"reading x: {p} %" for p in (0, 25, 50, 75, 100)]

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Tty()
    bar = ProgressBar(tty, width=10)
    bar(0.5, "r")
    bar(1.0, "r")
    assert tty.getvalue() == "\rr [#####-----]  50.0 %\rr [##########] 100.0 %\n"
    lines: list[str] = []
    log = LogProgress(lines.append)
    for i in range(21):
        log(i / 20, "reading y")
    assert lines == [f"reading y: {p} %" for p in (0, 25, 50, 75, 100)]


def test_excite_offline_writes_the_bag_identify_reads(tmp_path, capsys):
    bag = tmp_path / "fr"
    assert excite_main.main(["--experiment", "friction", "--velocities", "1", "5", "10", "--max-leg-s", "1",
                             "--offline", "-o", str(bag)]) == 0
    run = rundata.load_run(bag)
    np.testing.assert_array_equal(run.command, FRICTION.commands_rad_s)
    assert excite_main.main(["--experiment", "friction", "--offline", "-o", str(bag)]) == 2
    assert "exists already" in capsys.readouterr().err
    assert excite_main.main(["--experiment", "motor", "--velocities", "3", "--offline", "-o", str(tmp_path / "x")]) == 2
    assert "--velocities do(es) not apply to the motor experiment" in capsys.readouterr().err
