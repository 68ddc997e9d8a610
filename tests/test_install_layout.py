"""The venv's ament registration (scripts/register_ament.py) is laid out as colcon's install step
lays it out: real directories holding the data files (or per-file links), never a directory
symlink, so tools that walk ``share/<pkg>`` with ``os.walk`` (ros2launch looks launch files up so,
without following links) find the launch files, configs and executables by package name."""

from __future__ import annotations

import os
import runpy
import sys
from pathlib import Path

import pytest
from rosutil import REPO

register = runpy.run_path(str(REPO / "scripts" / "register_ament.py"), run_name="register_ament")
PACKAGES = register["PACKAGES"]


def directory_symlinks(root: Path) -> list[Path]:
    found = []
    for dirpath, dirs, _files in os.walk(root):
        found += [Path(dirpath) / d for d in dirs if (Path(dirpath) / d).is_symlink()]
    return found


def walk_files(root: Path) -> set[str]:
    """Relative paths ``os.walk`` reaches under ``root`` as ros2launch walks it (no link following)."""
    return {str((Path(d) / f).relative_to(root)) for d, _dirs, files in os.walk(root) for f in files}


@pytest.fixture(scope="module")
def prefix(tmp_path_factory):
    root = tmp_path_factory.mktemp("prefix")
    # An older layout (a directory symlink where colcon makes a directory) is replaced, not kept.
    (root / "share" / "jlo_controller").mkdir(parents=True)
    (root / "share" / "jlo_controller" / "launch").symlink_to(REPO / "jlo_controller" / "launch")
    register["main"](str(root), str(REPO))
    return root


def test_no_directory_symlinks_anywhere_in_the_registered_prefix(prefix):
    assert directory_symlinks(prefix) == []


def test_os_walk_finds_the_launch_files_and_configs_by_package(prefix):
    share = prefix / "share" / "jlo_controller"
    files = walk_files(share)
    for launch in sorted((REPO / "jlo_controller" / "launch").glob("*.launch.xml")):
        assert f"launch/{launch.name}" in files
    for config in sorted((REPO / "jlo_controller" / "jlo_controller" / "config").glob("*.yaml")):
        assert f"config/{config.name}" in files
        assert (share / "config" / config.name).read_bytes() == config.read_bytes()
    assert "config/plant.yaml" in walk_files(prefix / "share" / "jlo_sim")
    for pkg in PACKAGES:
        assert "package.xml" in walk_files(prefix / "share" / pkg)
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()


def test_every_data_file_of_setup_py_is_installed_where_setup_py_says(prefix):
    for pkg in PACKAGES:
        for dest, sources in register["data_files"](REPO / pkg):
            assert sources, (pkg, dest)
            for source in sources:
                installed = prefix / dest / Path(source).name
                assert installed.is_file() and not installed.parent.is_symlink(), installed


def test_executables_are_under_lib_pkg(prefix):
    from importlib import metadata

    seen = 0
    for pkg in PACKAGES:
        libdir = prefix / "lib" / pkg
        assert libdir.is_dir() and not libdir.is_symlink()
        scripts = {ep.name for ep in metadata.distribution(pkg).entry_points if ep.group == "console_scripts"}
        assert {p.name for p in libdir.iterdir()} == scripts, pkg
        assert all(os.access(libdir / name, os.X_OK) for name in scripts)
        seen += len(scripts)
    assert seen >= 14  # plant, the controllers, manager, switch, reference, excite, identify, ros2 ...


def test_registering_again_keeps_the_layout_and_drops_stale_links(prefix):
    stale = prefix / "share" / "jlo_controller" / "launch" / "gone.launch.xml"
    stale.symlink_to(REPO / "jlo_controller" / "launch" / "stack.launch.xml")
    register["main"](str(prefix), str(REPO))
    assert not stale.exists() and not stale.is_symlink()
    assert "launch/stack.launch.xml" in walk_files(prefix / "share" / "jlo_controller")
    assert directory_symlinks(prefix) == []


def test_the_venv_itself_is_registered_so():
    # scripts/setup.sh registered this venv (sys.prefix) with the same script.
    root = Path(sys.prefix)
    for pkg in PACKAGES:
        assert directory_symlinks(root / "share" / pkg) == [], pkg
    assert "launch/stack.launch.xml" in walk_files(root / "share" / "jlo_controller")
