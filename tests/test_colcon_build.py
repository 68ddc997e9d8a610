"""A ROS user's path: ``colcon build`` of ros2_ws, ``source install/setup.bash``, ``ros2 run``.

colcon is the venv's (colcon-common-extensions from PyPI); build, install and log bases are in
tmp_path, so the work tree is untouched. The plant started from the install tree must be the
install tree's code and must publish /jlo/state.
"""

from __future__ import annotations

import os
import runpy
import shlex
import subprocess
from pathlib import Path

import pytest
from rosutil import REPO, VENV_BIN, make_executor, ros_env, spin_until, stop_process

pytestmark = pytest.mark.e2e


# What colcon writes for its own environment set-up, beside the package's files.
COLCON_OWN = ("hook", "package.bash", "package.dsv", "package.ps1", "package.sh", "package.zsh")


def layout(root: Path) -> tuple[set[str], set[str]]:
    """(files, real directories) ``os.walk`` reaches under ``root``, without following links."""
    files: set[str] = set()
    dirs: set[str] = set()
    for dirpath, subdirs, names in os.walk(root):
        rel = Path(dirpath).relative_to(root)
        dirs.update(str(rel / d) for d in subdirs if not (Path(dirpath) / d).is_symlink())
        files.update(str(rel / n) for n in names)
    return files, dirs


def sourced(install: Path, command: str) -> list[str]:
    return ["bash", "-c", f"source {shlex.quote(str(install / 'setup.bash'))} && {command}"]


def test_colcon_build_then_run_the_plant_from_the_install_tree(ros_context, tmp_path):
    from jlo_sim.node import qos_profile
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from jlo_msgs_py import topics

    install = tmp_path / "install"
    build = subprocess.run(
        [str(VENV_BIN / "colcon"), "--log-base", str(tmp_path / "log"), "build",
         "--build-base", str(tmp_path / "build"), "--install-base", str(install),
         "--base-paths", str(REPO / "ros2_ws" / "src")],
        cwd=REPO / "ros2_ws", env=ros_env(), capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    assert f"{len(list((REPO / 'ros2_ws' / 'src').iterdir()))} packages finished" in build.stdout
    assert (install / "jlo_sim" / "lib" / "jlo_sim" / "plant").is_file()
    assert (install / "jlo_sim" / "share" / "jlo_sim" / "config" / "plant.yaml").is_file()

    # The venv's registration (scripts/register_ament.py) has colcon's layout: every file colcon
    # installs under share/<pkg> and lib/<pkg> is reachable by os.walk there too, in real directories.
    venv_like = tmp_path / "registered"
    register = runpy.run_path(str(REPO / "scripts" / "register_ament.py"), run_name="register_ament")
    register["main"](str(venv_like), str(REPO))
    for pkg in register["PACKAGES"]:
        for sub in (Path("share") / pkg, Path("lib") / pkg):
            theirs, their_dirs = layout(install / pkg / sub)
            ours, our_dirs = layout(venv_like / sub)
            theirs = {f for f in theirs if f.split("/")[0] not in COLCON_OWN}
            their_dirs = {d for d in their_dirs if d.split("/")[0] not in COLCON_OWN}
            assert theirs <= ours, (pkg, sub, sorted(theirs - ours))
            assert sub.parts[0] == "lib" or "package.xml" in theirs, (pkg, sorted(theirs))  # a real tree
            assert their_dirs <= our_dirs, (pkg, sub, sorted(their_dirs - our_dirs))

    where = subprocess.run(sourced(install, "ros2 pkg prefix jlo_sim && python -c 'import jlo_sim; "
                                            "print(jlo_sim.__file__)'"),
                           env=ros_env(), capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr
    prefix, module = where.stdout.split()
    assert Path(prefix) == install / "jlo_sim"
    assert Path(module).is_relative_to(install)  # the install tree's code, not the work tree's

    states: list = []
    listener = Node("colcon_listener", context=ros_context)
    listener.create_subscription(JointState, topics.STATE, states.append, qos_profile(topics.CYCLE_QOS))
    ex = make_executor(ros_context, listener, events=True)
    params = install / "jlo_sim" / "share" / "jlo_sim" / "config" / "plant.yaml"
    proc = subprocess.Popen(sourced(install, f"exec ros2 run jlo_sim plant --ros-args --params-file {params} "
                                             "-p node.lockstep_resend_timeout_s:=0.01"),
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # No controller: the plant sits at cycle 0 and re-sends its state until one answers.
        assert spin_until(ex, lambda: len(states) >= 3 or proc.poll() is not None, timeout_s=120.0)
    finally:
        out = stop_process(proc)
        ex.shutdown()
        listener.destroy_node()
    assert len(states) >= 3, out
    assert list(states[0].name) == ["motor", "ankle"]
    assert states[0].header.stamp.sec == 0 and states[0].header.stamp.nanosec == 0
    assert proc.returncode == 0 and "Traceback" not in out, out  # SIGINT: clean shutdown
