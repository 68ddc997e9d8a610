"""``ros2 run <package> <executable> [args ...] [--ros-args ...]``.

Resolved through the ament index (:mod:`jlo_msgs_py.cli.ament`) and exec'd in place, so the
executable gets this process's signals (Ctrl-C) and exit code directly, and all arguments,
``--ros-args`` included, unchanged. A jlo executable is exec'd with SIGINT/SIGTERM blocked until
its signal layer is installed (:func:`jlo_msgs_py.termination.blocked_for`).
"""

from __future__ import annotations

import os
import shlex

from .. import termination
from . import ament
from .common import ArgumentParser, CliError


def main(argv: list[str]) -> int:
    p = ArgumentParser(prog="ros2 run", description="Run a package specific executable")
    p.add_argument("--prefix", help="prefix command, e.g. 'gdb -ex run --args' or 'time'")
    p.add_argument("package_name")
    p.add_argument("executable_name")
    p.add_argument("argv", nargs="...", help="arguments to the executable (and --ros-args ...)")
    # ros2cli lets everything after the executable through, options included.
    head = []
    rest = list(argv)
    while rest and rest[0].startswith("-") and rest[0] not in ("-h", "--help"):
        head.append(rest.pop(0))
        if head[-1] == "--prefix" and rest:
            head.append(rest.pop(0))
    if rest and rest[0] in ("-h", "--help"):
        p.parse_args(["-h"])
    positional = rest[:2]
    args = p.parse_args(head + positional)
    extra = rest[2:]
    path = str(ament.executable(args.package_name, args.executable_name))
    cmd = [path, *extra]
    if args.prefix:
        cmd = [*shlex.split(args.prefix), *cmd]
    # A jlo executable starts with SIGINT/SIGTERM blocked (inherited through exec): a signal during
    # its interpreter's start-up waits for its signal layer, which unblocks them (termination.py).
    with termination.blocked_for(cmd[0]):
        try:
            os.execvp(cmd[0], cmd)
        except OSError as exc:
            raise CliError(f"cannot execute {cmd[0]}: {exc.strerror}") from None
    return 0  # not reached
