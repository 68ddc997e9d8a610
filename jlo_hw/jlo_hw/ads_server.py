"""The emulator's ADS/TCP server: one thread serves every client *and* runs the PLC task.

pyads's own test server (``pyads.testserver.AdsTestServer``) runs a thread per client beside the
caller's threads; in the emulator that was one thread stepping the PLC every millisecond and one
answering the bridge's two requests per cycle, in one interpreter: each woke the other up and
waited for the GIL (Python hands it over every ``sys.getswitchinterval()``), a request's answer
then came hundreds of microseconds late and the PLC cycle ran late in turn. A TwinCAT PLC serves
ADS between (beside) its task cycles; :meth:`AdsServer.serve_until` does the same in the task's
own thread: it waits in ``select`` for a request until the next PLC cycle is due, answers it at
once, and returns at the deadline; the task steps the PLC and calls it again.

Framing is the AMS/TCP header's (6 bytes: 2 reserved, the length of the AMS packet), so a
request split over two reads or two requests in one read are handled as they come. The packets
are parsed and built with the test server's own ``construct_request``/``construct_response``
and answered by a pyads handler (:class:`jlo_hw.emulator.PlcHandler`, an ``AdvancedHandler``).
"""

from __future__ import annotations

import select
import socket
import struct
import time
from typing import Any

from pyads.testserver.testserver import AdsClientConnection

_TCP_HEADER = struct.Struct("<HI")  # reserved, length of the AMS packet that follows
AMS_HEADER_LEN = 32


class AdsServer:
    """A listening ADS/TCP socket and its clients, served from the caller's thread."""

    def __init__(self, handler: Any, ip_address: str, port: int) -> None:
        self.handler = handler
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.listener.bind((ip_address, port))
            self.listener.listen(5)
        except OSError:
            self.listener.close()
            raise
        self.listener.setblocking(False)
        self._buffers: dict[socket.socket, bytearray] = {}
        self._socks: list[socket.socket] = [self.listener]
        self.malformed = 0

    def serve_until(self, deadline_ns: int) -> None:
        """Answer requests as they come until ``deadline_ns`` (CLOCK_MONOTONIC)."""
        clock = time.monotonic_ns
        while True:
            rem = deadline_ns - clock()
            if rem <= 0:
                return
            ready, _, _ = select.select(self._socks, [], [], rem * 1e-9)
            for sock in ready:
                if sock is self.listener:
                    self._accept()
                else:
                    self._receive(sock)

    def _accept(self) -> None:
        try:
            client, _address = self.listener.accept()
        except OSError:
            return
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        client.setblocking(False)
        self._buffers[client] = bytearray()
        self._socks.append(client)

    def _drop(self, sock: socket.socket) -> None:
        self._buffers.pop(sock, None)
        if sock in self._socks:
            self._socks.remove(sock)
        try:
            sock.close()
        except OSError:
            pass

    def _receive(self, sock: socket.socket) -> None:
        try:
            data = sock.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._drop(sock)
            return
        buf = self._buffers[sock]
        buf += data
        while len(buf) >= _TCP_HEADER.size:
            _reserved, length = _TCP_HEADER.unpack_from(buf)
            end = _TCP_HEADER.size + length
            if len(buf) < end:
                return
            frame = bytes(buf[:end])
            del buf[:end]
            if length < AMS_HEADER_LEN:
                self.malformed += 1
                continue
            request = AdsClientConnection.construct_request(frame)
            response = self.handler.handle_request(request)
            try:
                sock.sendall(AdsClientConnection.construct_response(response, request))
            except OSError:
                self._drop(sock)
                return

    def close(self) -> None:
        for sock in list(self._socks):
            self._drop(sock)
