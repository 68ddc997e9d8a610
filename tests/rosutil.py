"""Small helpers for in-process ROS tests (no launch): spin an executor until a condition holds.

Pattern (as in rclpy's own tests): a fresh Context per test (the ``ros_context`` fixture of
conftest.py), nodes created with ``context=ctx``, an executor on that context, and
``spin_until(executor, predicate, timeout_s)``. The timeout only bounds a hung test: no test's
verdict depends on how long anything took.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

SHARES = {"jlo_sim": str(REPO / "jlo_sim" / "jlo_sim"), "jlo_controller": str(REPO / "jlo_controller"),
          "jlo_hw": str(REPO / "jlo_hw" / "jlo_hw")}


def find_share(pkg: str) -> str:
    """A package's share directory for the launch parser, from the source tree."""
    # the source tree stands in for the install tree: share/jlo_sim/config = jlo_sim/jlo_sim/config,
    # share/jlo_controller/launch = jlo_controller/launch, share/jlo_hw/config = jlo_hw/jlo_hw/config
    if pkg not in SHARES:
        raise LookupError(f"package '{pkg}' not found")
    return SHARES[pkg]


VENV_BIN = Path(sys.executable).parent


_NODES: weakref.WeakSet = weakref.WeakSet()  # every rclpy Node created since track_nodes(), while it lives


def track_nodes() -> None:
    """From now on Node.__init__ records each node (subclasses too: they call it), so that
    destroy_nodes_of can end the nodes a test left alive."""
    from rclpy.node import Node

    if getattr(Node.__init__, "_jlo_tracks", False):
        return
    init = Node.__init__

    def tracking_init(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        init(self, *args, **kwargs)
        _NODES.add(self)

    tracking_init._jlo_tracks = True  # type: ignore[attr-defined]
    Node.__init__ = tracking_init  # type: ignore[method-assign]


def destroy_nodes_of(ctx: object) -> int:
    """Destroy every tracked node of ``ctx`` still alive; returns how many. A node a test left alive
    lives on until the garbage collector frees it, maybe during a later test: its participant
    discoverable, its transient-local samples (a faulted drive status) delivered to that test's
    subscribers."""
    n = 0
    for node in [x for x in list(_NODES) if x.context is ctx]:
        try:
            node.get_name()  # raises once the node is destroyed
        except Exception:
            continue
        try:
            node.destroy_node()
            n += 1
        except Exception:  # its handle already gone with its context
            pass
    return n


def make_executor(ctx: object, *nodes: object, events: bool = False):
    """SingleThreadedExecutor (default) or EventsExecutor on ``ctx`` with ``nodes`` added."""
    import rclpy.executors

    if events:
        from rclpy.experimental import EventsExecutor

        ex = EventsExecutor(context=ctx)
    else:
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    return ex


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float = 20.0,
               step_s: float = 0.01) -> bool:
    """spin_once until ``predicate()`` is true; False if ``timeout_s`` of wall time passed first."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=step_s)
    return True


def ros_env(**extra: str) -> dict[str, str]:
    """Environment for subprocesses: this test run's isolated DDS domain, the venv first on PATH."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


def start_process(args: list[str], **extra_env: str) -> subprocess.Popen:
    """Start a real executable (e.g. ``["ros2", "run", "jlo_sim", "plant"]``) in this test's domain."""
    return subprocess.Popen(args, env=ros_env(**extra_env), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=REPO)


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> str:
    """SIGINT, wait, then SIGKILL if needed; returns everything the process printed. A process
    that did not end gets the signal layer's stack-dump signal first (every thread's Python stack)
    and, where gdb is installed, its native stacks too: the failure then says where it hung."""
    import signal

    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            hung = _stacks_of_hung(proc)
            proc.kill()
            proc.wait()
            out = proc.stdout.read() if proc.stdout else ""
            return f"{out}\n--- did not end {timeout_s} s after SIGINT; killed ---\n{hung}"
    out = proc.stdout.read() if proc.stdout else ""
    return out


def _stacks_of_hung(proc: subprocess.Popen) -> str:
    """Ask a hung process for its stacks before it is killed: SIGUSR1 (the signal layer's
    faulthandler writes the Python stacks into the process's own output, read after the kill),
    then gdb's native backtrace of every thread, returned here (empty without gdb)."""
    import shutil

    from jlo_msgs_py.termination import DUMP_STACKS

    proc.send_signal(DUMP_STACKS)
    gdb = shutil.which("gdb")
    if gdb is None:
        try:  # the dump is written by the signal handler; give it the time a gdb attach takes
            proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            pass
        return "(no gdb: native stacks not taken)"
    try:
        run = subprocess.run([gdb, "-p", str(proc.pid), "-batch", "-nx", "-ex", "thread apply all bt"],
                             capture_output=True, text=True, timeout=60.0)
        return run.stdout[-20000:] + run.stderr[-2000:]
    except (subprocess.TimeoutExpired, OSError) as exc:
        return f"(gdb failed: {exc})"


def shm_ports(pid: int) -> dict[int, bool]:
    """The Fast DDS shared-memory ports process ``pid`` listens on: port number -> whether the
    port's lock file (``/dev/shm/fastrtps_port<N>_el``, which a listener keeps open and locked) is
    still on disk. A listening port whose lock file is gone looks free to the next participant
    that picks a port, which then listens on it too. For failure messages of tests whose readers
    get nothing: it says which ports the readers' data should arrive on."""
    ports: dict[int, bool] = {}
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir() if fd_dir.is_dir() else ():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        name = target.rsplit("/", 1)[-1].removesuffix(" (deleted)")
        if name.startswith("fastrtps_port") and name.endswith("_el"):
            ports[int(name[len("fastrtps_port"):-len("_el")])] = not target.endswith(" (deleted)")
    return ports


# ---- lock-step test controller (used by the plant node tests) ----------------------------------
class RecordingController:
    """A controller for tests: answers every /jlo/state with ``law(stamp_ns, measurement)``.

    It records the first receipt of every state (``states[cycle]``, the measurement as float64)
    and every command it sent (``sent[cycle]``). ``answers(cycle)`` False makes it stay silent for
    that cycle; a cycle in ``drop_first`` has its first delivery ignored, as if the message were
    lost. A state received again (the plant re-sent it) is answered again with the same value.
    ``source`` goes into header.frame_id (the plant's drive tells controllers apart by it).
    """

    def __init__(self, ctx: object, name: str, law: Callable[[int, Any], float], *,
                 period_ns: int = 1_000_000, source: str | None = None,
                 answers: Callable[[int], bool] | None = None, drop_first: tuple[int, ...] = (),
                 answer_twice: bool = False) -> None:
        import numpy as np
        from jlo_sim.node import qos_profile
        from rclpy.node import Node
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import convert, topics

        self._np = np
        self._convert = convert
        self.node = Node(name, context=ctx)
        self.law = law
        self.period_ns = period_ns
        self.source = name if source is None else source
        self.answers = answers or (lambda cycle: True)
        self._to_drop = set(drop_first)
        self.answer_twice = answer_twice
        self.states: dict[int, np.ndarray] = {}
        self.sent: dict[int, float] = {}
        self.receipts = 0
        q = qos_profile(topics.CYCLE_QOS)
        self.pub = self.node.create_publisher(JointState, topics.COMMAND, q)
        self.node.create_subscription(JointState, topics.STATE, self._on_state, q)

    def _on_state(self, msg) -> None:
        self.receipts += 1
        st = self._convert.state_from_msg(msg)
        cycle = st.stamp_ns // self.period_ns
        if cycle in self._to_drop:
            self._to_drop.discard(cycle)
            return
        if cycle not in self.states:
            self.states[cycle] = st.as_array()
        if not self.answers(cycle):
            return
        if cycle not in self.sent:
            self.sent[cycle] = float(self.law(st.stamp_ns, self.states[cycle]))
        cmd = self._convert.command_to_msg(st.stamp_ns, self.sent[cycle], source=self.source)
        self.pub.publish(cmd)
        if self.answer_twice:
            self.pub.publish(cmd)

    def trajectory(self, first: int, last: int) -> Any:
        """States of cycles first..last (inclusive) as an array [n, 6]."""
        return self._np.array([self.states[k] for k in range(first, last + 1)])

    def destroy(self) -> None:
        self.node.destroy_node()


class BackgroundSpin:
    """Spin nodes in a background thread (for tests whose main thread waits on a subprocess, e.g.
    a ``ros2`` CLI call against an in-process node). Use as a context manager."""

    def __init__(self, ctx: object, *nodes: object) -> None:
        import threading

        self.executor = make_executor(ctx, *nodes)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.02)

    def __enter__(self) -> BackgroundSpin:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10.0)
        self.executor.shutdown()


def run_cli(args: list[str], timeout_s: float = 60.0, **extra_env: str) -> subprocess.CompletedProcess:
    """Run a command line (e.g. ``["ros2", "topic", "list"]``) in this test's domain; capture text."""
    return subprocess.run(args, env=ros_env(**extra_env), capture_output=True, text=True, cwd=REPO,
                          timeout=timeout_s)
