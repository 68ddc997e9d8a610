"""Hold SIGINT and SIGTERM back from the first moment of a jlo executable's interpreter.

Python runs its ``site`` start-up (the venv's ``.pth`` files: the ROS wheels' bootstrapper, the
editable installs) before any line of a console script, 0.1-0.4 s on a loaded machine; a signal
then raises ``KeyboardInterrupt`` inside ``site`` (a traceback) or, SIGTERM, kills the process on
the spot. ``scripts/setup.sh`` puts a ``.pth`` file into the venv (:func:`pth_line`), the first
of all .pth files, that runs during ``site``: when the program is a jlo console script (a ``#!``
script that imports from a ``jlo_`` package: what pip writes for every console entry point of the stack's packages) it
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
HEAD_BYTES = 512
MARK = b"\nfrom jlo_"


def is_jlo_script(path: str) -> bool:
    """A ``#!`` script that imports a ``jlo_`` package: a console entry point of the stack, which
    installs the signal layer (and so unblocks the signals) before anything else."""
    try:
        with open(path, "rb") as f:
            head = f.read(HEAD_BYTES)
    except OSError:
        return False
    return head.startswith(b"#!") and MARK in head


def block() -> None:
    signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)


def pth_line() -> str:
    """The venv's ``00-jlo-early-signals.pth`` (written by scripts/setup.sh): :func:`is_jlo_script`
    and :func:`block` for ``sys.argv[0]`` as one line of plain statements, so that Python runs
    it as the first thing of its ``site`` start-up without importing or compiling any module
    (every instant before it is a window in which a signal raises inside ``site``)."""
    body = (f"try:\n h = open(sys.argv[0], 'rb').read({HEAD_BYTES}) if sys.argv and sys.argv[0][:1] not in ('', '-')"
            " else b''\nexcept OSError:\n h = b''\n"
            f"if h[:2] == b'#!' and {MARK!r} in h:\n"
            " _signal.pthread_sigmask(_signal.SIG_BLOCK, (_signal.SIGINT, _signal.SIGTERM))\n")
    return f"import sys, _signal; exec({body!r})\n"  # _signal: the C module (signal.py imports enum)


if __name__ == "__main__":  # python early_signals.py PTH_FILE: write the venv's .pth
    with open(sys.argv[1], "w") as f:
        f.write(pth_line())
