"""jlo_msgs_py.child_guard: a guarded child ends when its parent is SIGKILLed (so the launch front's
nodes do not outlive a killed front); the parent-already-gone race and bad arguments."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path

from jlo_msgs_py.child_guard import guarded
from rosutil import REPO

# The child: says it runs (after the exec, so the prctl is done), then waits; on SIGTERM it
# writes which signal ended it.
CHILD = """
import signal, sys, time
def bye(sig, _):
    open(sys.argv[1], "w").write(signal.Signals(sig).name)
    sys.exit(0)
signal.signal(signal.SIGTERM, bye)
print("ready", flush=True)
while True:
    time.sleep(60)
"""
PARENT = """
import subprocess, sys, time
from jlo_msgs_py.child_guard import guarded
p = subprocess.Popen(guarded([sys.executable, "-c", sys.argv[1], sys.argv[2]]))
print(p.pid, flush=True)
while True:
    time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _ends_within(pid: int, timeout_s: float) -> bool:
    """Wait for a process we did not start (nothing to ``wait()`` on) to end: its pidfd becomes
    readable when it terminates (Linux >= 5.3)."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        poller = select.poll()
        poller.register(fd, select.POLLIN)
        return bool(poller.poll(timeout_s * 1000.0))
    finally:
        os.close(fd)


def test_a_guarded_child_gets_sigterm_when_its_parent_is_killed(tmp_path: Path) -> None:
    said = tmp_path / "signal.txt"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, CHILD, str(said)], stdout=subprocess.PIPE, text=True,
                              cwd=REPO)
    child = -1
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        assert parent.stdout.readline().strip() == "ready"  # the child's, through the inherited pipe
        assert _alive(child)
        parent.kill()  # SIGKILL: no handler of the parent runs
        parent.wait()
        assert _ends_within(child, timeout_s=30.0)
        assert said.read_text() == "SIGTERM"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if child > 0 and _alive(child):
            os.kill(child, signal.SIGKILL)


def test_a_child_whose_parent_is_already_gone_does_not_run(tmp_path: Path) -> None:
    # Parent pid 1 is not this child's parent: as if the real parent died before the prctl.
    marker = tmp_path / "ran"
    res = subprocess.run([sys.executable, "-m", "jlo_msgs_py.child_guard", "1", "15", "--", "touch", str(marker)],
                         capture_output=True, text=True, cwd=REPO, timeout=60)
    assert res.returncode == 1 and not marker.exists()


def test_the_guarded_command_runs_unchanged_and_bad_arguments_exit_2(tmp_path: Path) -> None:
    res = subprocess.run(guarded([sys.executable, "-c", "import sys; print(sys.argv[1:])", "a b", "--x"]),
                         capture_output=True, text=True, cwd=REPO, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == "['a b', '--x']", res.stderr
    for args in (["12"], ["x", "15", "--", "true"], ["1", "999", "--", "true"], ["1", "15", "true", "x"]):
        res = subprocess.run([sys.executable, "-m", "jlo_msgs_py.child_guard", *args], capture_output=True,
                             text=True, cwd=REPO, timeout=60)
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, (args, res.stderr)
    res = subprocess.run([sys.executable, "-m", "jlo_msgs_py.child_guard", str(os.getpid()), "15",
                          "--", str(tmp_path / "missing")], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert res.returncode == 127 and "cannot run" in res.stderr
