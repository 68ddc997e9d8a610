"""The bridge's corking of its WebSocket clients' TCP connections (jlo_msgs_py.foxglove.corking),
on real loopback connections in this process: a listening socket stands in for the server's."""

from __future__ import annotations

import select
import socket
from collections.abc import Iterator

import pytest
from jlo_msgs_py.foxglove.corking import Corker, server_connections


@pytest.fixture
def server() -> Iterator[socket.socket]:
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    yield srv
    srv.close()


def connect(srv: socket.socket) -> tuple[socket.socket, socket.socket]:
    """(the client's socket, the server's accepted one)."""
    client = socket.create_connection(srv.getsockname(), timeout=10.0)
    accepted, _ = srv.accept()
    accepted.settimeout(10.0)
    return client, accepted


def corked(s: socket.socket) -> bool:
    return bool(s.getsockopt(socket.IPPROTO_TCP, socket.TCP_CORK))


def test_the_server_connections_are_the_connected_sockets_on_its_port_not_the_listener(server) -> None:
    port = server.getsockname()[1]
    assert server_connections(port) == []
    client, accepted = connect(server)
    other = socket.socket(socket.AF_INET, socket.SOCK_STREAM)  # a socket of this process on another port
    try:
        # the client's own socket has a local port of its own, the listener has no peer
        assert server_connections(port) == [accepted.fileno()]
    finally:
        for s in (client, accepted, other):
            s.close()


def test_adopt_corks_flush_delivers_and_stays_corked_release_uncorks(server) -> None:
    client, accepted = connect(server)
    corker = Corker(server.getsockname()[1])
    try:
        assert not corked(accepted)
        assert corker.adopt() == 1
        assert corked(accepted)  # the option is the socket's: the duplicate set it for the server's fd
        assert corker.adopt() == 1  # the same connection is not taken twice
        accepted.sendall(b"x" * 10)
        corker.flush()
        got = b""
        while len(got) < 10:
            got += client.recv(10 - len(got))
        assert got == b"x" * 10
        assert corked(accepted)  # corked again for the next period
        corker.release()
        assert corker.corked == 0 and not corked(accepted)
    finally:
        corker.release()
        client.close()
        accepted.close()


def test_a_connection_the_client_closed_is_let_go_and_the_server_close_reaches_the_client(server) -> None:
    port = server.getsockname()[1]
    gone, gone_accepted = connect(server)
    stays, stays_accepted = connect(server)
    corker = Corker(port)
    try:
        assert corker.adopt() == 2
        gone.close()  # the client leaves: its EOF waits at the server's socket
        readable, _, _ = select.select([gone_accepted], [], [], 10.0)  # until the FIN is there
        assert readable
        corker.flush()
        assert corker.corked == 1
        # the held duplicate of the other connection is closed on release: the server's close
        # then ends the connection and the client reads EOF (a leaked duplicate would keep it open)
        corker.release()
        stays_accepted.close()
        assert stays.recv(1) == b""
    finally:
        corker.release()
        for s in (gone_accepted, stays, stays_accepted):
            s.close()
