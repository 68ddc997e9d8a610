"""The Foxglove bridge node: the ROS graph as channels of a foxglove-sdk WebSocket server.

* **Topics.** Every ``discovery_period_s`` the node reads the graph. Each topic in its namespace
  (and below; every topic when the namespace is ``/``) with one type whose ``.msg`` definition is
  installed becomes a channel: message encoding ``cdr``, schema encoding ``ros2msg``, schema name
  the ROS type (``sensor_msgs/msg/JointState``), schema data the full definition
  (:mod:`.msgdefs`). A topic that disappears is unadvertised.
* **Only what is watched costs.** The ROS subscription of a channel exists only while at least
  one client is subscribed to it (the server's ``on_subscribe`` / ``on_unsubscribe``); with nobody
  watching the bridge has no subscription on the stack's topics at all.
* **Bytes as they come, in batches.** The subscriptions are raw (CDR bytes as DDS delivered them,
  never deserialized or re-serialized) and are not on the executor: a pump thread wakes every
  ``batch_period_s`` and takes every message each subscription holds, so the bridge wakes ~100
  times a second instead of once per message (7 topics at 1 kHz: 7000 executor callbacks a second
  cost more CPU than the two cores' loop could spare). QoS: best effort, keep-last
  ``subscription_depth`` (it must hold one period's messages), so a slow bridge never makes a
  reliable keep-all publisher of the lock-step loop wait; topics whose publishers are all
  transient-local (latched: drive status, active controller, events) are subscribed reliable +
  transient-local so the last value arrives.
* **Two bounded queues, oldest dropped.** The pump puts each batch through the bridge's send
  queue (``send_queue_messages``: a batch larger than that keeps its newest, the oldest are dropped
  and counted) and hands it to the server itself: foxglove-sdk's ``Channel.log`` never waits (it
  encodes the message and offers it to each subscribed client's outbox, ``client_queue_messages``,
  foxglove-sdk's ``message_backlog_size``, which drops that client's oldest message when full), so
  a second thread would only add a wake-up and a GIL hand-over per batch. Neither the pump nor the
  loop ever waits for a browser.
* **Log time** (:mod:`.batch`): DDS's reception time stamp; with ``use_sim_time`` the last /clock
  that arrived before the message. The pump takes /clock itself (every period, watched or not),
  sets the node's ROS clock from it (no executor callback per cycle) and sends it to the clients
  (the time capability, at most every ``time_period_s``); a client watching /clock gets those.
* **Full segments to the clients** (``cork_clients``): the pump uncorks the corked client
  connections once a period, so a period's messages leave in a few full TCP segments (:mod:`.corking`).
* **At most ``max_rate_hz`` per topic** to the clients, evenly thinned (:mod:`.rate_limit`; 0 = all).
* **Counters** (``stats()``, and 1 Hz on ``diagnostics``): taken from ROS, handed to the server,
  dropped from the send queue, lost before the pump took them (:mod:`.gaps`), left out by the rate
  limit; clients; subscribed topics.

Services, parameters, the connection graph and the time capability are :mod:`.capabilities`; the
server's callbacks into the bridge are :mod:`.server_callbacks`.
"""

from __future__ import annotations

import collections
import functools
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import foxglove
from foxglove.websocket import Capability
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..callbacks import shutdown_safe
from ..cli.common import CliError, get_type
from ..config import load
from ..ros_params import NODE_KWARGS, declare_schema, schema_names, take_overrides
from ..topics import DIAGNOSTICS, is_hidden
from . import batch, msgdefs
from .capabilities import Capabilities
from .corking import Corker
from .gaps import SequenceGaps
from .params import NODE_NAME, BridgeParams, is_loopback
from .rate_limit import RateLimit
from .send_queue import bounded
from .server_callbacks import ServerCallbacks


@dataclass
class TopicChannel:
    """A served topic: its channel, and its ROS subscription while a client watches it."""

    topic: str
    msgtype: str
    channel: Any
    clients: int = 0
    subscription: Any = None  # the rcl subscription the pump takes from, while a client watches
    received: int = 0
    cls: Any = None
    gaps: SequenceGaps = field(default_factory=SequenceGaps)  # lost before the pump took them (pump thread)
    writers: int = 0  # the topic's publishers at the last discovery (gaps count with exactly one)


@dataclass
class Stats:
    received: int = 0  # messages the ROS callbacks took
    forwarded: int = 0  # handed to the server
    dropped: int = 0  # dropped from the bridge's full send queue (the oldest)
    lost: int = 0  # lost by its subscriptions before it took them (sequence gaps, one publisher per topic)
    clients: int = 0
    subscribed: list[str] = field(default_factory=list)
    corked: int = 0  # client connections corked now (cork_clients)
    rate_limited: int = 0  # left out by max_rate_hz


class FoxgloveBridge(Node):
    """See the module docstring. Raises ParameterError on a bad parameter and RuntimeError when
    the server cannot listen (address in use ...)."""

    def __init__(self, *, context: Any = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Any] | None = None, namespace: str | None = None,
                 use_global_arguments: bool = True) -> None:
        super().__init__(NODE_NAME, context=context, cli_args=cli_args, namespace=namespace,
                         parameter_overrides=parameter_overrides, use_global_arguments=use_global_arguments,
                         **NODE_KWARGS)
        self.server: Any = None
        self._started = False  # the pump and the subscriptions exist (close() undoes them)
        self._stopping = False
        self.dropped = 0
        self._pump: threading.Thread | None = None
        self._corker: Corker | None = None
        try:
            over = take_overrides(self, schema_names(BridgeParams), argv=None if use_global_arguments else [],
                                  cli_args=cli_args)
            self.params: BridgeParams = load(BridgeParams, over)
            declare_schema(self, self.params, read_only=True)
            self._start()
        except BaseException:
            self.close()
            raise

    # ---- start / stop ---------------------------------------------------------------------
    def _start(self) -> None:
        p = self.params
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self._ros_clock = self.get_clock()
        if self.sim_time:  # the pump takes /clock and sets this clock, not an executor callback per cycle
            self._time_source.detach_node()
        self._ops: collections.deque[Any] = collections.deque()  # work for the executor thread
        self._lock = threading.Lock()
        self.topics: dict[str, TopicChannel] = {}
        self._by_id: dict[int, TopicChannel] = {}
        self._skipped: set[str] = set()
        self._watchers: dict[int, set[int]] = {}  # client id -> the channels it is subscribed to
        self.received = 0
        self.forwarded = 0
        self.lost = 0
        self.rate_limit = RateLimit(p.max_rate_hz, burst=p.max_rate_hz * p.batch_period_s)  # the pump's
        self._clock_sub: Any = None  # with use_sim_time: /clock, taken by the pump
        self._sim_now = 0
        self._started = True
        self.context_fx = foxglove.Context()
        self.caps = Capabilities(self, p)
        caps = [Capability.Services, Capability.Parameters, Capability.ConnectionGraph]
        if self.sim_time:
            caps.append(Capability.Time)
        try:
            self.server = foxglove.start_server(
                name=f"jlo {self.get_fully_qualified_name()}", host=p.address, port=p.port, capabilities=caps,
                server_listener=ServerCallbacks(self), supported_encodings=["cdr"], context=self.context_fx,
                message_backlog_size=p.client_queue_messages)
        except Exception as exc:  # noqa: BLE001 - the SDK's error for a port in use, a bad address
            raise RuntimeError(f"cannot serve on {p.address}:{p.port}: {str(exc).splitlines()[0]}") from None
        self.caps.attach(self.server)
        if p.cork_clients:
            self._corker = Corker(int(self.server.port))
        if self.sim_time:
            from rosgraph_msgs.msg import Clock

            self._clock_sub = self._raw_subscription(Clock, "/clock", QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=self.params.subscription_depth,
                reliability=ReliabilityPolicy.BEST_EFFORT))
        self._pump_wake = threading.Event()
        self._pump = threading.Thread(target=self._pump_loop, name="foxglove-pump", daemon=True)
        self._pump.start()
        from diagnostic_msgs.msg import DiagnosticArray

        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        ctx = self.context
        self.every(p.discovery_period_s, shutdown_safe(ctx, self.discover))
        self.every(1.0, shutdown_safe(ctx, self._publish_diagnostics))
        self.discover()
        url = f"ws://{p.address}:{self.server.port}"
        self.get_logger().info(f"serving {self.get_namespace()} on {url} (subprotocol foxglove.sdk.v1; "
                               f"{len(self.topics)} topic(s) now{', sim time from /clock' if self.sim_time else ''})")
        if not is_loopback(p.address):
            self.get_logger().warning(f"address {p.address} is not a loopback address: every host that reaches "
                                      f"port {self.server.port} can watch the stack, call its services and set "
                                      "its parameters")

    def every(self, period_s: float, callback: Any) -> Any:
        """A timer on the steady clock: with use_sim_time the node's clock follows /clock, which
        stands still between runs, jumps back when a plant starts over, or is not there at all."""
        from rclpy.clock import Clock, ClockType

        return self.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def port(self) -> int:
        return int(self.server.port)

    def close(self) -> None:
        """Stop the server and the pump thread, then destroy the node (idempotent)."""
        if self._corker is not None:
            self._corker.release()
        if self.server is not None:
            self.server.stop()
            self.server = None
        self._stopping = True
        if self._pump is not None:
            self._pump_wake.set()
            self._pump.join(timeout=5.0)
            self._pump = None
        if self._started:
            with self._lock:
                handles = [tc.subscription for tc in self.topics.values() if tc.subscription is not None]
                handles += [self._clock_sub] if self._clock_sub is not None else []
                for tc in self.topics.values():
                    tc.subscription = None
                self._clock_sub = None
            for h in {id(h): h for h in handles}.values():  # /clock's may serve its channel too
                h.destroy_when_not_in_use()
        self.destroy_node()

    # ---- discovery (executor thread) ---------------------------------------------------------
    def in_scope(self, name: str) -> bool:
        ns = self.get_namespace()
        if not self.params.include_hidden and is_hidden(name):
            return False
        return ns == "/" or name == ns or name.startswith(ns + "/")

    def discover(self) -> None:
        self._run_ops()  # any queued before the node was on an executor
        graph = dict(self.get_topic_names_and_types())
        for topic, types in graph.items():
            if not self.in_scope(topic) or topic in self._skipped:
                continue
            tc = self.topics.get(topic)
            if tc is not None and [tc.msgtype] == types:
                continue
            if tc is not None:  # the type changed: advertise it anew
                self._remove(tc)
            if len(types) != 1:
                self._skip(topic, f"publishers disagree on the type ({', '.join(types)})")
                continue
            self._add(topic, types[0])
        for topic in [t for t in self.topics if t not in graph]:
            self._remove(self.topics[topic])
        for tc in list(self.topics.values()):  # the lost samples are counted with one publisher
            if tc.subscription is not None:
                tc.writers = self.count_publishers(tc.topic)
        self.caps.refresh()

    def _skip(self, topic: str, why: str) -> None:
        self._skipped.add(topic)
        self.get_logger().warning(f"not serving {topic}: {why}")

    def _add(self, topic: str, msgtype: str) -> None:
        try:
            definition = msgdefs.message_definition(msgtype)
            get_type(msgtype)
        except (msgdefs.DefinitionError, CliError) as exc:
            self._skip(topic, str(exc))
            return
        schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=definition.encode())
        ch = foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self.context_fx)
        tc = TopicChannel(topic, msgtype, ch)
        with self._lock:
            self.topics[topic] = tc
            self._by_id[ch.id()] = tc

    def _remove(self, tc: TopicChannel) -> None:
        with self._lock:
            self.topics.pop(tc.topic, None)
            self._by_id.pop(tc.channel.id(), None)
        self._unsubscribe(tc)
        tc.channel.close()

    # ---- subscriptions on demand -------------------------------------------------------------
    def _run_ops(self) -> None:
        while self._ops:
            self._ops.popleft()()

    def call_soon(self, fn: Any) -> None:
        """Run ``fn`` in the executor thread (the server's callbacks come from its own threads): as a
        task of the node's executor (``create_task`` is thread-safe in rclpy's executors: it queues
        the task and wakes the executor), so the executor wakes for it and not on a polling timer.
        Before the node is on an executor, the next discovery runs it."""
        self._ops.append(fn)
        ex = self.executor
        if ex is not None:
            ex.create_task(shutdown_safe(self.context, self._run_ops))

    def watcher_subscribed(self, client_id: int, channel_id: int) -> None:
        """A client subscribed to a channel (the server's thread): the connections are corked from
        now on and the ROS side subscribes for the first watcher of the channel."""
        with self._lock:
            self._watchers.setdefault(client_id, set()).add(channel_id)
        if self._corker is not None:
            self._corker.adopt()
            self._pump_wake.set()  # flushes from now on
        self.client_subscribed(channel_id)

    def watcher_unsubscribed(self, client_id: int, channel_id: int) -> None:
        """A client unsubscribed from a channel, also on its disconnect (the server's thread)."""
        with self._lock:
            chans = self._watchers.get(client_id, set())
            chans.discard(channel_id)
            if not chans:
                self._watchers.pop(client_id, None)
            left, watching = not chans, bool(self._watchers)
        if self._corker is not None and left:  # which connection was its is not known: all again
            self._corker.release()
            if watching:
                self._corker.adopt()
        self.client_unsubscribed(channel_id)

    def client_subscribed(self, channel_id: int) -> None:
        with self._lock:
            tc = self._by_id.get(channel_id)
            if tc is None:
                return
            tc.clients += 1
            first = tc.clients == 1
        if first:
            self.call_soon(functools.partial(self._subscribe, tc))

    def client_unsubscribed(self, channel_id: int) -> None:
        with self._lock:
            tc = self._by_id.get(channel_id)
            if tc is None or tc.clients == 0:
                return
            tc.clients -= 1
            last = tc.clients == 0
        if last:
            self.call_soon(functools.partial(self._unsubscribe, tc))

    def _raw_subscription(self, cls: Any, topic: str, qos: QoSProfile) -> Any:
        """An rcl subscription of this node that no executor takes from: the pump does."""
        from rclpy.type_support import check_is_valid_msg_type

        check_is_valid_msg_type(cls)
        with self.handle:
            return _rclpy.Subscription(self.handle, cls, topic, qos.get_c_qos_profile())

    def _subscribe(self, tc: TopicChannel) -> None:
        if tc.subscription is not None or tc.clients == 0 or self.topics.get(tc.topic) is not tc:
            return
        tc.gaps.restart()
        tc.writers = self.count_publishers(tc.topic)
        if self._clock_sub is not None and tc.topic == "/clock":  # the pump's own /clock serves the channel
            with self._lock:
                tc.subscription = self._clock_sub
            self._pump_wake.set()
            return
        pubs = self.get_publishers_info_by_topic(tc.topic)
        latched = bool(pubs) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        reliable = latched and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.params.subscription_depth,
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        tc.cls = get_type(tc.msgtype)
        handle = self._raw_subscription(tc.cls, tc.topic, qos)
        with self._lock:
            tc.subscription = handle
        self._pump_wake.set()

    def _unsubscribe(self, tc: TopicChannel) -> None:
        if tc.subscription is None or tc.clients != 0:
            return
        with self._lock:
            gone = tc.subscription
            tc.subscription = None
        if gone is not self._clock_sub:
            gone.destroy_when_not_in_use()

    # ---- the data path -----------------------------------------------------------------------
    @staticmethod
    def _take_all(handle: Any, cls: Any, channel: Any, out: list[batch.Message], seqs: list[int | None],
                  limit: RateLimit | None = None, stamps: list[int] | None = None) -> int:
        """Every message ``handle`` holds: its publisher's sequence number to ``seqs`` and, unless
        ``limit`` leaves it out (by its publisher's time stamp, to ``stamps`` if given),
        (reception time, ``channel``, CDR bytes) to ``out``; how many it took."""
        from rclpy.exceptions import InvalidHandle

        n = len(seqs)
        try:
            with handle:
                while (got := handle.take_message(cls, True)) is not None:
                    info = got[1]
                    seqs.append(info["publication_sequence_number"])
                    if stamps is not None:
                        stamps.append(info["source_timestamp"])
                    if limit is None or limit.keep(channel, info["source_timestamp"]):
                        out.append((info["received_timestamp"], channel, got[0]))
        except InvalidHandle:  # destroyed meanwhile (unsubscribed, shutting down)
            pass
        return len(seqs) - n

    def _pump_loop(self) -> None:
        from rclpy.clock import ClockType
        from rclpy.time import Time
        from rosgraph_msgs.msg import Clock

        _name_os_thread(b"foxglove-pump")
        period, time_period = self.params.batch_period_s, self.params.time_period_s
        next_time = 0.0  # monotonic time of the next time broadcast (sim time)
        watched: list[tuple[TopicChannel, Any]] = []
        while not self._stopping:
            # nothing watched (nor a corked connection to flush) and wall time: asleep until a subscribe
            corked = self._corker is not None and self._corker.corked > 0
            self._pump_wake.wait(period if watched or self.sim_time or corked else None)
            self._pump_wake.clear()
            if self._corker is not None:
                self._corker.flush()  # what the server wrote in the last period, in full segments
            with self._lock:
                clock_sub = self._clock_sub
                watched = [(tc, tc.subscription) for tc in self.topics.values()
                           if tc.subscription is not None and tc.subscription is not clock_sub]
                clock_tc = next((tc for tc in self.topics.values()
                                 if clock_sub is not None and tc.subscription is clock_sub), None)
            taken: list[batch.Message] = []
            limit, n_taken = (self.rate_limit if self.rate_limit.active else None), 0
            for tc, handle in watched:
                seqs: list[int | None] = []
                # foxglove-sdk's channel without its Python wrapper's checks (BaseChannel.log)
                n = self._take_all(handle, tc.cls, tc.channel.base, taken, seqs, limit)
                tc.received += n
                n_taken += n
                tc.gaps.publishers(tc.writers)
                self.lost += tc.gaps.feed(seqs)
            if self.sim_time:
                clocks: list[batch.Message] = []
                clock_seqs: list[int | None] = []
                clock_stamps: list[int] = []  # every /clock sets the time; the limit thins the channel's copy
                if clock_sub is not None:
                    self._take_all(clock_sub, Clock, clock_tc.channel.base if clock_tc else None, clocks, clock_seqs,
                                   None, clock_stamps)
                if clock_tc is not None:  # a client watches /clock: the same messages, forwarded
                    clock_tc.received += len(clocks)
                    n_taken += len(clocks)
                    clock_tc.gaps.publishers(clock_tc.writers)
                    self.lost += clock_tc.gaps.feed(clock_seqs)
                    taken += self.rate_limit.thin(clocks, clock_stamps)
                self.received += n_taken
                before = self._sim_now
                logged, self._sim_now = batch.by_clock(taken, clocks, before)
                if self._sim_now != before:
                    self._ros_clock.set_ros_time_override(Time(nanoseconds=self._sim_now,
                                                               clock_type=ClockType.ROS_TIME))
                if (now := time.monotonic()) >= next_time:  # the time capability, from here: no timer
                    next_time = now + time_period
                    self.caps.broadcast_time(self._sim_now)
            else:
                self.received += n_taken
                logged = batch.by_reception(taken)
            logged, dropped = bounded(logged, self.params.send_queue_messages)
            self.dropped += dropped
            self._send(logged)

    def _send(self, items: list[tuple[Any, bytes, int]]) -> None:
        """Hand a batch to the server (foxglove-sdk ``BaseChannel.log``: never waits, see above)."""
        for ch, data, t in items:
            ch.log(data, t)
        self.forwarded += len(items)

    def stats(self) -> Stats:
        with self._lock:
            subscribed = sorted(t for t, tc in self.topics.items() if tc.subscription is not None)
        return Stats(self.received, self.forwarded, self.dropped, self.lost,
                     len(self._watchers), subscribed, self._corker.corked if self._corker else 0,
                     self.rate_limit.limited)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        s = self.stats()
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.get_fully_qualified_name()}: websocket",
                              hardware_id="foxglove",
                              message=f"{s.clients} client(s), {len(s.subscribed)} topic(s) watched")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ("port", self.port), ("clients", s.clients), ("received", s.received), ("forwarded", s.forwarded),
            ("dropped_send_queue", s.dropped), ("lost_before_take", s.lost), ("corked_connections", s.corked),
            ("rate_limited", s.rate_limited),
            ("subscribed_topics", ",".join(s.subscribed)))]
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def _name_os_thread(name: bytes) -> None:
    """The calling thread's name for the kernel (``top -H``, /proc/PID/task/TID/comm; Python 3.11's
    thread names are its own): Linux ``prctl(PR_SET_NAME)``, at most 15 bytes; elsewhere nothing."""
    import ctypes
    import ctypes.util

    try:
        ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True).prctl(15, name[:15], 0, 0, 0)
    except (OSError, AttributeError):
        pass
