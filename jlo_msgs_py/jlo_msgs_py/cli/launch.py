"""``ros2 launch <package> <file> [name:=value ...]`` / ``ros2 launch <path> [name:=value ...]``.

ros2launch's syntax: the file is looked up in the package's share directory (``launch/`` first,
then anywhere below it); ``-s/--show-args`` lists the file's arguments. The XML is evaluated by
:mod:`jlo_msgs_py.launchfile.parser` (the subset of the format the jlo launch files use) and the
processes run by :mod:`jlo_msgs_py.launchfile.runner`. A bad file, argument or package is one
line on stderr, exit 2, and nothing is started.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from .common import ArgumentParser, CliError

if TYPE_CHECKING:
    from ..launchfile.parser import ArgSpec


def find_launch_file(package: str, name: str) -> Path:
    from . import ament

    share = ament.package_prefix(package) / "share" / package
    first = share / "launch" / name
    if first.is_file():
        return first
    found = sorted(p for p in share.rglob(name) if p.is_file()) if share.is_dir() else []
    if not found:
        raise CliError(f"file '{name}' was not found in the share directory of package '{package}' ({share})")
    if len(found) > 1:
        raise CliError(f"file '{name}' is in several places of package '{package}': "
                       + ", ".join(str(p) for p in found))
    return found[0]


def show_args(plan) -> str:  # type: ignore[no-untyped-def]
    """ros2launch's ``--show-args`` listing."""
    if not plan.arguments:
        return "No arguments."
    lines = ["Arguments (pass arguments as '<name>:=<value>'):", ""]
    for a in plan.arguments:
        lines.append(f"    '{a.name}':")
        lines.append(f"        {_description(a)}")
        lines.append(f"        (default: '{a.default}')" if a.default is not None else "        (required)")
        lines.append("")
    return "\n".join(lines).rstrip()


def _description(a: ArgSpec) -> str:
    """An argument's description as launch's DeclareLaunchArgument words it (choices appended)."""
    if not a.choices:
        return a.description or "no description given"
    if not a.description:
        return f"One of: {list(a.choices)}"
    return a.description + ("" if a.description.endswith(".") else ".") + f" Valid choices are: {list(a.choices)}"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """ros2launch's arguments (the front's parser and the ros2cli extension's alike)."""
    p.add_argument("-s", "--show-args", "--show-arguments", dest="show_args", action="store_true",
                   help="show the arguments the launch file takes")
    p.add_argument("package_name", help="a package, or the path of a launch file")
    p.add_argument("launch_file_name", nargs="?", help="the launch file of the package")
    p.add_argument("launch_arguments", nargs="*", metavar="name:=value", help="launch arguments")


def run(args: argparse.Namespace) -> int:
    """Look the file up, parse it, run it (or list its arguments); user errors raise CliError."""
    from ..launchfile import parser as lp
    from ..launchfile import runner

    rest = list(args.launch_arguments)
    if args.launch_file_name is not None and ":=" in args.launch_file_name:
        rest.insert(0, args.launch_file_name)
        args.launch_file_name = None
    if args.launch_file_name is None:
        path = Path(args.package_name)
        if not path.is_file():
            raise CliError(f"{path} is not a launch file (usage: ros2 launch <package> <file> | <path>)")
    else:
        path = find_launch_file(args.package_name, args.launch_file_name)
    try:
        launch_args = lp.parse_launch_arguments(rest)
        if args.show_args:
            # only the declarations matter: required ones without a value must not stop the listing
            plan = lp.parse(path, {**{a: "" for a in _required(path)}, **launch_args})
            print(show_args(plan))
            return 0
        plan = lp.parse(path, launch_args)
        return runner.run(plan)
    except lp.LaunchError as exc:
        raise CliError(str(exc)) from None


def main(argv: list[str]) -> int:
    p = ArgumentParser(prog="ros2 launch", description="Run a launch file")
    add_arguments(p)
    return run(p.parse_args(argv))


def _required(path: Path) -> list[str]:
    from ..launchfile import parser as lp

    root = lp.read_xml(path)
    return [el.attrs["name"] for el in root.children if el.tag == "arg" and "name" in el.attrs
            and "default" not in el.attrs]
