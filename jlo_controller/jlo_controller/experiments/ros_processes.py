"""The processes of a ROS run (:mod:`.ros_runner`): the ``ros2`` command, a started node with its
log, its params file, and the isolated DDS domain of an experiment."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
from pathlib import Path
from typing import Any

import yaml

from jlo_msgs_py import termination
from jlo_msgs_py import topics as T

from .errors import RunError


def node_executable(pkg: str, exe: str) -> str:
    """The file ``ros2 run pkg exe`` runs (``lib/<pkg>/<exe>`` of a prefix in the ament index: the
    venv, a colcon install). The runner starts it itself, as ros2launch does: under ros2cli's
    ``ros2 run`` the node is a child of ros2run, which passes no signal on (it expects a terminal
    to signal the whole process group), so stopping a run's nodes waited 10 s per run and left each
    node running (the real ros2cli 0.32.2, every run of ``experiment headline --short``)."""
    from jlo_msgs_py.cli import ament
    from jlo_msgs_py.cli.common import CliError

    try:
        return str(ament.executable(pkg, exe))
    except CliError as exc:
        raise RunError(f"{exc} (run scripts/setup.sh and use the venv)") from None


@dataclasses.dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log_path: Path
    log_file: Any

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, n: int = 12) -> str:
        try:
            self.log_file.flush()
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join("    " + s for s in lines[-n:])

    def stop(self, timeout_s: float = 10.0) -> int | None:
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self.log_file.close()
        return self.popen.returncode


def start_foxglove_bridge(out_dir: Path, port: int, namespace: str = "/", params: tuple[str, ...] = ()) -> Proc:
    """The ``jlo_msgs_py foxglove_bridge`` executable on ``port`` with sim time and the ``NAME:=VALUE``
    ``params``, in the experiment's domain and namespace, guarded (it ends with this process); log
    ``out_dir/foxglove_bridge.log`` (a bad parameter: the bridge's one-line error there, exit 2)."""
    from jlo_msgs_py.child_guard import guarded

    cmd = [node_executable("jlo_msgs_py", "foxglove_bridge"), "--ros-args", "-p", f"port:={port}",
           "-p", "use_sim_time:=true"]
    for p in params:
        cmd += ["-p", p]
    if namespace != "/":
        cmd += ["-r", f"__ns:={namespace}"]
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = out_dir / "foxglove_bridge.log"
    log = log_path.open("w")
    with termination.blocked_for(cmd[0]):  # a jlo executable: signals wait for its handlers
        popen = subprocess.Popen(guarded(cmd), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                 env=dict(os.environ, PYTHONUNBUFFERED="1"))
    return Proc("foxglove_bridge", popen, log_path, log)


def write_params(path: Path, node_name: str, values: dict[str, Any], namespace: str = "/") -> Path:
    """A params file for one node, keyed by its fully qualified name (a bare ``plant`` key would
    not apply to ``/left/plant``)."""
    key = node_name if namespace == "/" else T.resolve(node_name, namespace)
    path.write_text(yaml.safe_dump({key: {"ros__parameters": values}}, sort_keys=False))
    return path


def ensure_isolated_domain() -> Any:
    """Keep an experiment's DDS traffic to this machine, on a domain nobody else here uses."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" in os.environ:
        return None
    import random

    import domain_coordinator

    # A random first candidate: a script that reserved an id and released it at once (and then
    # used it) most likely holds one of the low ids the coordinator hands out first.
    first = random.randrange(100)

    def selector(state: list[int] = [first]) -> int:  # noqa: B006 - the selector's own counter
        state[0] += 1
        return state[0] % 100 + 1

    ctx = domain_coordinator.domain_id(selector)
    os.environ["ROS_DOMAIN_ID"] = str(ctx.__enter__())
    return ctx
