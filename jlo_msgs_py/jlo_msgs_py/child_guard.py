"""Children that end with the process that started them, even when it is SIGKILLed.

Why: ``ros2 launch`` (and the experiment runner) start every node in its own process group, so a
Ctrl-C in the terminal reaches only the front, which then stops the nodes in order. A front that
is SIGKILLed (``kill -9``, the OOM killer, a CI timeout) runs no handler at all, and its nodes
lived on with ppid 1: a lock-step plant spinning with no one to stop it, still on the graph.

:func:`guarded` prefixes a command with this module run as a script
(``python -m jlo_msgs_py.child_guard <parent pid> <signal> -- cmd ...``). In the child, before
anything else, it asks Linux to send ``<signal>`` to it when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), checks that the parent is still the one it was started by (it may
have died in between: then it exits at once, status 1), and ``exec``s the command: the same
process, pid and process group, so the front's own stop (SIGINT, then SIGTERM/SIGKILL) works as
before. SIGTERM acts like Ctrl-C in every executable of the stack (``termination.py``), so an
orphaned node shuts down cleanly. The attribute survives ``execve`` (except into set-uid
programs). Elsewhere than on Linux, :func:`guarded` returns the command unchanged.

Why not ``subprocess.Popen(preexec_fn=...)``: the fronts have output-pump threads when they start
the later nodes, and Python documents ``preexec_fn`` as unsafe in a process with threads.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Sequence

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def supported() -> bool:
    return sys.platform.startswith("linux")


def guarded(cmd: Sequence[str], sig: int = signal.SIGTERM, parent_pid: int | None = None) -> list[str]:
    """``cmd`` run so that it receives ``sig`` when the calling process dies (Linux; see the
    module docstring). The command must be started by the process ``parent_pid`` (default: this
    one) itself, not by a shell in between."""
    if not supported():
        return list(cmd)
    pid = os.getpid() if parent_pid is None else parent_pid
    return [sys.executable, "-m", "jlo_msgs_py.child_guard", str(pid), str(int(sig)), "--", *cmd]


def _set_parent_death_signal(sig: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, ctypes.c_ulong(sig), 0, 0, 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"prctl(PR_SET_PDEATHSIG): {os.strerror(err)}")


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 4 or args[2] != "--":
        print("usage: python -m jlo_msgs_py.child_guard PARENT_PID SIGNAL -- COMMAND [ARG ...]", file=sys.stderr)
        return 2
    try:
        parent, sig = int(args[0]), int(args[1])
        signal.Signals(sig)
    except ValueError:
        print(f"child_guard: error: bad parent pid or signal: {args[0]!r} {args[1]!r}", file=sys.stderr)
        return 2
    cmd = args[3:]
    _set_parent_death_signal(sig)
    if os.getppid() != parent:  # the parent died before the prctl: nobody would signal us
        return 1
    try:
        os.execvp(cmd[0], cmd)
    except OSError as exc:
        print(f"child_guard: error: cannot run {cmd[0]}: {exc.strerror}", file=sys.stderr)
        return 127
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
