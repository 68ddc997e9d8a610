"""Hold SIGINT and SIGTERM back from the first moment of a jlo executable's interpreter.

Python runs its ``site`` start-up (the venv's ``.pth`` files: the ROS wheels' bootstrapper, the
editable installs) before any line of a console script, 0.1-0.4 s on a loaded machine; a signal
then raises ``KeyboardInterrupt`` inside ``site`` (a traceback) or, SIGTERM, kills the process on
the spot. ``scripts/setup.sh`` puts a ``.pth`` file into the venv that imports this module
during ``site``: when the program is a jlo console script (a ``#!`` script that imports from a
``jlo_`` package: what pip writes for every console entry point of the four packages) it
*blocks* the two signals. Nothing is lost: a signal that arrives meanwhile stays pending, and
:func:`jlo_msgs_py.termination.install` (the first line of every entry point) unblocks them once
its handlers are in place, so the signal is handled there, with the executable's own exit code.
Any other program (pytest, a user's script, ``python -c``) is left alone.

Standard library only, and nothing more than one small read of the script when it is run.
"""

from __future__ import annotations

import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def is_jlo_script(path: str) -> bool:
    """A ``#!`` script that imports a ``jlo_`` package: a console entry point of the stack, which
    installs the signal layer (and so unblocks the signals) before anything else."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return False
    return head.startswith(b"#!") and b"\nfrom jlo_" in head


def block() -> None:
    signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)


def _at_start_up() -> None:
    argv0 = sys.argv[0] if getattr(sys, "argv", None) else ""
    if argv0 and not argv0.startswith("-") and is_jlo_script(argv0):
        block()


_at_start_up()
