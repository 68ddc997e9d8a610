"""Register the jlo packages in a venv's ament index, laid out as colcon's install step lays it out.

pip's editable install neither installs ``data_files`` nor puts console scripts under
``lib/<pkg>``, so this does it, the way ``colcon build --symlink-install`` does for an ament_python
package: every ``data_files`` entry of the package's ``setup.py`` (read from the file itself, so
the two cannot drift apart) becomes a real directory under the prefix holding one symlink per
source file, and every console script gets an entry in ``lib/<pkg>/``. Never a directory symlink:
upstream tools walk these directories with ``os.walk`` (ros2launch finds
``share/<pkg>/launch/*.launch.xml`` so), which does not follow directory symlinks.

Idempotent: links this script made before and no longer wants are removed, as is an older
directory symlink in the place of a directory.

    python scripts/register_ament.py PREFIX REPO
"""

from __future__ import annotations

import os
import runpy
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES = ("jlo_msgs_py", "jlo_model", "jlo_device", "jlo_sim", "jlo_controller", "jlo_ident", "jlo_hw")


def data_files(package_dir: Path) -> list[tuple[str, list[str]]]:
    """The ``data_files`` argument ``package_dir/setup.py`` passes to ``setup()`` (run, not parsed,
    with ``setup`` captured; relative globs resolve in the package directory, as for setuptools)."""
    import setuptools

    captured: dict[str, Any] = {}
    real_setup = setuptools.setup
    cwd = os.getcwd()
    setuptools.setup = lambda **kwargs: captured.update(kwargs)  # type: ignore[assignment]
    try:
        os.chdir(package_dir)
        runpy.run_path(str(package_dir / "setup.py"), run_name="__main__")
    finally:
        os.chdir(cwd)
        setuptools.setup = real_setup
    return [(dest, list(sources)) for dest, sources in captured.get("data_files", [])]


def _real_dir(path: Path) -> None:
    """``path`` as a real directory (an older directory symlink in its place is removed)."""
    if path.is_symlink():
        path.unlink()
    path.mkdir(parents=True, exist_ok=True)


def _link(target: Path, link: Path) -> None:
    if link.is_symlink() or link.is_file():
        link.unlink()
    link.symlink_to(target)


def install_data_files(root: Path, package_dir: Path) -> set[Path]:
    """Per-file links for every data file of the package; returns the links it made."""
    made: set[Path] = set()
    for dest, sources in data_files(package_dir):
        current = root
        for part in Path(dest).parts:  # every level a real directory, from the prefix down
            current = current / part
            _real_dir(current)
        for source in sources:
            src = (package_dir / source).resolve()
            link = current / src.name
            _link(src, link)
            made.add(link)
    return made


def remove_stale_links(share: Path, keep: set[Path]) -> None:
    """Links under ``share`` that point into nothing or that a newer layout no longer wants."""
    if not share.is_dir() or share.is_symlink():
        return
    for dirpath, _dirs, files in os.walk(share):
        for name in files:
            path = Path(dirpath) / name
            if path.is_symlink() and path not in keep:
                path.unlink()


def install_executables(root: Path, pkg: str) -> None:
    """``lib/<pkg>/<exe>`` for every console script of ``pkg`` (what ``ros2 run`` looks up)."""
    libdir = root / "lib" / pkg
    _real_dir(libdir)
    for old in libdir.iterdir():
        if old.is_symlink() or old.is_file():
            old.unlink()
    try:
        eps = metadata.distribution(pkg).entry_points
    except metadata.PackageNotFoundError:
        return
    for ep in eps:
        if ep.group != "console_scripts":
            continue
        script = root / "bin" / ep.name
        target = libdir / ep.name
        if script.exists():
            target.symlink_to(script)
        else:  # scripts installed elsewhere: write a launcher of our own
            target.write_text(f"#!{sys.executable}\nfrom {ep.module} import {ep.attr}\n"
                              f"raise SystemExit({ep.attr}())\n")
            os.chmod(target, 0o755)


def main(prefix: str, repo: str) -> None:
    root = Path(prefix)
    for pkg in PACKAGES:
        package_dir = Path(repo) / pkg
        made = install_data_files(root, package_dir)
        remove_stale_links(root / "share" / pkg, made)
        install_executables(root, pkg)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
