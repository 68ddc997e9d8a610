"""A live view beside a bench's loop: ``ros2 run jlo_msgs_py foxglove_bridge`` as it starts by
default (wall time, its default niceness and scheduling class) and one official Foxglove client
(:mod:`foxglove_client`) subscribed to every per-cycle topic of the contract the graph has,
counting what it gets.

``bench/bench_ros.py --watch-live`` runs its realtime windows with and without it, side by side.
"""

from __future__ import annotations

import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from children import start, stop
from foxglove_client import ClientEvents, start_client

from jlo_msgs_py import topics

# The contract's per-cycle topics (jlo_msgs_py.topics), resolved without a namespace.
PER_CYCLE = tuple(t.name if t.name.startswith("/") else "/" + t.name
                  for t in topics.TOPICS if t.rate.startswith("every control cycle"))


class LiveView:
    """The bridge and the client; :meth:`start` once the loop runs, :meth:`counts` after the window."""

    def __init__(self, root: Path, port: int) -> None:
        self.root, self.port = root, port
        self.procs: list[subprocess.Popen] = []
        self.events: ClientEvents | None = None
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
        client = start_client(f"ws://127.0.0.1:{self.port}", plan)
        self.procs.append(client)
        self.events = ClientEvents(client, "live view")
        self.events.get("alive", spin, 180)

    def _wait_listening(self, spin: Callable[[float], None], timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.procs[0].poll() is not None:
                raise SystemExit(f"live view: the bridge ended (exit {self.procs[0].returncode})")
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1.0).close()
                return
            except OSError:
                spin(0.1)
        raise SystemExit(f"live view: the bridge did not listen on port {self.port} within {timeout_s:.0f} s")

    def counts(self, spin: Callable[[float], None]) -> dict[str, float]:
        """Messages per second per topic the client got over its counting window."""
        assert self.events is not None
        e = self.events.get("count", spin, 60)
        return {t: n / e["seconds"] for t, n in e["messages"].items()}

    def stop(self) -> None:
        for p in reversed(self.procs):
            stop(p, timeout=20)
        self.procs = []
