"""The WebSocket server's callbacks (foxglove-sdk calls them from its own threads) -> the bridge:
subscriptions of its channels (and the corking of the connection), parameters, the connection
graph."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from foxglove.websocket import ChannelView, Client

if TYPE_CHECKING:
    from .bridge import FoxgloveBridge


class ServerCallbacks:
    """The server's callbacks (its threads) -> the bridge."""

    def __init__(self, bridge: FoxgloveBridge) -> None:
        self.b = bridge

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self.b._lock:
            self.b._watchers.setdefault(client.id, set()).add(channel.id)
        if self.b._corker is not None:
            self.b._corker.adopt()
            self.b._pump_wake.set()  # flushes from now on
        self.b.client_subscribed(channel.id)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:  # also on a disconnect
        with self.b._lock:
            chans = self.b._watchers.get(client.id, set())
            chans.discard(channel.id)
            if not chans:
                self.b._watchers.pop(client.id, None)
            left, watching = not chans, bool(self.b._watchers)
        if self.b._corker is not None and left:  # which connection was its is not known: all again
            self.b._corker.release()
            if watching:
                self.b._corker.adopt()
        self.b.client_unsubscribed(channel.id)

    def on_get_parameters(self, client: Client, param_names: list[str], request_id: str | None = None) -> list[Any]:
        return self.b.caps.get_parameters(param_names)

    def on_set_parameters(self, client: Client, parameters: list[Any], request_id: str | None = None) -> list[Any]:
        return self.b.caps.set_parameters(parameters)

    def on_connection_graph_subscribe(self) -> None:
        self.b.caps.graph_wanted = True

    def on_connection_graph_unsubscribe(self) -> None:
        self.b.caps.graph_wanted = False
