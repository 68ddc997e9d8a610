"""Fewer, fuller TCP segments to the bridge's WebSocket clients. Pure: no rclpy.

foxglove-sdk 0.30's server writes and flushes every message to a client on its own (its poller's
``ws_tx.send(msg)``): one TCP segment per message. A client watching the lock-step loop's
per-cycle topics gets tens of thousands of messages a second, and each segment is a trip through
the kernel's loopback path in the server's thread plus a wake-up of the client, on the same cores
as the loop. :class:`Corker` corks the server's client connections (Linux ``TCP_CORK``: the
kernel holds partial segments and sends full ones) and uncorks them once every batch period
(:meth:`Corker.flush`), so what the server wrote in that period leaves in a few full segments and
wakes the client a few times. A message reaches the client at most one flush period (plus the
kernel's 200 ms ceiling on a cork, should the flushes stop) after the server wrote it.

Assumption beyond foxglove-sdk's API (it exposes no sockets): the server's client connections are
this process's connected TCP sockets whose local port is the server's port (found through
``/proc/self/fd``). The corker holds a duplicate of each such descriptor; it lets go of a
connection (uncorked) once the client has closed it, and of all of them on :meth:`Corker.release`.
"""

from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

_FDS = Path("/proc/self/fd")


def server_connections(port: int) -> list[int]:
    """Descriptors of this process's connected TCP sockets whose local port is ``port``."""
    out: list[int] = []
    try:
        entries = list(_FDS.iterdir())
    except OSError:  # no /proc: nothing to cork, the server writes as it does
        return out
    for entry in entries:
        try:
            if not os.readlink(entry).startswith("socket:"):
                continue
            fd = int(entry.name)
            s = socket.socket(fileno=os.dup(fd))
        except (OSError, ValueError):
            continue
        try:
            if s.type == socket.SOCK_STREAM and s.family in (socket.AF_INET, socket.AF_INET6) \
                    and s.getsockname()[1] == port:
                s.getpeername()  # raises for the listening socket
                out.append(fd)
        except OSError:
            pass
        finally:
            s.close()
    return out


def _peer_closed(s: socket.socket) -> bool:
    """The client closed its side (EOF waiting), or the connection is broken."""
    try:
        return s.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b""
    except BlockingIOError:
        return False
    except OSError:
        return True


class Corker:
    """Corks the server's client connections on :meth:`adopt`, flushes them on :meth:`flush`."""

    def __init__(self, port: int) -> None:
        self.port = port
        self._lock = threading.Lock()
        self._held: dict[tuple[object, ...], socket.socket] = {}  # (peer address) -> our duplicate

    @property
    def corked(self) -> int:
        with self._lock:
            return len(self._held)

    def adopt(self) -> int:
        """Cork every client connection of the server not corked yet; how many are corked now."""
        with self._lock:
            for fd in server_connections(self.port):
                try:
                    s = socket.socket(fileno=os.dup(fd))
                except OSError:
                    continue
                try:
                    peer = tuple(s.getpeername())
                    if peer in self._held or _peer_closed(s):
                        s.close()
                        continue
                    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_CORK, 1)
                except OSError:
                    s.close()
                    continue
                self._held[peer] = s
            return len(self._held)

    def flush(self) -> None:
        """Send what the server wrote since the last flush (uncork, cork again); let go of the
        connections the clients closed."""
        with self._lock:
            for peer, s in list(self._held.items()):
                try:
                    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_CORK, 0)
                    if _peer_closed(s):
                        raise OSError("closed by the client")
                    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_CORK, 1)
                except OSError:
                    del self._held[peer]
                    s.close()

    def release(self) -> None:
        """Uncork every connection and close the duplicates (the server's own stay as they are)."""
        with self._lock:
            for s in self._held.values():
                try:
                    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_CORK, 0)
                except OSError:
                    pass
                s.close()
            self._held.clear()
