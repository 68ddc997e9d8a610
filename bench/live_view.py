"""A live view beside a bench's loop: ``ros2 run jlo_msgs_py foxglove_bridge`` as it starts by
default (wall time, its default niceness and scheduling class) and one official Foxglove client
(``tests/foxglove_client``: @foxglove/ws-protocol) subscribed to every per-cycle topic the graph
has, counting what it gets.

``bench/bench_ros.py --watch-live`` runs its realtime windows with and without it, side by side.
"""

from __future__ import annotations

import json
import queue
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

from children import start, stop

REPO = Path(__file__).resolve().parents[1]
CLIENT = REPO / "tests" / "foxglove_client"
PER_CYCLE = ("/jlo/state", "/jlo/command", "/jlo/reference", "/jlo/reference/horizon", "/jlo/gait/phase",
             "/jlo/gait/phase_estimate", "/jlo/plant/internals", "/clock")


class LiveView:
    """The bridge and the client; :meth:`start` once the loop runs, :meth:`counts` after the window."""

    def __init__(self, root: Path, port: int) -> None:
        self.root, self.port = root, port
        self.procs: list[subprocess.Popen] = []
        self.events: queue.Queue[dict] = queue.Queue()
        self.topics: list[str] = []

    def start(self, node, spin: Callable[[float], None], seconds: float) -> None:  # noqa: ANN001
        """Start the bridge and a client subscribed to the per-cycle topics ``node`` sees; return once
        the client got 200 more messages of each (``spin`` keeps the caller's executor turning
        meanwhile); the client then counts what it gets for ``seconds``."""
        names = {n for n, _ in node.get_topic_names_and_types()}
        self.topics = [t for t in PER_CYCLE if t in names]
        ros2 = self.root / ".venv" / "bin" / "ros2"
        self.procs.append(start([str(ros2), "run", "jlo_msgs_py", "foxglove_bridge", "--ros-args",
                                 "-p", f"port:={self.port}"], cwd=self.root,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        self._wait_listening(spin, 120)
        plan = {"timeout_s": 120,
                "steps": [{"op": "channels", "topics": self.topics, "timeout_s": 120}]
                + [{"op": "subscribe", "topic": t} for t in self.topics]
                + [{"op": "wait_more", "n": 200, "timeout_s": 120},
                   {"op": "count", "seconds": seconds}]}
        client = start(["node", str(CLIENT / "client.mjs"), f"ws://127.0.0.1:{self.port}", json.dumps(plan)],
                       stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=CLIENT)
        self.procs.append(client)
        threading.Thread(target=self._read, args=(client,), daemon=True).start()
        self._wait("alive", spin, 180)

    def _wait_listening(self, spin: Callable[[float], None], timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.procs[0].poll() is not None:
                raise RuntimeError(f"live view: the bridge ended (exit {self.procs[0].returncode})")
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1.0).close()
                return
            except OSError:
                spin(0.1)
        raise RuntimeError(f"live view: the bridge did not listen on port {self.port} within {timeout_s:.0f} s")

    def _read(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("{"):
                self.events.put(json.loads(line))

    def _wait(self, event: str, spin: Callable[[float], None], timeout_s: float) -> dict:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                e = self.events.get_nowait()
            except queue.Empty:
                if any(p.poll() is not None for p in self.procs):
                    raise RuntimeError(f"live view: a process ended before {event!r}") from None
                spin(0.05)
                continue
            if e.get("event") == event:
                return e
            if e.get("event") in ("timeout", "error", "close", "refused"):
                raise RuntimeError(f"live view: the client: {e}")
        raise RuntimeError(f"live view: no {event!r} from the client within {timeout_s:.0f} s")

    def counts(self, spin: Callable[[float], None]) -> dict[str, float]:
        """Messages per second per topic the client got over its counting window."""
        e = self._wait("count", spin, 60)
        return {t: n / e["seconds"] for t, n in e["messages"].items()}

    def stop(self) -> None:
        for p in reversed(self.procs):
            stop(p, timeout=20)
        self.procs = []
