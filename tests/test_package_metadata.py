"""Package metadata: every package.xml is a valid format-3 manifest that
catkin_pkg (what colcon, rosdep and bloom read) parses, colcon identifies all the packages as
``ros.ament_python``, and every third-party import of a package is an exec dependency on its
rosdep key (keys as in rosdistro's ``rosdep/python.yaml``)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from rosutil import REPO, VENV_BIN, ros_env

PACKAGES = ("jlo_msgs_py", "jlo_model", "jlo_device", "jlo_sim", "jlo_controller", "jlo_ident", "jlo_hw")

# Top-level module -> rosdep key (rosdistro rosdep/python.yaml) or None where rosdistro has no key
# (the README says so; those come from pip). ROS packages are their own keys.
ROSDEP_KEYS: dict[str, str | None] = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "numba": "python3-numba",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "rosbags": "python3-rosbags-pip",
    "zstandard": None,  # no key in rosdistro (Debian's python3-zstandard is not mapped)
    "lz4": None,  # only to read lz4-compressed bags of other recorders, imported on demand
    "dask": None,  # (experiments.batch, dask.distributed): no key in rosdistro (checked)
    "pyads": None,  # jlo_hw (the ADS client and the emulator's server): no key in rosdistro, pip (pinned)
    "foxglove": None,  # foxglove-sdk (the live view's server, jlo_msgs_py.foxglove): no key in rosdistro
    "ros2cli": None,  # optional: the `ros2` front hands over to it when it is importable
}
ROS_PACKAGES = {"rclpy", "sensor_msgs", "std_msgs", "std_srvs", "diagnostic_msgs", "rosgraph_msgs",
                "lifecycle_msgs", "builtin_interfaces", "geometry_msgs", "rcl_interfaces", "domain_coordinator",
                "rosidl_adapter"}


def _imports(pkg: str) -> set[str]:
    """Top-level names of the modules ``pkg``'s code imports (absolute imports only)."""
    names: set[str] = set()
    for path in (REPO / pkg / pkg).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_catkin_pkg_parses_every_package_xml_and_it_declares_the_imports(pkg):
    from catkin_pkg.package import parse_package

    manifest = parse_package(str(REPO / pkg / "package.xml"))  # raises on malformed XML
    manifest.validate()
    assert manifest.package_format == 3 and manifest.name == pkg
    assert manifest.get_build_type() == "ament_python"
    exec_deps = {d.name for d in manifest.exec_depends}
    missing = []
    for module in sorted(_imports(pkg) - set(PACKAGES)):
        if module in ROS_PACKAGES:
            key: str | None = module
        else:
            assert module in ROSDEP_KEYS, f"{pkg} imports {module}: add its rosdep key to this table and package.xml"
            key = ROSDEP_KEYS[module]
        if key is not None and key not in exec_deps:
            missing.append(key)
    assert not missing, f"{pkg}/package.xml lacks exec_depend {missing}"
    for dep in exec_deps & set(PACKAGES):  # the jlo packages it needs are the ones it imports
        assert dep in _imports(pkg), f"{pkg} declares {dep} but never imports it"


def test_colcon_lists_every_package_as_ament_python():
    res = subprocess.run([str(VENV_BIN / "colcon"), "--log-base", "/dev/null", "list",
                          "--base-paths", str(REPO / "ros2_ws" / "src")],
                         env=ros_env(), capture_output=True, text=True, timeout=120, cwd=REPO)
    assert res.returncode == 0, res.stderr
    rows = {line.split("\t")[0]: line.split("\t")[-1] for line in res.stdout.splitlines() if line.strip()}
    assert rows == {pkg: "(ros.ament_python)" for pkg in PACKAGES}, res.stdout + res.stderr


def test_the_root_folders_hold_the_manifests_colcon_sees():
    for pkg in PACKAGES:
        assert (REPO / "ros2_ws" / "src" / pkg / "package.xml").resolve() == (REPO / pkg / "package.xml").resolve()
    assert Path(REPO / "ros2_ws" / "src").is_dir()
