"""Pure cores, thin shells: no core module (physics, control laws, references, fits, metrics) imports
rclpy or a ROS message package, neither itself nor through a project module it imports, at module
level or inside a function. Checked twice: statically over the import graph (every ``import`` in the
source, lazy ones included) and by importing every core in a fresh interpreter."""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"jlo_model": ROOT / "jlo_model", "jlo_sim": ROOT / "jlo_sim", "jlo_controller": ROOT / "jlo_controller",
            "jlo_ident": ROOT / "jlo_ident", "jlo_msgs_py": ROOT / "jlo_msgs_py"}
# what a core must never reach: the ROS client library, its C bindings and generated message types
FORBIDDEN = ("rclpy", "rcl_interfaces", "rosidl_runtime_py", "rosidl_parser", "builtin_interfaces",
             "std_msgs", "sensor_msgs", "diagnostic_msgs", "lifecycle_msgs", "std_srvs", "rosgraph_msgs",
             "launch", "launch_ros", "ros2cli", "rosbag2_py")
# modules that are cores without living in a core/ package: the model equations' package, metrics
CORE_PACKAGES = ("jlo_model",)
EXTRA_CORES = ("jlo_controller.experiments.metrics",)


@functools.cache
def _module_file(name: str) -> Path | None:
    top = name.split(".")[0]
    if top not in PACKAGES:
        return None
    base = PACKAGES[top].joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _module_name(path: Path) -> str:
    top = next(t for t, d in PACKAGES.items() if path.is_relative_to(d / t))
    rel = path.relative_to(PACKAGES[top]).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@functools.cache
def _imports(name: str, path: Path) -> list[str]:
    """Every module ``path`` imports (absolute names), wherever the import statement is."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append(mod)
            out += [f"{mod}.{a.name}" for a in node.names]  # `from pkg import module`
    return out


def _parents(name: str) -> list[str]:
    """A module and the packages Python imports before it (``a.b.c`` -> a, a.b, a.b.c)."""
    parts = name.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]


def core_modules() -> list[str]:
    names = [_module_name(p) for top, d in PACKAGES.items() for p in sorted((d / top).glob("core/*.py"))]
    names += [_module_name(p) for top in CORE_PACKAGES for p in sorted((PACKAGES[top] / top).glob("*.py"))]
    return sorted(set(names) | set(EXTRA_CORES))


def test_there_are_cores_to_check() -> None:
    cores = core_modules()
    assert {"jlo_sim.core.kernel", "jlo_controller.core.pd_star", "jlo_ident.core.friction", "jlo_model.models"
            } <= set(cores)
    assert all(_module_file(c) is not None for c in cores), cores


def test_no_core_reaches_rclpy_through_its_imports() -> None:
    """The import graph from every core through the project's own modules: no ROS module on it."""
    bad: list[str] = []
    for core in core_modules():
        seen: set[str] = set()
        todo = [(m, (core,)) for m in _parents(core)]
        while todo:
            name, chain = todo.pop()
            if name in seen:
                continue
            seen.add(name)
            path = _module_file(name)
            if path is None:
                continue
            for imported in _imports(name, path):
                if imported.split(".")[0] in FORBIDDEN:
                    bad.append(" -> ".join((*chain, name)) + f" imports {imported}")
                for mod in _parents(imported):
                    if mod not in seen:
                        todo.append((mod, (*chain, name) if name != chain[-1] else chain))
    assert not bad, "\n".join(sorted(set(bad)))


def test_importing_every_core_loads_no_ros_module() -> None:
    """The same at run time, in a fresh interpreter: import each core, then look at sys.modules."""
    code = ("import importlib, sys\n"
            f"forbidden = {FORBIDDEN!r}\n"
            f"for name in {core_modules()!r}:\n"
            "    importlib.import_module(name)\n"
            "    hit = sorted(m for m in sys.modules if m.split('.')[0] in forbidden)\n"
            "    if hit:\n"
            "        print(name, 'loaded', ' '.join(hit)); sys.exit(1)\n"
            "print('ok')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stdout + proc.stderr
