"""The WebSocket server's callbacks (foxglove-sdk calls them from its own threads) -> the bridge:
subscriptions of its channels (and the corking of the connection), parameters, the connection
graph."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from foxglove.websocket import ChannelView, Client

if TYPE_CHECKING:
    from .bridge import FoxgloveBridge


class ServerCallbacks:
    """The server's callbacks (its threads) -> the bridge's public methods."""

    def __init__(self, bridge: FoxgloveBridge) -> None:
        self.b = bridge

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.b.watcher_subscribed(client.id, channel.id)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:  # also on a disconnect
        self.b.watcher_unsubscribed(client.id, channel.id)

    def on_get_parameters(self, client: Client, param_names: list[str], request_id: str | None = None) -> list[Any]:
        return self.b.caps.get_parameters(param_names)

    def on_set_parameters(self, client: Client, parameters: list[Any], request_id: str | None = None) -> list[Any]:
        return self.b.caps.set_parameters(parameters)

    def on_connection_graph_subscribe(self) -> None:
        self.b.caps.graph_wanted = True

    def on_connection_graph_unsubscribe(self) -> None:
        self.b.caps.graph_wanted = False
