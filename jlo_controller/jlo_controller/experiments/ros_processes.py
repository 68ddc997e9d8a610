"""The processes of a ROS run (:mod:`.ros_runner`): the ``ros2`` command, a started node with its
log, its params file, and the isolated DDS domain of an experiment."""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from jlo_msgs_py import topics as T

from .errors import RunError


def ros2_executable() -> str:
    found = shutil.which("ros2")
    if found:
        return found
    candidate = Path(sys.executable).parent / "ros2"
    if candidate.exists():
        return str(candidate)
    raise RunError("no 'ros2' command on PATH (run scripts/setup.sh and use the venv)")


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
    """``ros2 run jlo_msgs_py foxglove_bridge`` on ``port`` with sim time and the ``NAME:=VALUE``
    ``params``, in the experiment's domain and namespace, guarded (it ends with this process); log
    ``out_dir/foxglove_bridge.log`` (a bad parameter: the bridge's one-line error there, exit 2)."""
    from jlo_msgs_py.child_guard import guarded

    cmd = [ros2_executable(), "run", "jlo_msgs_py", "foxglove_bridge", "--ros-args", "-p", f"port:={port}",
           "-p", "use_sim_time:=true"]
    for p in params:
        cmd += ["-p", p]
    if namespace != "/":
        cmd += ["-r", f"__ns:={namespace}"]
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = out_dir / "foxglove_bridge.log"
    log = log_path.open("w")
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
