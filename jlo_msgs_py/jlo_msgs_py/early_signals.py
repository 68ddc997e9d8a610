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


LAUNCHER = "jlo-python"  # signal_launcher.c, compiled into the venv's bin by scripts/setup.sh


def set_interpreter(bindir: str, interpreter: str) -> int:
    """Point the ``#!`` line of every jlo console script in ``bindir`` that names the venv's
    python (or the launcher) at ``interpreter``; returns how many were changed. The launcher
    (signal_launcher.c) blocks the two signals before the interpreter starts at all, which closes
    the window before site reads the .pth; the .pth stays for a venv without it."""
    import os

    names = {f"#!{os.path.join(bindir, 'python')}", f"#!{os.path.join(bindir, LAUNCHER)}"}
    changed = 0
    for name in sorted(os.listdir(bindir)):
        path = os.path.join(bindir, name)
        if os.path.islink(path) or not os.path.isfile(path) or not is_jlo_script(path):
            continue
        with open(path, "rb") as f:
            text = f.read()
        first, _, rest = text.partition(b"\n")
        if first.decode(errors="replace") in names and first != f"#!{interpreter}".encode():
            with open(path, "wb") as f:
                f.write(f"#!{interpreter}\n".encode() + rest)
            changed += 1
    return changed


if __name__ == "__main__":
    if sys.argv[1] == "--scripts":  # python early_signals.py --scripts BINDIR INTERPRETER
        print(f"[setup] {set_interpreter(sys.argv[2], sys.argv[3])} jlo console script(s) started by {sys.argv[3]}")
    else:  # python early_signals.py PTH_FILE: write the venv's .pth
        with open(sys.argv[1], "w") as f:
            f.write(pth_line())
