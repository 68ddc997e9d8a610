"""The ``ros2`` front (jlo_msgs_py.cli) as a user types it: every call is a real subprocess.

The nodes it talks to (the plant, a small lifecycle node) run in this test process, spun by a
background thread, in this test run's isolated DDS domain.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rosutil import REPO, BackgroundSpin, ros_env, run_cli

ROS2 = str(Path(sys.executable).parent / "ros2")


def ros2(*args: str, **env: str):
    return run_cli([ROS2, *args], **env)


def ros2_parallel(*calls: list[str]) -> list[subprocess.CompletedProcess]:
    """Several ``ros2`` calls at once (independent queries); their results in order."""
    procs = [subprocess.Popen([ROS2, *c], env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              cwd=REPO) for c in calls]
    out = []
    for c, p in zip(calls, procs, strict=True):
        stdout, stderr = p.communicate(timeout=120)
        out.append(subprocess.CompletedProcess([ROS2, *c], p.returncode, stdout, stderr))
    return out


def until_output(args: list[str], *needles: str, attempts: int = 5):
    """Discovery is asynchronous: repeat a graph query a few times until all ``needles`` show up."""
    for _ in range(attempts):
        res = ros2(*args)
        if all(n in res.stdout for n in needles):
            return res
    return res


def assert_one_line_error(res, *words: str) -> None:
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0]


def test_run_resolves_through_the_ament_index_and_passes_arguments(tmp_path):
    # A colcon-like prefix on AMENT_PREFIX_PATH: share/ament_index/.../packages/<pkg>, lib/<pkg>/<exe>.
    (tmp_path / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (tmp_path / "share/ament_index/resource_index/packages/demo_pkg").touch()
    exe = tmp_path / "lib/demo_pkg/show_args"
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\nfor a in \"$@\"; do echo \"arg:$a\"; done\n")
    exe.chmod(0o755)
    res = ros2("run", "demo_pkg", "show_args", "one", "--flag", "--ros-args", "-p", "x:=1",
               AMENT_PREFIX_PATH=str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == ["arg:one", "arg:--flag", "arg:--ros-args", "arg:-p", "arg:x:=1"]
    prefix = ros2("pkg", "prefix", "demo_pkg", AMENT_PREFIX_PATH=str(tmp_path))
    assert prefix.stdout.strip() == str(tmp_path)
    # The venv itself is a prefix: the jlo packages resolve without AMENT_PREFIX_PATH.
    env_prefix = ros2("pkg", "prefix", "jlo_sim", AMENT_PREFIX_PATH="")
    assert Path(env_prefix.stdout.strip()) == Path(sys.prefix)
    assert "jlo_sim plant" in ros2("pkg", "executables", "jlo_sim").stdout
    # ros2 run hands --ros-args to the plant: its parameter check answers.
    bad = ros2("run", "jlo_sim", "plant", "--ros-args", "-p", "node.mode:=sideways")
    assert_one_line_error(bad, "node.mode", "sideways")


@pytest.mark.parametrize("args, words", [
    (["nonsense"], ["unknown command", "nonsense"]),
    (["run", "jlo_sim"], ["executable_name"]),
    (["run", "no_such_package", "x"], ["no_such_package", "not found"]),
    (["run", "jlo_sim", "no_such_exe"], ["no_such_exe", "plant"]),
    (["topic", "explode"], ["explode"]),
    (["topic", "echo"], ["topic_name"]),
    (["param", "get", "/plant"], ["parameter_name"]),
    (["lifecycle", "set", "/x"], ["transition"]),
])
def test_user_errors_are_one_line_with_exit_code_2(args, words):
    assert_one_line_error(ros2(*args), *words)


def test_bag_is_delegated_or_reported_missing():
    import importlib.util

    res = ros2("bag", "--help")
    if importlib.util.find_spec("jlo_msgs_py.bag.cli") is None:
        assert res.returncode == 2 and "bag support is missing" in res.stderr
    else:
        assert "Traceback" not in res.stderr


def test_topics_nodes_parameters_and_services_of_a_running_plant(ros_context):
    from jlo_device.drive import FaultReason
    from jlo_sim.node import PlantNode
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node

    # Lock-step without a controller: the plant re-sends state 0 every 20 ms.
    # No controller answers: a long watchdog keeps the drive enabled (below) however slow the
    # service call is on a loaded machine (1 s tripped it between the call and the check).
    plant = PlantNode(context=ros_context, parameter_overrides=_params(node__lockstep_resend_timeout_s=0.02,
                                                                       node__lockstep_watchdog_timeout_s=600.0))
    # a declared parameter without a value (none of the plant's is): `param get` answers "Parameter not set."
    unset = Node("unset_probe", context=ros_context)
    unset.declare_parameter("later", None, ParameterDescriptor(dynamic_typing=True))
    with BackgroundSpin(ros_context, plant, unset):
        names = ("/jlo/state [sensor_msgs/msg/JointState]", "/jlo/command", "/clock", "/jlo/gait/phase",
                 "/jlo/drive/status", "/diagnostics", "/jlo/plant/internals", "/jlo/gait/heel_strike")
        service_names = ("/jlo/drive/enable [std_srvs/srv/SetBool]", "/jlo/drive/reset_fault [std_srvs/srv/Trigger]")
        # Independent queries at once (each is a process that imports rclpy and waits for discovery).
        (listing, nodes, echo, status, hz, got, mode, params, services, srv_type, missing, bad_field,
         no_service, not_set) = ros2_parallel(
            ["topic", "list", "-t"], ["node", "list"], ["topic", "echo", "/jlo/state", "--once"],
            ["topic", "echo", "/jlo/drive/status", "-n", "1"], ["topic", "hz", "/jlo/state", "-n", "1"],
            ["param", "get", "/plant", "motor.acceleration_limit_rad_s2"], ["param", "get", "plant", "gait.mode"],
            ["param", "list", "/plant"], ["service", "list", "-t"], ["service", "type", "/jlo/drive/reset_fault"],
            ["param", "get", "/no_such_node", "x", "--timeout", "1"],
            ["service", "call", "/jlo/drive/enable", "std_srvs/srv/SetBool", "{dta: true}"],
            ["service", "call", "/no/such/service", "std_srvs/srv/Trigger", "--timeout", "0.5"],
            ["param", "get", "/unset_probe", "later"])
        if not all(n in listing.stdout for n in names):  # discovery is asynchronous: ask again
            listing = until_output(["topic", "list", "-t"], *names)
        for name in names:
            assert name in listing.stdout
        if "/plant" not in nodes.stdout.split():
            nodes = until_output(["node", "list"], "/plant")
        assert "/plant" in nodes.stdout.split()

        assert echo.returncode == 0, echo.stderr
        doc = yaml.safe_load(echo.stdout.split("---")[0])
        assert doc["name"] == ["motor", "ankle"] and doc["header"]["stamp"] == {"sec": 0, "nanosec": 0}
        assert len(doc["position"]) == 2 and len(doc["effort"]) == 2
        assert yaml.safe_load(status.stdout.split("---")[0])["message"] == "disabled"  # latched: arrives at once
        assert 'level: "\\x01"' in status.stdout, status.stdout  # a byte field, printed as ros2cli prints it
        assert hz.returncode == 0 and "average rate:" in hz.stdout and "no new messages" not in hz.stdout

        assert got.stdout.strip() == "Double value is: 24678.0"
        assert mode.stdout.strip() == "String value is: normative"
        assert {"motor.velocity_limit_rad_s", "node.mode", "drive.auto_enable", "spring.polynomial_k"} <= \
            set(params.stdout.split())
        assert_one_line_error(missing, "/no_such_node")
        assert (not_set.returncode, not_set.stdout, not_set.stderr) == (0, "Parameter not set.\n", "")

        ok = ros2("param", "set", "/plant", "drive.watchdog_cycles", "33")
        assert ok.returncode == 0 and "Set parameter successful" in ok.stdout
        assert plant.drive.params.watchdog_cycles == 33
        # A value the node refuses: ros2param's line, exit 2 (bad input; ros2param itself exits 0).
        refused, undeclared, wrong_type, read_only = ros2_parallel(
            ["param", "set", "/plant", "drive.watchdog_cycles", "0"],
            ["param", "set", "--timeout", "5", "/plant", "no.such_param", "1"],
            ["param", "set", "/plant", "drive.watchdog_cycles", "abc"],
            ["param", "set", "/plant", "motor.velocity_limit_rad_s", "100.0"])
        assert_one_line_error(refused, "Setting parameter failed: Parameter drive.watchdog_cycles out of range")
        assert_one_line_error(undeclared, "Setting parameter failed: Invalid access to undeclared parameter")
        assert_one_line_error(wrong_type, "Setting parameter failed: Wrong parameter type, expected 'Type.INTEGER'")
        assert_one_line_error(read_only, "Setting parameter failed: Trying to set a read-only parameter")
        assert all(r.stdout == "" for r in (refused, undeclared, wrong_type, read_only))
        assert plant.drive.params.watchdog_cycles == 33

        # The drive's services, as a user without ros2cli calls them.
        if not all(n in services.stdout for n in service_names):
            services = until_output(["service", "list", "-t"], *service_names)
        for name in service_names:
            assert name in services.stdout
        assert srv_type.stdout.strip() == "std_srvs/srv/Trigger"
        assert_one_line_error(bad_field, "no field 'dta'")
        assert_one_line_error(no_service, "/no/such/service", "not available")
        on = ros2("service", "call", "/jlo/drive/enable", "std_srvs/srv/SetBool", "{data: true}")
        assert on.returncode == 0, on.stderr
        assert "SetBool_Request(data=True)" in on.stdout and "success=True" in on.stdout
        assert plant.drive.enabled
        plant.drive.trip(FaultReason.NON_FINITE_COMMAND, "test")
        reset = ros2("service", "call", "/jlo/drive/reset_fault", "std_srvs/srv/Trigger")
        assert reset.returncode == 0 and "fault 'non_finite_command' cleared" in reset.stdout, reset.stdout
        assert not plant.drive.faulted
    unset.destroy_node()
    plant.destroy_node()


def _params(**kw):
    from rclpy.parameter import Parameter

    return [Parameter(k.replace("__", "."), value=v) for k, v in kw.items()]


def test_lifecycle_get_set_list(ros_context):
    from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

    class Managed(LifecycleNode):
        configured = 0

        def on_configure(self, state):
            self.configured += 1
            return TransitionCallbackReturn.SUCCESS

    node = Managed("lc_demo", context=ros_context)
    with BackgroundSpin(ros_context, node):
        # queries that change nothing at once (each call is a process that starts rclpy and waits
        # for discovery); the transition alone, then two calls that only see its result
        got, listing, nodes = ros2_parallel(["lifecycle", "get", "/lc_demo"], ["lifecycle", "list", "lc_demo"],
                                            ["lifecycle", "nodes", "--spin-time", "2"])
        assert got.stdout.strip() == "unconfigured [1]", got.stdout + got.stderr
        assert "- configure [1]" in listing.stdout and "Start: unconfigured" in listing.stdout
        res = ros2("lifecycle", "set", "/lc_demo", "configure")
        assert res.returncode == 0 and res.stdout.strip() == "Transitioning successful"
        assert node.configured == 1
        # a second configure is not available when inactive: refused, the state stays inactive
        got, bad = ros2_parallel(["lifecycle", "get", "/lc_demo"], ["lifecycle", "set", "/lc_demo", "configure"])
        assert got.stdout.strip() == "inactive [2]", got.stdout + got.stderr
        assert_one_line_error(bad, "configure", "activate [3]")
        assert node.configured == 1
        if "/lc_demo" not in nodes.stdout.split():
            nodes = until_output(["lifecycle", "nodes", "--spin-time", "2"], "/lc_demo")
        assert "/lc_demo" in nodes.stdout.split()
    node.destroy_node()


def test_real_ros2cli_takes_over_when_importable(tmp_path):
    # A stand-in package named ros2cli on PYTHONPATH: the front must hand over to it, unchanged.
    pkg = tmp_path / "ros2cli"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "cli.py").write_text("import sys\ndef main():\n    print('real ros2cli', sys.argv[1:])\n    return 7\n")
    env_path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    res = run_cli([ROS2, "topic", "list", "--foo"], PYTHONPATH=env_path)
    assert res.returncode == 7 and res.stdout.strip() == "real ros2cli ['topic', 'list', '--foo']"


STAND_IN_THAT_STOPS_ITS_CHILD = """
import signal, subprocess, sys
def main():
    blocked = sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, []))
    print("blocked", blocked, "python's handler", signal.getsignal(signal.SIGINT) is signal.default_int_handler,
          flush=True)
    child = subprocess.Popen(["sleep", "120"])
    print("child", child.pid, flush=True)
    try:
        child.wait()
    except KeyboardInterrupt:  # what ros2launch does in its way: stop what it started, then exit
        child.terminate()
        child.wait()
        print("stopped its child", flush=True)
        return 3
    return 0
"""


def test_the_real_ros2cli_handles_its_own_signals(tmp_path):
    """A command of the genuine ros2cli handles SIGINT itself (ros2launch stops its processes, then
    exits); the front's signal layer would end the process at once, and the processes ros2launch
    started then ran on (seen with the real ros2launch: exit 0 within 0.01 s, every node left
    running). The stand-in starts a child; a SIGINT to the front's process alone must reach it as
    Python's KeyboardInterrupt, with nothing blocked."""
    pkg = tmp_path / "ros2cli"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "cli.py").write_text(STAND_IN_THAT_STOPS_ITS_CHILD)
    env = ros_env(PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([ROS2, "launch", "some_pkg", "some.launch.xml"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        first = proc.stdout.readline()  # type: ignore[union-attr]
        second = proc.stdout.readline()  # type: ignore[union-attr]
        assert first == "blocked [] python's handler True\n", first + second
        child = int(second.split()[1])
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 3 and "stopped its child" in out, (proc.returncode, out)
    assert not Path(f"/proc/{child}").exists()


@pytest.mark.parametrize("command", ["topic", "service"])
def test_list_flags_count_types_and_hidden_names(command: str, capsys) -> None:
    """``ros2 topic|service list`` share one list verb: -t, -c and -a as ros2cli has them."""
    from jlo_msgs_py.cli import service, topic
    from jlo_msgs_py.cli.common import print_listing

    parser = {"topic": topic._parser, "service": service._parser}[command]()
    listing = [("/_hidden/x", ["std_msgs/msg/String"]), ("/jlo/_internal", ["std_msgs/msg/String"]),
               ("/jlo/state", ["sensor_msgs/msg/JointState"])]
    expected = {(): "/jlo/state\n", ("-t",): "/jlo/state [sensor_msgs/msg/JointState]\n", ("-c",): "1\n",
                ("-c", "-a"): "3\n", ("-a",): "/_hidden/x\n/jlo/_internal\n/jlo/state\n",
                (f"--count-{command}s", f"--include-hidden-{command}s"): "3\n"}
    for flags, out in expected.items():
        assert print_listing(listing, parser.parse_args(["list", *flags])) == 0
        assert capsys.readouterr().out == out, flags


def test_a_reader_that_went_away_ends_the_command_quietly():
    # `ros2 bag info x | head -1`: the reader of stdout closes before the command writes. A C tool
    # dies of SIGPIPE; the front ends the same way (the shell's 141) without a traceback.
    read_end, write_end = os.pipe()
    os.close(read_end)  # no reader at all: the command's first write fails with EPIPE
    try:
        proc = subprocess.run([ROS2, "bag", "info", str(REPO / "bags/pulses_pd_star/bag")], env=ros_env(),
                              stdout=write_end, stderr=subprocess.PIPE, text=True, cwd=REPO, timeout=120)
    finally:
        os.close(write_end)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr


def test_run_of_an_executable_the_package_lacks_is_one_line_naming_what_it_has():
    res = run_cli([ROS2, "run", "jlo_sim", "no_such_exe"])
    assert res.returncode == 2 and res.stderr.strip().splitlines() == [
        "ros2 run: error: no executable 'no_such_exe' in package 'jlo_sim' (found: plant)"], res.stderr
