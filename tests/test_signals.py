"""The signal layer (jlo_msgs_py.termination), end to end on the real executables: SIGINT or
SIGTERM during start-up (imports, numba cache load, before the first log line) ends the process
at once with its documented exit code (docs/signals.md) and at most one line, never a traceback;
the same once it runs.

Synchronization: the signal is sent the moment the process has installed the layer's handlers,
read from ``/proc/<pid>/status`` (SIGTERM caught: Python catches SIGINT from its own start-up,
SIGTERM only once the layer is in place), never after a sleep. That moment is before anything
heavy is imported, so the process is in the middle of its start-up."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosutil import REPO, ros_env

LIB = Path(sys.executable).parent.parent / "lib"
BIN = Path(sys.executable).parent
BAD = ("Traceback", "[FATAL]", "Exception ignored", "KeyboardInterrupt")


def _caught(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return int(line.split()[1], 16)
    return 0


def _wait_until_handled(proc: subprocess.Popen, timeout_s: float = 60.0) -> bool:
    """Until the process catches SIGTERM (the layer is installed), or it ended."""
    bit = 1 << (signal.SIGTERM - 1)
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            if _caught(proc.pid) & bit:
                return True
        except OSError:
            return False
    return False


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, env=ros_env(PYTHONUNBUFFERED="1"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=REPO, stdin=subprocess.DEVNULL)


def _finish(proc: subprocess.Popen, timeout_s: float = 60.0) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"{proc.args} did not end within {timeout_s} s of the signal:\n{out}")
    return out


STARTUP_CASES = [
    # (command, signal, documented exit code, the first line of a started process)
    ([str(LIB / "jlo_sim" / "plant")], signal.SIGINT, 0, "plant ready"),
    ([str(LIB / "jlo_controller" / "fl_ilc")], signal.SIGTERM, 0, "[INFO]"),
    ([str(LIB / "jlo_controller" / "controller"), "preview"], signal.SIGINT, 0, "[INFO]"),
    ([str(LIB / "jlo_controller" / "phase_estimator")], signal.SIGTERM, 0, "[INFO]"),
    ([str(LIB / "jlo_controller" / "experiment"), "step_1nm", "--short", "-o", "{tmp}/exp"],
     signal.SIGTERM, 130, "[ros]"),
    ([str(LIB / "jlo_ident" / "identify"), str(REPO / "bags" / "motor_steps" / "bag"), "-o", "{tmp}/ident"],
     signal.SIGINT, 130, "wrote"),
    ([str(BIN / "ros2"), "bag", "record", "-a", "-o", "{tmp}/bag"], signal.SIGTERM, 0, "recording into"),
    ([str(BIN / "ros2"), "launch", "jlo_controller", "stack.launch.xml"], signal.SIGINT, 0, "[launch] started"),
]


@pytest.mark.e2e
def test_a_signal_during_start_up_ends_every_executable_quietly_with_its_code(tmp_path) -> None:
    cases = [([a.replace("{tmp}", str(tmp_path)) for a in cmd], sig, code, first)
             for cmd, sig, code, first in STARTUP_CASES]
    procs = []
    for cmd, sig, _code, _first in cases:  # one after the other: each signal lands in its start-up
        proc = _start(cmd)
        assert _wait_until_handled(proc), (cmd, proc.poll())
        proc.send_signal(sig)
        procs.append(proc)
    for proc, (cmd, sig, code, first) in zip(procs, cases, strict=True):
        out = _finish(proc)
        name = Path(cmd[0]).name
        assert proc.returncode == code, (cmd, signal.Signals(sig).name, proc.returncode, out)
        assert not any(b in out for b in BAD), (cmd, out)
        lines = [ln for ln in out.splitlines() if ln.strip()]
        assert len(lines) <= 1 and first not in out, (cmd, out)  # stopped before its first log line
        if lines:
            assert lines == [f"{name}: interrupted"], (cmd, out)
    assert not (tmp_path / "ident").exists() and not (tmp_path / "exp" / "results.md").exists()


@pytest.mark.e2e
def test_a_signal_once_running_stops_the_node_cleanly() -> None:
    """Once running: the plant (SIGTERM) and a controller (SIGINT), started side by side, stop
    within their spin loops, exit 0, no traceback."""
    procs = [(signal.SIGTERM, "plant ready", _start([str(LIB / "jlo_sim" / "plant")])),
             (signal.SIGINT, "active: commanding", _start([str(LIB / "jlo_controller" / "pd_star")]))]
    for sig, ready, proc in procs:
        assert proc.stdout is not None
        seen = ""
        for line in proc.stdout:  # synchronize on the output: the node is up and spinning
            seen += line
            if ready in line:
                break
        proc.send_signal(sig)
        out = seen + _finish(proc)
        assert proc.returncode == 0, (sig, out)
        assert not any(b in out for b in BAD), out


@pytest.mark.e2e
def test_sigusr1_prints_every_threads_stack_and_the_process_goes_on() -> None:
    """termination.DUMP_STACKS: a running plant prints the Python stack of each of its threads
    (the main thread's inside its spin loop) on SIGUSR1, keeps running, and a SIGTERM afterwards
    still ends it cleanly. What the tests' stop_process asks a hung process before killing it."""
    proc = _start([str(LIB / "jlo_sim" / "plant")])
    assert proc.stdout is not None
    seen = ""
    for line in proc.stdout:
        seen += line
        if "plant ready" in line:
            break
    proc.send_signal(signal.SIGUSR1)
    threads = 0
    for line in proc.stdout:  # synchronize on the output: the dump ends with the main thread's stack
        seen += line
        threads += "(most recent call first)" in line
        if threads and "plant_main.py" in line:
            break
    assert threads >= 2 and "plant_main.py" in seen, seen  # the main thread and the signal waker at least
    assert proc.poll() is None, seen
    proc.send_signal(signal.SIGTERM)
    out = seen + _finish(proc)
    assert proc.returncode == 0, out


def test_a_console_script_ends_once_its_job_returned_without_the_interpreters_teardown(tmp_path) -> None:
    """termination.end_process: after the entry point returned, the threads that are not daemons
    are waited for, the atexit functions run and the output is flushed, and the process exits with
    the returned code -- without the interpreter's teardown (an object's __del__ at module
    teardown never runs: that is the part that took seconds per node)."""
    script = tmp_path / "job"
    script.write_text(
        f"#!{sys.executable}\n"
        "import atexit, sys, threading, time\n"
        "from jlo_msgs_py import termination\n"
        "class Held:\n"
        "    def __del__(self):\n"
        "        print('torn down', flush=True)\n"
        "held = Held()\n"
        "atexit.register(lambda: print('atexit ran', flush=True))\n"
        "@termination.entry_point()\n"
        "def main():\n"
        "    threading.Thread(target=lambda: (time.sleep(0.2), print('thread done'))).start()\n"
        "    sys.stdout.write('unflushed')\n"
        "    return 3\n"
        "sys.exit(main())\n")
    script.chmod(0o755)
    out = subprocess.run([str(script)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 3, out
    assert out.stdout.split() == ["unflushedthread", "done", "atexit", "ran"], out


def test_a_console_script_with_an_idle_thread_pool_ends_once_its_job_returned(tmp_path) -> None:
    """A ThreadPoolExecutor's idle worker (preview's planner) waits on its queue until
    concurrent.futures' threading-exit callback wakes it: end_process runs that callback before it
    waits for the threads, as the interpreter's exit does (else the process never ends)."""
    script = tmp_path / "pool_job"
    script.write_text(
        f"#!{sys.executable}\n"
        "import sys\n"
        "from concurrent.futures import ThreadPoolExecutor\n"
        "from jlo_msgs_py import termination\n"
        "@termination.entry_point()\n"
        "def main():\n"
        "    pool = ThreadPoolExecutor(max_workers=1)\n"
        "    print(pool.submit(lambda: 'planned').result(), flush=True)\n"
        "    main.pool = pool  # kept open, its worker idle\n"
        "    return 4\n"
        "sys.exit(main())\n")
    script.chmod(0o755)
    out = subprocess.run([str(script)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 4, out
    assert out.stdout.split() == ["planned"], out


def test_every_console_entry_point_installs_the_signal_layer_first() -> None:
    """Each console script of the stack's packages is a function wrapped by
    termination.entry_point (or marked as installing it itself), in a module that imports
    nothing heavy at its top: the handlers are in place before rclpy, numpy or numba load."""
    import importlib
    from importlib.metadata import distributions

    seen = []
    ours = [d for d in distributions() if (d.metadata["Name"] or "").replace("-", "_").startswith("jlo_")]
    for dist in ours:  # every package of the stack, a new one too
        for ep in dist.entry_points:
            if ep.group != "console_scripts":
                continue
            module = importlib.import_module(ep.module)
            fn = getattr(module, ep.attr)
            assert getattr(fn, "jlo_signal_layer", False), ep
            seen.append(ep.name)
    assert {"plant", "experiment", "identify", "excite", "ros2", "switch", "fl_ilc"} <= set(seen)
    heavy = ("rclpy", "numpy", "numba", "scipy", "dask")
    code = ("import sys\n"
            "import jlo_msgs_py.cli.main, jlo_sim.plant_main, jlo_controller.entry_points, jlo_ident.entry_points\n"
            f"print(sorted(m for m in {heavy!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_the_venv_holds_the_signals_back_for_jlo_scripts_only(tmp_path) -> None:
    """The venv's 00-jlo-early-signals.pth (scripts/setup.sh) blocks SIGINT/SIGTERM before the
    first line of a jlo console script runs (the layer unblocks them), and of nothing else."""
    show = "import sys\nprint(open('/proc/self/status').read().split('SigBlk:')[1].split()[0])\n"
    blocked = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))
    for name, head, want in (("jlo_like", "from jlo_msgs_py import topics  # noqa\n", blocked),
                             ("other", "import os  # noqa\n", 0)):
        script = tmp_path / name
        script.write_text(f"#!{sys.executable}\n{head}{show}")
        script.chmod(0o755)
        out = subprocess.run([str(script)], capture_output=True, text=True, check=True).stdout
        assert int(out.strip(), 16) & blocked == want, (name, out)


def test_a_jlo_console_script_has_the_signals_blocked_before_the_interpreter_runs() -> None:
    """Where a C compiler is at hand, scripts/setup.sh builds the launcher (signal_launcher.c) and
    the jlo console scripts name it as their interpreter: SIGINT and SIGTERM are blocked before
    python runs at all (shown with -S: no site, so no .pth could have blocked them); without a
    compiler the scripts name the venv's python (the .pth alone)."""
    launcher = BIN / "jlo-python"
    first = {name: (BIN / name).read_text().splitlines()[0] for name in ("plant", "ros2", "experiment")}
    if shutil.which("cc") is None:
        assert set(first.values()) == {f"#!{BIN / 'python'}"} and not launcher.exists(), first
        return
    assert set(first.values()) == {f"#!{launcher}"}, first
    show = "print(open('/proc/self/status').read().split('SigBlk:')[1].split()[0])"
    out = subprocess.run([str(launcher), "-S", "-c", show], capture_output=True, text=True, check=True).stdout
    blocked = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))
    assert int(out.strip(), 16) & blocked == blocked, out
