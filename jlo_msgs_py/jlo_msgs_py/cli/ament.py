"""The ament resource index, as ``ros2 run`` and ``ros2 pkg`` use it.

Prefixes are AMENT_PREFIX_PATH's entries (a sourced ROS install or colcon ``install/``), then the
running Python's ``sys.prefix`` (the venv, where scripts/register_ament.py registers the jlo
packages). A package belongs to the first prefix holding
``share/ament_index/resource_index/packages/<pkg>``; its executables are ``<prefix>/lib/<pkg>/*``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .common import CliError

MARKERS = Path("share") / "ament_index" / "resource_index" / "packages"


def prefixes() -> list[Path]:
    out: list[Path] = []
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry and Path(entry) not in out:
            out.append(Path(entry))
    if Path(sys.prefix) not in out:
        out.append(Path(sys.prefix))
    return out


def packages() -> dict[str, Path]:
    """Package name -> prefix (the first prefix wins, as in ament_index_python)."""
    found: dict[str, Path] = {}
    for prefix in prefixes():
        d = prefix / MARKERS
        if d.is_dir():
            for marker in sorted(d.iterdir()):
                found.setdefault(marker.name, prefix)
    return found


def package_prefix(package: str) -> Path:
    for prefix in prefixes():
        if (prefix / MARKERS / package).is_file():
            return prefix
    raise CliError(f"package '{package}' not found (searched {', '.join(str(p) for p in prefixes())})")


def executables(package: str) -> list[Path]:
    libdir = package_prefix(package) / "lib" / package
    if not libdir.is_dir():
        return []
    return sorted(p for p in libdir.iterdir() if p.is_file() and os.access(p, os.X_OK))


def executable(package: str, name: str) -> Path:
    """The file ``ros2 run package name`` runs; CliError naming what the package has otherwise."""
    candidates = executables(package)
    for c in candidates:
        if c.name == name:
            return c
    known = ", ".join(c.name for c in candidates) or "none"
    raise CliError(f"no executable '{name}' in package '{package}' (found: {known})")
