"""The official Foxglove client as the benches drive it: ``tests/foxglove_client/client.mjs``
(@foxglove/ws-protocol, pinned by its package-lock, installed by ``scripts/setup.sh``) runs a JSON
plan of steps and prints one JSON event per line; :class:`ClientEvents` reads them in a thread.
"""

from __future__ import annotations

import json
import queue
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

from children import start

REPO = Path(__file__).resolve().parents[1]
CLIENT = REPO / "tests" / "foxglove_client"


def start_client(url: str, plan: dict, stdin: int | None = None) -> subprocess.Popen:
    """``node client.mjs URL PLAN`` with its events on a pipe (stderr dropped); ``stdin=PIPE`` for a
    plan with a ``stdin`` step (steps sent as JSON lines)."""
    return start(["node", str(CLIENT / "client.mjs"), url, json.dumps(plan)],
                 stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=CLIENT)


class ClientEvents:
    """A child's stdout, one JSON event per line, read in a thread; ``who`` names the bench in errors."""

    def __init__(self, proc: subprocess.Popen, who: str) -> None:
        self.q: queue.Queue[dict] = queue.Queue()
        self.proc, self.who = proc, who
        threading.Thread(target=self._read, args=(proc,), daemon=True).start()

    def _read(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("{"):
                self.q.put(json.loads(line))

    def get(self, event: str, spin: Callable[[float], None], timeout_s: float) -> dict:
        """The next ``event`` (earlier events of other kinds are passed over; an error, timeout,
        close or refusal of the client ends the bench), ``spin(s)`` turning the caller's executor
        while it waits."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                e = self.q.get_nowait()
            except queue.Empty:
                if self.proc.poll() is not None:
                    raise SystemExit(f"{self.who}: a watcher ended (exit {self.proc.returncode}) "
                                     f"before {event!r}") from None
                spin(0.05)
                continue
            if e.get("event") == event:
                return e
            if e.get("event") in ("timeout", "error", "close", "refused"):
                raise SystemExit(f"{self.who}: the client: {e}")
        raise SystemExit(f"{self.who}: no {event!r} from a watcher within {timeout_s:.0f} s")
