"""Start the processes of a :class:`~.parser.LaunchPlan` and look after them (``ros2 launch``).

Each node runs as ``<prefix>/lib/<pkg>/<exec> [args] --ros-args [remaps, params]`` (the
executable ``ros2 run`` would exec), in its own process group so that a Ctrl-C in the terminal
reaches only this runner, which then stops the processes in start order: SIGINT to each, then it
waits for them, with SIGTERM / SIGKILL for one that does not stop within its grace time. stdout and stderr of every
process are merged and printed line by line with ``[<node label>] `` in front.

Every node is started through :func:`..child_guard.guarded`: it gets SIGTERM (which acts like
Ctrl-C in every executable of the stack) if this runner dies without stopping it, e.g. when it is
SIGKILLed, instead of living on with ppid 1.

A node with ``on_exit="shutdown"`` is required: when it exits by itself, the runner says so and
stops the others, as launch's Shutdown action does. Without it, a process that exits leaves the
others running (as with launch), and the runner ends when all are gone.

Exit status: 0 after Ctrl-C/SIGINT/SIGTERM (everything stopped), or once every process has
exited by itself with status 0; 1 if one that exited by itself had another status (a required
one that died, or any once all are gone). ros2launch (Jazzy) ends with 0 after a required
process's exit, whatever its status.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from .. import termination
from ..child_guard import guarded
from .parser import LaunchError, LaunchPlan, NodeSpec

STOP_GRACE_S = 10.0  # SIGINT -> SIGTERM
KILL_GRACE_S = 5.0  # SIGTERM -> SIGKILL


def resolve_executable(spec: NodeSpec) -> Path:
    """The file ``ros2 run spec.pkg spec.exec`` runs; LaunchError naming the <node> otherwise."""
    from ..cli import ament
    from ..cli.common import CliError

    try:
        return ament.executable(spec.pkg, spec.exec)
    except CliError as exc:
        raise LaunchError(f"{spec.source}: {exc}") from None


@dataclass
class _Proc:
    spec: NodeSpec
    popen: subprocess.Popen[bytes]
    reader: threading.Thread
    reported: bool = False
    jlo: bool = False  # a jlo console script: it prints its threads' stacks on termination.DUMP_STACKS


class Runner:
    def __init__(self, plan: LaunchPlan, out: IO[str] | None = None, env: dict[str, str] | None = None) -> None:
        self.plan = plan
        self.out = out or sys.stdout
        self.env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1")
        self.procs: list[_Proc] = []
        self._lock = threading.Lock()
        self.commands = [[str(resolve_executable(n)), *n.args, "--ros-args", *n.ros_args] for n in plan.nodes]

    def say(self, text: str) -> None:
        with self._lock:
            self.out.write(text + "\n")
            self.out.flush()

    def _pump(self, label: str, stream: IO[bytes]) -> None:
        for raw in iter(stream.readline, b""):
            self.say(f"[{label}] {raw.decode(errors='replace').rstrip()}")
        stream.close()

    def start(self) -> None:
        for spec, cmd in zip(self.plan.nodes, self.commands, strict=True):
            if termination.stopping():  # a signal while starting: start no more, stop the started ones
                return
            with termination.blocked_for(cmd[0]):  # a jlo node: signals wait for its handlers
                popen = subprocess.Popen(guarded(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, env=self.env, start_new_session=True)
            t = threading.Thread(target=self._pump, args=(spec.label, popen.stdout), daemon=True)
            t.start()
            from ..early_signals import is_jlo_script

            self.procs.append(_Proc(spec, popen, t, jlo=is_jlo_script(cmd[0])))
            self.say(f"[launch] started {spec.full_name} ({spec.pkg} {spec.exec}, pid {popen.pid})")

    def wait(self, poll_s: float = 0.1) -> int:
        """Until Ctrl-C or SIGTERM (:mod:`..termination`; -> stop all, 0), until a required
        process exits (-> stop the others; 0 if it exited with 0, else 1) or until every process
        has exited (0 if all with 0)."""
        while not termination.stopping():
            alive, required_exit = 0, None
            for p in self.procs:
                rc = p.popen.poll()
                if rc is None:
                    alive += 1
                elif not p.reported:
                    p.reported = True
                    how = "finished cleanly" if rc == 0 else f"died with exit code {rc}"
                    self.say(f"[launch] {p.spec.full_name}: process {how} (pid {p.popen.pid})")
                    if p.spec.required and required_exit is None:
                        required_exit = p
            failed = any(p.reported and p.popen.returncode != 0 for p in self.procs)
            if required_exit is not None:
                self.say(f"[launch] {required_exit.spec.full_name} is required (on_exit=\"shutdown\", "
                         f"{required_exit.spec.source}): stopping the launch")
                self.stop_all()
                return 1 if failed else 0
            if not alive:
                return 1 if failed else 0
            termination.wait(poll_s)
        self.stop_all()
        return 0

    def stop_all(self) -> None:
        """SIGINT every running process in start order (the plant of a stack first, so no
        controller leaves it waiting), then wait for each; SIGTERM, then SIGKILL, for one that
        does not stop within its grace time."""
        running = [p for p in self.procs if p.popen.poll() is None]
        for p in running:
            try:
                p.popen.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + STOP_GRACE_S
        for p in running:
            for sig, grace in ((signal.SIGTERM, max(0.0, deadline - time.monotonic())), (signal.SIGKILL, KILL_GRACE_S)):
                try:
                    p.popen.wait(timeout=grace)
                    break
                except subprocess.TimeoutExpired:
                    dump = p.jlo and sig == signal.SIGTERM
                    self.say(f"[launch] {p.spec.full_name} did not stop within {grace:g} s: sending "
                             f"{signal.Signals(sig).name}"
                             + (" (its threads' stacks follow: where it is stuck)" if dump else ""))
                    try:
                        if dump:  # before it can be killed: the stacks in this log say where it hung
                            p.popen.send_signal(termination.DUMP_STACKS)
                        p.popen.send_signal(sig)
                    except ProcessLookupError:
                        break
            else:
                p.popen.wait()
            p.reader.join(timeout=2.0)
            self.say(f"[launch] {p.spec.full_name}: stopped (exit code {p.popen.returncode})")


def run(plan: LaunchPlan) -> int:
    """Start ``plan`` and wait (see the module docstring); returns the exit status. A signal
    (the entry point's :mod:`..termination` layer) stops the processes in start order."""
    runner = Runner(plan)
    with termination.hold():
        try:
            runner.start()
            return runner.wait()
        except OSError as exc:  # an executable that cannot be started
            runner.stop_all()
            raise LaunchError(f"cannot start a process: {exc.strerror or exc}") from None
        except BaseException:
            runner.stop_all()
            raise
