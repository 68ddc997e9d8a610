"""A ``--params-file`` that is missing or not a readable file is refused in one line that says so,
exit code 2, by every entry point that hands its arguments to rcl (rcl itself reports it as a YAML
parser error with its C source location)."""

from __future__ import annotations

from pathlib import Path

import pytest
from jlo_controller.ros_common import init_ros
from jlo_device.startup import run_device
from jlo_msgs_py.foxglove import main as foxglove_main
from rosutil import start_process, stop_process

from jlo_controller import switch_cli
from jlo_ident import excite_main


def _never(*_args):
    raise AssertionError("the node must not be built")


def _entry_points(params: Path):
    ros_args = ["--ros-args", "--params-file", str(params)]
    return {
        "plant": lambda: run_device("plant", "usage", ["plant", *ros_args], _never, _never),
        "pd_star": lambda: init_ros("pd_star", ["pd_star", *ros_args], "usage")[0],
        "excite": lambda: excite_main.main(["--experiment", "motor", *ros_args]),
        "switch": lambda: switch_cli.main(["switch", "feedback_linearizing", *ros_args]),
        "foxglove_bridge": lambda: foxglove_main.main(["foxglove_bridge", *ros_args]),
    }


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_an_unusable_params_file_is_named_in_one_line_exit_2(kind, tmp_path, capsys) -> None:
    params = tmp_path / "my_plant.yaml"
    if kind == "directory":
        params.mkdir()
    expected = "does not exist" if kind == "missing" else "is not a readable file"
    for prog, call in _entry_points(params).items():
        assert call() == 2, prog
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines == [f"{prog}: error: params file '{params}' {expected}"], (prog, lines)


def test_a_malformed_params_file_keeps_rcls_own_message(tmp_path, capsys) -> None:
    params = tmp_path / "bad.yaml"
    params.write_text("plant: [unclosed\n")
    for prog, call in _entry_points(params).items():
        assert call() == 2, prog
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), (prog, lines)
        assert "does not exist" not in lines[0] and "params file" in lines[0].lower(), (prog, lines)


@pytest.mark.e2e
def test_the_plant_executable_names_a_missing_params_file(tmp_path) -> None:
    """``ros2 run jlo_sim plant --ros-args --params-file my_plant.yaml`` as the README has it."""
    missing = tmp_path / "my_plant.yaml"
    proc = start_process(["ros2", "run", "jlo_sim", "plant", "--ros-args", "--params-file", str(missing),
                          "-p", "node.mode:=realtime"])
    try:
        proc.wait(timeout=60)
    finally:
        out = stop_process(proc)
    assert proc.returncode == 2, out
    assert out.strip().splitlines() == [f"plant: error: params file '{missing}' does not exist"], out
