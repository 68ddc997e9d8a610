"""Parameters of the Foxglove bridge (ROS parameters of ``foxglove_bridge``). Pure: no rclpy."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from ..config import ParameterError, param

NODE_NAME = "foxglove_bridge"
SUBPROTOCOL = "foxglove.sdk.v1"  # the one foxglove-sdk 0.30 accepts (see docs/foxglove.md)


@dataclass(frozen=True)
class BridgeParams:
    """What the bridge serves and how much it buffers."""

    address: str = param("127.0.0.1", doc="address the WebSocket server binds (a warning is logged when it is "
                                          "not a loopback address: anyone who reaches it can drive the stack)")
    port: int = param(8765, lo=0, hi=65535, doc="TCP port (0 = any free port, logged at start)")
    client_queue_messages: int = param(1024, lo=1, hi=1_000_000,
                                       doc="per-client outbox of the server (foxglove-sdk message_backlog_size): "
                                           "when a client reads slower than the stack publishes, its oldest "
                                           "messages are dropped")
    send_queue_messages: int = param(10_000, lo=1, hi=10_000_000,
                                     doc="the bridge's queue between its subscriptions and the server: a period's "
                                         "batch larger than this keeps its newest messages, the oldest are "
                                         "dropped and counted (diagnostics)")
    subscription_depth: int = param(100, lo=1, hi=100_000,
                                    doc="DDS history depth of the bridge's subscriptions (best effort, keep-last: "
                                        "a slow bridge never holds a publisher back; samples overwritten before "
                                        "the bridge took them never reach a client)")
    batch_period_s: float = param(0.01, lo=0.0005, hi=1.0,
                                  doc="the bridge takes what its subscriptions hold this often, in batches: "
                                      "a client sees a message at most this much later [s]; "
                                      "subscription_depth must hold one period's messages of a topic")
    max_rate_hz: float = param(1000.0, lo=0.0, hi=1_000_000.0,
                               doc="at most this many messages a second of each topic reach the clients, "
                                   "evenly thinned by the publisher's time stamps (what is left out is "
                                   "counted as rate_limited); 0 = every message. The default is the "
                                   "contract's real-time cycle rate: a paced 1 kHz loop passes whole, an "
                                   "unpaced lock-step loop (several kHz per topic) is shown at 1 kHz, as "
                                   "each message costs the viewer's CPU too [1/s]")
    discovery_period_s: float = param(0.5, lo=0.01, hi=60.0, doc="how often the ROS graph is read for new or "
                                                                  "gone topics, services and nodes [s]")
    time_period_s: float = param(0.02, lo=0.001, hi=10.0,
                                 doc="with use_sim_time: /clock is sent to the clients (time capability) at most "
                                     "this often, in wall time, and at most once per batch_period_s [s]")
    service_timeout_s: float = param(2.0, lo=0.01, hi=60.0,
                                     doc="a service call or parameter request the bridge forwards fails after this "
                                         "long without an answer [s]")
    nice: int = param(10, lo=0, hi=19,
                      doc="niceness the executable adds to all its threads, and gives its autogroup when "
                          "no other process of its session works (Linux nice; 0 = unchanged): the live view "
                          "takes the CPU the lock-step loop leaves; what it cannot take in time is "
                          "overwritten in its subscriptions or dropped from its queue and counted")
    sched_idle: bool = param(True, doc="the executable puts all its threads in Linux's idle scheduling class "
                                       "(SCHED_IDLE): a thread of its session that wakes (a launch file's "
                                       "lock-step loop) takes the CPU from them at once")
    cork_clients: bool = param(True, doc="cork the TCP connections of the clients that watch a channel and "
                                          "uncork them every batch_period_s, so the server's one write per "
                                          "message leaves in a few full segments a period instead of one "
                                          "segment (and one wake-up of the client) per message")
    include_hidden: bool = param(False, doc="also serve hidden topics and services (a path part starting with '_')")

    def __post_init__(self) -> None:
        if not self.address.strip():
            raise ParameterError("parameter 'address' = '' is not an address (e.g. 127.0.0.1)")


def is_loopback(address: str) -> bool:
    """127.0.0.0/8, ::1 and 'localhost' are loopback; anything else (0.0.0.0 too) is not."""
    if address.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(address.strip().strip("[]")).is_loopback
    except ValueError:
        return False
