"""End to end through ROS: ``ros2 run jlo_sim plant`` + ``ros2 run jlo_ident excite`` (+ ``ros2 bag
record``) -> bag -> ``identify`` (CLI and node form).

One plant process (non-default motor, ``configuration:=disconnected``) serves the whole module:

* the motor experiment is recorded twice at once, by ``excite --record`` (in-process recorder),
  which must hold every cycle and equal the offline plant core's run of the same excitation
  (lock-step: identical numbers), and by a ``ros2 bag record`` started before ``excite``, which
  must hold the first command and the same numbers;
* ``identify`` recovers the plant's motor parameters from the recorded bag, as a CLI and as a node
  (``--ros-args -p bag:=...``);
* after the experiment the plant's watchdog has tripped: a second ``excite`` refuses to start
  (one line, exit 2) unless ``--reset-fault``; a set-up that does not fit the experiment is refused.
"""

from __future__ import annotations

import math
import select
import time

import numpy as np
import pytest
import yaml
from jlo_ident.core import excitation as ex
from jlo_ident.offline import simulate
from jlo_ident.rundata import load_run
from jlo_msgs_py.bag import BagReader
from rosutil import run_cli, start_process, stop_process

from jlo_ident import identify_main
from jlo_msgs_py import topics

pytestmark = pytest.mark.e2e

MOTOR = {"tf_a1_per_s": 800.0, "tf_a0_per_s2": 3.0e5, "acceleration_limit_rad_s2": 20000.0}
LEVELS = ("100", "250", "2000", "3000")  # 2 linear steps, 2 on the acceleration plateau: 2.4 s


@pytest.fixture(scope="module")
def plant():
    args = ["ros2", "run", "jlo_sim", "plant", "--ros-args", "-p", "configuration:=disconnected"]
    for k, v in MOTOR.items():
        args += ["-p", f"motor.{k}:={v}"]
    proc = start_process(args)
    yield proc
    out = stop_process(proc)
    assert "Traceback" not in out, out


@pytest.fixture(scope="module")
def motor_bags(plant, tmp_path_factory):
    root = tmp_path_factory.mktemp("ident_node")
    rec = start_process(["ros2", "bag", "record", "-o", str(root / "external"), "/jlo/state", "/jlo/command",
                         "/jlo/ident/experiment"])
    seen: list[str] = []
    try:
        # as a user does: start excite once the recorder runs (it then subscribes to /jlo/command
        # when it discovers excite's publisher, and excite waits for it: --subscribers 2, the plant
        # and this recorder; excite's own --record recorder is in-process and waited for apart)
        assert wait_for_line(rec, "subscribed to /jlo/state", seen, timeout_s=60), "".join(seen)
        run = run_cli(["ros2", "run", "jlo_ident", "excite", "--experiment", "motor", "--levels-rpm", *LEVELS,
                       "--record", str(root / "internal"), "--subscribers", "2"], timeout_s=120)
    finally:
        rec_out = "".join(seen) + stop_process(rec)
    assert run.returncode == 0, run.stderr
    assert "excite: done: answered" in run.stderr
    assert "Traceback" not in rec_out, rec_out
    return root, run.stderr


def wait_for_line(proc, text: str, seen: list[str], timeout_s: float) -> bool:
    """Read ``proc``'s output until a line holds ``text`` (False: the process ended or timed out)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        ready, _, _ = select.select([proc.stdout], [], [], 0.1)
        if ready:
            line = proc.stdout.readline()
            seen.append(line)
            if text in line:
                return True
    return False


def offline_run():
    exc = ex.motor_steps(levels_rpm=tuple(float(v) for v in LEVELS))
    params, res = simulate(exc, {"motor": MOTOR})
    return exc, res


def test_the_excite_recording_holds_the_offline_run(motor_bags):
    root, _ = motor_bags
    exc, res = offline_run()
    run = load_run(root / "internal")
    assert run.marker is not None and run.marker["experiment"] == "motor"
    assert run.n == exc.n_cycles  # no cycle lost: the in-process recorder runs in lock-step with excite
    # the plant node started at rest at cycle 0 and waited in lock-step: identical numbers
    assert int(run.marker["first_cycle"]) == 0 and run.stamp_ns[0] == 0
    np.testing.assert_array_equal(run.command, exc.commands_rad_s)
    got = np.column_stack([run.theta_m, run.theta_e, run.dtheta_m, run.dtheta_e, run.tau_m, run.tau_s])
    np.testing.assert_array_equal(got, res.outputs[: exc.n_cycles, :6])


def test_the_external_recorder_has_the_first_commands(motor_bags):
    """``ros2 bag record`` started before excite: excite's --subscribers 2 wait lets it subscribe to
    /jlo/command before the first command. (A separate recorder process is not paced by the
    lock-step: on a starved machine it can lose cycles later on, as the plant's publishers keep 10
    messages, so only what it holds is compared.)"""
    root, _ = motor_bags
    exc, res = offline_run()
    with BagReader(root / "external") as bag:
        state = bag.topic_arrays(topics.STATE)
        cmd = bag.topic_arrays(topics.COMMAND)
        assert len(bag.topic_arrays(topics.IDENT_EXPERIMENT)) >= 1
    c_stamp, c_first = np.unique(cmd.stamp_ns, return_index=True)
    cycles = c_stamp // 1_000_000
    assert cycles[0] == 0  # the first command is in the bag
    inside = cycles < exc.n_cycles
    np.testing.assert_array_equal(cmd["motor_velocity_command_rad_s"][c_first][inside],
                                  exc.commands_rad_s[cycles[inside]])
    s_stamp, s_first = np.unique(state.stamp_ns, return_index=True)
    k = s_stamp // 1_000_000
    sel = k < exc.n_cycles
    assert sel.sum() > exc.n_cycles // 4
    np.testing.assert_array_equal(state["measurement"][s_first][sel], res.outputs[k[sel], :6])


def test_identify_recovers_the_plants_motor(motor_bags, tmp_path):
    root, _ = motor_bags
    code = identify_main.main([str(root / "internal"), "--experiment", "motor", "-o", str(tmp_path), "-q",
                               "--no-report"])
    assert code == 0
    m = yaml.safe_load((tmp_path / "identified.yaml").read_text())["/**/plant"]["ros__parameters"]["motor"]
    assert math.sqrt(m["tf_a0_per_s2"]) == pytest.approx(math.sqrt(MOTOR["tf_a0_per_s2"]), rel=0.05)
    zeta = m["tf_a1_per_s"] / (2 * math.sqrt(m["tf_a0_per_s2"]))
    assert zeta == pytest.approx(MOTOR["tf_a1_per_s"] / (2 * math.sqrt(MOTOR["tf_a0_per_s2"])), rel=0.05)
    assert m["acceleration_limit_rad_s2"] == pytest.approx(MOTOR["acceleration_limit_rad_s2"], rel=0.02)
    summary = yaml.safe_load((tmp_path / "identification.yaml").read_text())["identification"]
    assert summary[0]["closed_loop"]["nrmse_identified"] < 0.01


def test_identify_as_a_node(motor_bags, tmp_path):
    root, _ = motor_bags
    out = tmp_path / "node_out"
    proc = run_cli(["ros2", "run", "jlo_ident", "identify", "--ros-args", "-p", f"bag:={root / 'internal'}",
                    "-p", f"output_dir:={out}", "-p", "experiment:=motor", "-p", "report:=false"], timeout_s=120)
    assert proc.returncode == 0, proc.stderr
    assert "motor.second_order: ok" in proc.stderr
    assert (out / "identified.yaml").exists() and not (out / "report.md").exists()
    bad = run_cli(["ros2", "run", "jlo_ident", "identify", "--ros-args", "-p", f"bag:={tmp_path / 'none'}"],
                  timeout_s=60)
    assert bad.returncode == 2 and "does not exist" in bad.stderr and "Traceback" not in bad.stderr


def test_faulted_plant_and_wrong_setup_are_refused(motor_bags, tmp_path):
    # motor_bags ran first: nobody answers the plant since, its watchdog has tripped
    again = ["ros2", "run", "jlo_ident", "excite", "--experiment", "motor", "--levels-rpm", "100"]
    proc = run_cli(again, timeout_s=60)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("excite: error:") and "in fault" in last and "--reset-fault" in last
    assert "Traceback" not in proc.stderr
    proc = run_cli([*again, "--reset-fault", "--record", str(tmp_path / "again")], timeout_s=60)
    assert proc.returncode == 0, proc.stderr
    assert "cleared" in proc.stderr
    run = load_run(tmp_path / "again")
    assert run.n == ex.motor_steps(levels_rpm=(100.0,)).n_cycles and float(np.max(run.dtheta_m)) > 5.0
    wrong = run_cli(["ros2", "run", "jlo_ident", "excite", "--experiment", "stiffness"], timeout_s=60)
    assert wrong.returncode == 2
    assert "plant set-up does not fit: configuration is 'disconnected'" in wrong.stderr


def test_plant_survived_all_of_it(plant):
    assert plant.poll() is None, plant.stdout.read() if plant.stdout else ""
