"""Round trip: plant with known, non-default parameters -> excitation -> bag -> identify -> parameters.

The bags are written with the bag library's writer from offline runs of the plant core
(jlo_ident.offline.write_bag: identical numbers to a lock-step ROS recording, see
test_ident_node.py for a bag recorded from the real plant node), then ``identify`` (its CLI entry
point, in-process) reads them back. Tolerances: docs/identification.md.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from jlo_ident.bagwrite import write_run_bag
from jlo_ident.core import excitation as ex
from jlo_ident.offline import simulate, write_bag
from jlo_ident.params_io import PLANT_NODE_SHELL_GROUPS, plant_params_from
from jlo_model.params import load_plant_params
from jlo_msgs_py.config import load
from jlo_sim.core.plant import DEFAULT_PARAMS_FILE

from jlo_ident import identify_main

TRUE = {
    "motor": {"tf_a1_per_s": 800.0, "tf_a0_per_s2": 3.0e5, "acceleration_limit_rad_s2": 20000.0},
    "spring": {"power_law_k": 6.0e4, "power_law_p": 1.75},
    # the transmission ratio is not identified: identify takes it from --base-params (this file)
    "load": {"model": "power_law", "power_law_k": 2.0e6, "power_law_p": 1.8, "transmission_ratio": 0.3,
             "deflection_limit_m": 0.002},
    "friction": {"alpha0_n": 20.0, "alpha1_n": 15.0, "alpha2_n_s_m": 40.0, "stribeck_velocity_m_s": 0.002},
}
NOISE = {"sensors": {"enabled": True, "seed": 11, "loadcell_noise_std_nm": 0.05, "motor_encoder_counts_per_rev": 4096}}
EXPERIMENTS = {
    "motor": ex.motor_steps(),
    "stiffness": ex.motor_side_stiffness(sine_amplitudes_rad_s=(5.0,), constant_velocities_rad_s=(5.0, 10.0),
                                         travel_rad=45.0),
    "load": ex.load_side(40.0),
    "friction": ex.friction_velocities(max_leg_s=2.0),
}


def plant_file(path: Path, *extra: dict) -> Path:
    doc: dict = {}
    for part in (TRUE, *extra):
        for grp, vals in part.items():
            doc.setdefault(grp, {}).update(vals)
    path.write_text(yaml.safe_dump({"plant": {"ros__parameters": doc}}))
    return path


@pytest.fixture(scope="module", params=["noise_free", "sensor_noise"])
def identified(request, tmp_path_factory):
    """Bags of all four experiments, identified in one call of the CLI."""
    root = tmp_path_factory.mktemp(request.param)
    pfile = plant_file(root / "plant.yaml", *([NOISE] if request.param == "sensor_noise" else []))
    bags = [str(write_bag(root / name, exc, pfile)) for name, exc in EXPERIMENTS.items()]
    out = root / "out"
    report = [] if request.param == "noise_free" else ["--no-report"]  # plots are checked once
    code = identify_main.main([*bags, "-o", str(out), "--base-params", str(pfile), "-q", *report])
    assert code == 0
    return request.param, out, pfile


def test_parameters_recovered(identified):
    kind, out, _ = identified
    params = plant_params_from(DEFAULT_PARAMS_FILE, out / "identified.yaml")  # as the plant node loads it
    m = params.motor
    assert math.sqrt(m.tf_a0_per_s2) == pytest.approx(math.sqrt(3.0e5), rel=0.05)  # omega_n
    assert m.damping_ratio == pytest.approx(800.0 / (2 * math.sqrt(3.0e5)), rel=0.05)  # zeta
    assert m.acceleration_limit_rad_s2 == pytest.approx(20000.0, rel=0.02)
    k_tol, p_tol = (0.05, 0.05)
    assert params.spring.power_law_k == pytest.approx(6.0e4, rel=k_tol)
    assert params.spring.power_law_p == pytest.approx(1.75, rel=p_tol)
    load_k_tol, load_p_tol = (0.05, 0.05) if kind == "noise_free" else (0.10, 0.03)
    assert params.load.power_law_k == pytest.approx(2.0e6, rel=load_k_tol)
    assert params.load.power_law_p == pytest.approx(1.8, rel=load_p_tol)
    fr = params.friction
    assert fr.alpha0_n + fr.alpha1_n == pytest.approx(35.0, rel=0.02)
    assert fr.stribeck_velocity_m_s == pytest.approx(0.002, rel=0.02 if kind == "noise_free" else 0.10)
    if kind == "noise_free":
        assert fr.alpha2_n_s_m == pytest.approx(40.0, rel=0.02)
    # keys that were not identified keep the plant file's values
    assert params.load.deflection_limit_m == load_plant_params().load.deflection_limit_m
    assert params.motor.velocity_limit_rad_s == 628.0


def test_fit_errors_and_closed_loop(identified):
    kind, out, _ = identified
    summary = yaml.safe_load((out / "identification.yaml").read_text())["identification"]
    by_exp = {e["experiment"]: e for e in summary}
    assert set(by_exp) == {"motor", "stiffness", "load", "friction"}
    assert all(e["ok"] for e in summary)
    fits = {f["name"]: f for e in summary for f in e["fits"]}
    assert fits["motor.second_order"]["fit_error"] > 0 and fits["motor.third_order"]["fit_error"] > 0
    for name in ("spring.polynomial", "load.polynomial"):
        assert fits[name]["mean_estimation_nrmse"] < 0.03 and fits[name]["mean_validation_nrmse"] < 0.03
        assert len(fits[name]["folds"]) == 5
    limit = 0.01 if kind == "noise_free" else 0.05
    for e in summary:
        assert e["closed_loop"]["nrmse_identified"] < limit, e["experiment"]


def test_files_load_in_the_plant_and_the_controller(identified):
    kind, out, pfile = identified
    full = load_plant_params(out / "plant_identified.yaml")
    merged = load_plant_params(pfile, out / "identified.yaml")
    assert full == merged
    from jlo_sim.node import NODE_GROUPS, load_config

    assert PLANT_NODE_SHELL_GROUPS == NODE_GROUPS
    node_plant, _shell = load_config(DEFAULT_PARAMS_FILE, out / "identified.yaml")  # the plant node's loader
    assert node_plant.spring == full.spring
    from jlo_controller.core.feedback_linearizing import FeedbackLinearizingParams

    ctrl = load(FeedbackLinearizingParams, out / "identified.yaml", node_name="feedback_linearizing")
    assert ctrl.model.spring.power_law_k == full.spring.power_law_k
    assert ctrl.model.load.power_law_p == full.load.power_law_p
    # the controller's load model is the plant's, with the base's (not identified) ratio and bound
    assert ctrl.model.load == full.load
    assert full.load.transmission_ratio == 0.3 and full.load.deflection_limit_m == 0.002
    if kind != "noise_free":
        return
    report = (out / "report.md").read_text()
    for png in ("motor_steps.png", "motor_bode.png", "motor_acceleration.png", "stiffness_motor.png",
                "stiffness_load.png", "friction.png", "closed_loop_motor.png"):
        assert f"({png})" in report and (out / png).stat().st_size > 1000


# ---- bad data: one line, exit 2 ---------------------------------------------------------------
@pytest.fixture(scope="module")
def motor_bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("motor") / "motor", ex.motor_steps(levels_rpm=(100.0, 250.0, 2000.0,
                                                                                            3000.0)))


def run_cli(capsys, *args: str) -> tuple[int, str]:
    code = identify_main.main([*args, "-q"])
    err = capsys.readouterr().err
    return code, err


def test_truncated_bag(motor_bag, tmp_path, capsys):
    bag = tmp_path / "cut"
    shutil.copytree(motor_bag, bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    code, err = run_cli(capsys, str(bag), "-o", str(tmp_path / "o"))
    assert code == 2
    assert err.startswith("identify: error:") and "incomplete" in err and len(err.strip().splitlines()) == 1


def test_not_a_bag_and_missing_topic(tmp_path, capsys):
    code, err = run_cli(capsys, str(tmp_path / "nothing"), "-o", str(tmp_path / "o"))
    assert code == 2 and "does not exist" in err
    from jlo_msgs_py.bag.writer import BagWriter

    with BagWriter(tmp_path / "wrong") as w:
        w.add_topic("/jlo/reference", "sensor_msgs/msg/JointState")
    code, err = run_cli(capsys, str(tmp_path / "wrong"), "-o", str(tmp_path / "o"))
    assert code == 2 and "/jlo/state is not in the bag" in err


def test_constant_signals(tmp_path, capsys):
    # the load experiment on a locked ankle: nothing moves
    exc = ex.load_side(25.0)
    params, res = simulate(ex.motor_steps(levels_rpm=(100.0,)), {"configuration": "connected",
                                                                 "gait": {"mode": "locked"}})
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    locked = load_plant_params({"gait": {"mode": "locked"}})
    r = run_open_loop(Plant(locked), exc.commands_rad_s)
    write_run_bag(tmp_path / "still", r.outputs, r.commands, locked.control_period_ns)
    code, err = run_cli(capsys, str(tmp_path / "still"), "-o", str(tmp_path / "o"))
    assert code == 2 and "load" in err and "no excitation in ankle angle" in err
    code, err = run_cli(capsys, str(tmp_path / "still"), "--experiment", "motor", "-o", str(tmp_path / "o"))
    assert code == 2 and "no velocity steps" in err


def test_nans_in_the_bag(tmp_path, capsys):
    exc = EXPERIMENTS["stiffness"]
    params, res = simulate(exc)
    y = res.outputs.copy()
    y[1234, 5] = np.nan  # one loadcell sample
    write_run_bag(tmp_path / "nan", y, res.commands, params.control_period_ns)
    code, err = run_cli(capsys, str(tmp_path / "nan"), "--experiment", "stiffness", "-o", str(tmp_path / "o"))
    assert code == 2 and "spring torque tau_s contains 1 NaN/inf samples" in err


def test_bad_options(motor_bag, tmp_path, capsys):
    code, err = run_cli(capsys, str(motor_bag), "--base-params", str(tmp_path / "none.yaml"), "-o", str(tmp_path))
    assert code == 2 and "cannot read parameter file" in err
    with pytest.raises(SystemExit) as info:
        identify_main.main([str(motor_bag), "--experiment", "wobble"])
    assert info.value.code == 2


def test_executable_prints_one_line_and_no_traceback(motor_bag, tmp_path):
    bag = tmp_path / "cut"
    shutil.copytree(motor_bag, bag)
    (bag / "metadata.yaml").unlink()
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:-300])
    exe = Path(sys.executable).parent / "identify"
    proc = subprocess.run([str(exe), str(bag), "-o", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("identify: error:")
