"""The ``--scheduler tcp://HOST:PORT`` check: is a Dask scheduler there? One line, within 10 s.

(``tls://HOST:PORT`` too: the TCP connection is checked, then the Client, with Dask's TLS
configuration, does the rest within the deadline; step 2 reads plain TCP framing only.)

Before any run, :func:`probe_scheduler` makes sure the address is a Dask scheduler's, with a
deadline for the whole check (``CONNECT_TIMEOUT_S``) and without trusting what the other end
sends:

1. a TCP connection with the deadline (nothing listening: refused at once; a filtered port:
   the deadline);
2. the protocol: a Dask comm sends its handshake as soon as the connection is accepted, framed
   as distributed's TCP comm frames it (a little-endian u64 byte count, then the frame count
   and the frame sizes). Anything else is not a scheduler: a server that waits for a request
   (``python -m http.server``: nothing comes before the deadline) or one that answers with
   something else (an HTTP reply, an SSH banner: no plausible frame header). distributed
   itself would read a garbage header as a length and try to allocate it ("Unable to allocate
   3.07 EiB") or wait forever;
3. a real ``dask.distributed.Client`` against the address (imported only now, its import not
   counted), in a helper thread joined at a second deadline: the scheduler must answer.

Any failure is a :class:`SchedulerError` naming the address and what was found there.
"""

from __future__ import annotations

import re
import socket
import struct
import threading
import time
from typing import Any

from .errors import ExperimentError

_ADDRESS = re.compile(r"^(?P<scheme>tcp|tls)://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})$")
CONNECT_TIMEOUT_S = 10.0
_MAX_HANDSHAKE_BYTES = 1 << 20  # a handshake is a small dict (a few hundred bytes)
_MAX_FRAMES = 64


class SchedulerError(ExperimentError):
    """The Dask scheduler address is malformed or no Dask scheduler answers there."""


def check_scheduler_address(address: str) -> str:
    """``tcp://HOST:PORT`` or ``tls://HOST:PORT``, or raise :class:`SchedulerError` (one line)."""
    m = _ADDRESS.match(address.strip())
    if m is None or not 0 < int(m.group("port")) < 65536:
        raise SchedulerError(f"--scheduler {address!r}: expected tcp://HOST:PORT or tls://HOST:PORT "
                             "(a Dask scheduler's address)")
    return address.strip()


def _host_port(address: str) -> tuple[str, int]:
    m = _ADDRESS.match(address)
    assert m is not None
    return m.group("host").strip("[]"), int(m.group("port"))


def looks_like_dask_frames(head: bytes) -> bool:
    """The first 16 bytes a Dask TCP comm sends: total byte count, then the number of frames
    (distributed.protocol.utils.pack_frames_prelude), both little-endian u64, plausible for a
    handshake."""
    if len(head) < 16:
        return False
    total, n_frames = struct.unpack("<QQ", head[:16])
    return 0 < n_frames <= _MAX_FRAMES and 8 * (1 + n_frames) <= total <= _MAX_HANDSHAKE_BYTES


def _sniff(address: str, deadline: float) -> None:
    host, port = _host_port(address)
    try:
        sock = socket.create_connection((host, port), timeout=max(0.1, deadline - time.monotonic()))
    except TimeoutError:
        raise SchedulerError(f"--scheduler {address}: no answer to a TCP connection within "
                             f"{CONNECT_TIMEOUT_S:g} s") from None
    except OSError as exc:
        raise SchedulerError(f"--scheduler {address}: cannot connect ({exc.strerror or exc}): no Dask "
                             "scheduler listens there") from None
    if address.startswith("tls://"):  # the server waits for our TLS hello: the Client checks the rest
        sock.close()
        return
    head = b""
    try:
        while len(head) < 16:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock.settimeout(left)
            try:
                chunk = sock.recv(16 - len(head))
            except TimeoutError:
                break
            except OSError as exc:
                raise SchedulerError(f"--scheduler {address}: the connection failed ({exc.strerror or exc})") from None
            if not chunk:
                break
            head += chunk
    finally:
        sock.close()
    if not head:
        raise SchedulerError(f"--scheduler {address}: something listens there but sent nothing within "
                             f"{CONNECT_TIMEOUT_S:g} s; not a Dask scheduler (a scheduler greets at once)")
    if not looks_like_dask_frames(head):
        raise SchedulerError(f"--scheduler {address}: it answers, but not in Dask's protocol "
                             f"(first bytes {head[:16]!r}); not a Dask scheduler")


def _client_within(address: str, deadline: float) -> None:
    """A real Client handshake and identity request, abandoned at the deadline."""
    result: dict[str, Any] = {}

    def attempt() -> None:
        try:
            from dask.distributed import Client

            left = max(0.5, deadline - time.monotonic())
            client = Client(address, timeout=f"{left:.1f}s", set_as_default=False)
            try:
                result["info"] = client.scheduler_info()
            finally:
                client.close(timeout=2)
        except BaseException as exc:  # noqa: BLE001 - reported below, in one line
            result["error"] = exc

    t = threading.Thread(target=attempt, name="dask-probe", daemon=True)
    t.start()
    t.join(max(0.0, deadline - time.monotonic()))
    if t.is_alive():
        raise SchedulerError(f"--scheduler {address}: no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s")
    if "error" in result:
        exc = result["error"]
        text = str(exc).strip().splitlines()
        raise SchedulerError(f"--scheduler {address}: not a working Dask scheduler "
                             f"({text[0] if text else type(exc).__name__})")


def probe_scheduler(address: str) -> str:
    """The checked address, once a Dask scheduler answered there (see the module docstring);
    :class:`SchedulerError` otherwise, within ``CONNECT_TIMEOUT_S``."""
    address = check_scheduler_address(address)
    _sniff(address, time.monotonic() + CONNECT_TIMEOUT_S)
    import dask.distributed  # noqa: F401 - seconds on a loaded machine: not the scheduler's time

    _client_within(address, time.monotonic() + CONNECT_TIMEOUT_S)
    return address
