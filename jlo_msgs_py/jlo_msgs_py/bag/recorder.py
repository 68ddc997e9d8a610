"""``ros2 bag record``: subscribe to topics as raw CDR and write them into a rosbag2 MCAP bag.

How nothing gets lost:

* Subscriptions are ``raw=True``: the callback gets the wire bytes and only stamps and queues
  them (no deserialisation). Their history depth (``queue_depth``, default 10 000) is far
  larger than any publisher's, so DDS never overwrites a sample the executor has not taken yet.
  It is also deeper than a keep-all writer's history (5000 samples): a keep-last reader
  shallower than that can go deaf for good after its process was stopped while the lock-step
  loop ran (Fast DDS 2.14; jlo_msgs_py.topics.CYCLE_SUB_QOS), one this deep cannot.
* A writer thread takes the queue and writes with rosbags' Writer (:class:`~.writer.BagWriter`),
  in batches (``WRITE_BATCH_S``); the callbacks never wait for the disk.
* ``received`` counts what the callbacks got, ``written`` what reached the bag; on close the
  queue is drained completely, and both counts go into the bag's ``custom_data``.

The log time of a message is its receive time: wall clock (``time.time_ns``) or, with
``use_sim_time``, the node's ROS clock (driven by /clock), as rosbag2 does -- except that
messages arriving before the node's clock got its first /clock are held and stamped with that
first clock time, instead of log time 0 (rosbag2 writes 0, which puts them "decades" before the rest).

Topic discovery polls the ROS graph (``polling_interval_s``): a topic is subscribed once it has a
publisher, with the rosbag2 QoS rule (reliable / transient-local only if every publisher offers
it) and the publishers' profiles stored as ``offered_qos_profiles``.
"""

from __future__ import annotations

import functools
import gc
import importlib
import queue
import re
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..topics import Names, is_hidden, normalize_namespace, resolve
from .errors import BagError, RecordError
from .qos import dict_to_profile, profile_to_dict, subscription_profile
from .writer import DEFAULT_FLUSH_INTERVAL_S, DEFAULT_MAX_CACHE_BYTES, BagWriter

_STOP = object()
# The writer thread takes what is queued, writes it, then waits this long before it looks again:
# at 1 kHz with ~6 messages per cycle it wakes ~200 times a second instead of once per message (a
# wake-up per message, with the GIL handed over each time, was a CPU cost the lock-step loop
# beside it paid on two cores). Nothing waits for the disk meanwhile: the queue is unbounded.
WRITE_BATCH_S = 0.005
SPIN_SLICE_S = 0.05  # `ros2 bag record` looks for a stop request (a signal, a limit) this often


@dataclass(frozen=True)
class RecordOptions:
    """What to record and how (the ``ros2 bag record`` arguments)."""

    output: Path
    topics: tuple[str, ...] = ()
    all_topics: bool = False
    regex: str | None = None  # record topics matching this (as rosbag2's -e)
    exclude: str | None = None  # ... but not these (rosbag2's -x / --exclude-regex)
    include_hidden_topics: bool = False
    use_sim_time: bool = False
    max_duration_s: float | None = None  # stop when the bag spans this much log time
    max_size_bytes: int | None = None  # stop when the storage file reaches this size
    max_cache_bytes: int = DEFAULT_MAX_CACHE_BYTES
    flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S
    queue_depth: int = 10_000
    polling_interval_s: float = 0.1
    qos_overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    node_name: str = "jlo_bag_recorder"
    compression: str = ""  # "zstd": MCAP chunk compression (--compression-format zstd)
    # Where relative topic names (``jlo/state``) are resolved: None = the recorder
    # node's namespace ('/' unless ``--ros-args -r __ns:=/left``). Recorded names are absolute.
    namespace: str | None = None

    def __post_init__(self) -> None:
        if not (self.topics or self.all_topics or self.regex):
            raise RecordError("nothing to record: name topics, or use -a/--all or -e/--regex")
        for name, value in (("--max-duration", self.max_duration_s), ("--max-size", self.max_size_bytes)):
            if value is not None and value <= 0:
                raise RecordError(f"{name} must be > 0, got {value}")
        from rclpy.validate_full_topic_name import validate_full_topic_name

        for t in self.topics:
            try:
                validate_full_topic_name(t if t.startswith("/") else "/" + t)
            except Exception as exc:  # noqa: BLE001 - InvalidTopicNameException: one line
                why = str(exc).splitlines()[0].split(": ", 1)[-1].rstrip(":")
                raise RecordError(f"{t!r} is not a topic name: {why}") from None
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.node_name):
            raise RecordError(f"--node-name {self.node_name!r} is not a ROS node name (letters, digits and '_', "
                              "not starting with a digit)")
        if self.queue_depth < 1:
            raise RecordError(f"--queue-depth must be >= 1, got {self.queue_depth}")
        if self.flush_interval_s < 0:
            raise RecordError(f"--flush-interval must be >= 0 s, got {self.flush_interval_s}")
        for pattern in (self.regex, self.exclude):
            if pattern is not None:
                try:
                    re.compile(pattern)
                except re.error as exc:
                    raise RecordError(f"bad regular expression {pattern!r}: {exc}") from None


@dataclass
class TopicStats:
    topic: str
    msgtype: str
    received: int = 0
    written: int = 0
    latest: bytes = field(default=b"", repr=False, compare=False)  # the newest message (serialized)


@dataclass(frozen=True)
class RecordStats:
    """Result of a recording: per-topic counts, and what could not be recorded and why."""

    path: Path
    topics: tuple[TopicStats, ...]
    skipped: dict[str, str]  # topic -> reason
    never_seen: tuple[str, ...]
    stop_reason: str

    @property
    def received(self) -> int:
        return sum(t.received for t in self.topics)

    @property
    def written(self) -> int:
        return sum(t.written for t in self.topics)

    @property
    def lost(self) -> int:
        return self.received - self.written

    def report(self) -> str:
        lines = [f"recorded {self.path}: received {self.received}, written {self.written}, lost {self.lost} "
                 f"({self.stop_reason})"]
        for t in self.topics:
            lines.append(f"  {t.topic} [{t.msgtype}]: received {t.received}, written {t.written}")
        for topic, why in self.skipped.items():
            lines.append(f"  not recorded: {topic}: {why}")
        for topic in self.never_seen:
            lines.append(f"  not recorded: {topic}: no publisher appeared")
        return "\n".join(lines)


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type`` (needed for the type support of a subscription)."""
    pkg, sep, name = msgtype.partition("/msg/")
    if not sep or not name:
        raise RecordError(f"{msgtype!r} is not a message type name (expected pkg/msg/Type)")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise RecordError(f"message type {msgtype} is not installed in this Python environment") from None


class Recorder:
    """A recording in progress: one node (in ``context``) plus a writer thread.

    Add :attr:`node` to an executor and spin it; call :meth:`close` to finish the bag. The CLI's
    :func:`record` does exactly that in its own process.
    """

    def __init__(self, context: Any, options: RecordOptions) -> None:
        import rclpy
        from rclpy.parameter import Parameter

        self.options = options
        self._bag = BagWriter(options.output, max_cache_bytes=options.max_cache_bytes,
                              flush_interval_s=options.flush_interval_s, compression=options.compression)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._stats: list[TopicStats] = []
        self._subscribed: dict[str, Any] = {}
        self.skipped: dict[str, str] = {}
        self._stopping = False
        self.stop_reason = "stopped"
        self._first_log_ns: int | None = None
        self._max_duration_ns = None if options.max_duration_s is None else int(options.max_duration_s * 1e9)
        self._write_error: BaseException | None = None
        self._before_clock: list[tuple[int, bytes]] = []  # use_sim_time: received before the first /clock
        self._regex = re.compile(options.regex) if options.regex else None
        self._exclude = re.compile(options.exclude) if options.exclude else None
        kw = {} if options.namespace is None else {"namespace": normalize_namespace(options.namespace)}
        try:
            self.node = rclpy.create_node(
                options.node_name, context=context, start_parameter_services=False,
                parameter_overrides=[Parameter("use_sim_time", value=bool(options.use_sim_time))], **kw)
        except Exception as exc:  # noqa: BLE001 - e.g. an invalid --node-name: one line, no bag left
            self._bag.abort()
            shutil.rmtree(options.output, ignore_errors=True)
            raise RecordError(f"cannot start the recorder node: {str(exc).splitlines()[0]}") from None
        self.namespace = self.node.get_namespace()
        self._explicit = tuple(resolve(t, self.namespace) for t in options.topics)
        self._clock = self.node.get_clock()
        self._thread = threading.Thread(target=self._write_loop, name="bag-writer", daemon=True)
        self._thread.start()
        self._timer = self.node.create_timer(options.polling_interval_s, self.discover)
        self.discover()

    # ---- discovery ----------------------------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if topic in self._explicit:
            return True
        if not self.options.include_hidden_topics and is_hidden(topic):
            return False
        if self.options.all_topics:
            return True
        return bool(self._regex is not None and self._regex.search(topic))

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher now (the polling timer calls this)."""
        if self._stopping:
            return
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscribed or topic in self.skipped or not self._wanted(topic):
                continue
            pubs = [p for p in self.node.get_publishers_info_by_topic(topic)
                    if not (p.node_name == self.node.get_name() and p.node_namespace == self.node.get_namespace())]
            if not pubs:
                continue
            if len(types) > 1:
                self._skip(topic, f"publishers disagree on the type ({', '.join(types)})")
                continue
            self._subscribe(topic, types[0], pubs)

    def _skip(self, topic: str, why: str) -> None:
        self.skipped[topic] = why
        print(f"[bag record] not recording {topic}: {why}", file=sys.stderr)

    def _subscribe(self, topic: str, msgtype: str, pubs: list[Any]) -> None:
        try:
            cls = message_class(msgtype)
        except RecordError as exc:
            self._skip(topic, str(exc))
            return
        offered = [profile_to_dict(p.qos_profile) for p in pubs]
        th = pubs[0].topic_type_hash
        type_hash = f"RIHS{th.version:02d}_{bytes(th.value).hex()}" if getattr(th, "version", -1) > 0 else ""
        override = self.options.qos_overrides.get(topic)
        qos = dict_to_profile(override) if override else subscription_profile(offered, self.options.queue_depth)
        index = len(self._stats)
        self._stats.append(TopicStats(topic, msgtype))
        self._queue.put(("add", topic, msgtype, offered, type_hash))
        self._subscribed[topic] = self.node.create_subscription(
            cls, topic, functools.partial(self._on_message, index), qos, raw=True)
        print(f"[bag record] subscribed to {topic} [{msgtype}]", file=sys.stderr)

    # ---- receiving ----------------------------------------------------------------------
    def _on_message(self, index: int, data: bytes) -> None:
        if self._stopping:
            return
        if self.options.use_sim_time:
            t = self._clock.now().nanoseconds
            if t == 0:  # no /clock yet: hold the message, it gets the first clock time (not time 0)
                self._stats[index].received += 1
                self._stats[index].latest = data
                self._before_clock.append((index, data))
                return
            if self._before_clock:
                for i, d in self._before_clock:
                    self._queue.put((i, t, d))
                self._before_clock.clear()
        else:
            t = time.time_ns()
        if self._max_duration_ns is not None:
            if self._first_log_ns is None:
                self._first_log_ns = t
            elif t - self._first_log_ns > self._max_duration_ns:
                self._request_stop(f"--max-duration {self.options.max_duration_s:g} s reached")
                return
        st = self._stats[index]
        st.received += 1
        st.latest = data
        self._queue.put((index, t, data))

    def _request_stop(self, reason: str) -> None:
        if not self._stopping:
            self._stopping = True
            self.stop_reason = reason

    @property
    def done(self) -> bool:
        """True once a limit (--max-duration/--max-size) stopped the recording or writing failed."""
        return self._stopping

    @property
    def received(self) -> int:
        return sum(s.received for s in self._stats)

    @property
    def written(self) -> int:
        return sum(s.written for s in self._stats)

    @property
    def subscribed_topics(self) -> Names:
        """Subscribed topic -> its subscription; ``in`` takes relative names too (resolved in
        the recorder's namespace)."""
        return Names(self._subscribed, self.namespace)

    def latest(self, topic: str) -> bytes:
        """The newest message received on ``topic`` (serialized; b"" before the first); relative
        names too. The experiment runner reads the plant's cycle from the newest state's stamp."""
        name = resolve(topic, self.namespace)
        for st in self._stats:
            if st.topic == name:
                return st.latest
        return b""

    def topic_counts(self) -> Names:
        """Messages received so far per subscribed topic (the experiment runner waits on these);
        lookups take relative names too."""
        return Names({s.topic: s.received for s in self._stats}, self.namespace)

    # ---- writing (writer thread) --------------------------------------------------------
    def _write_loop(self) -> None:
        bag = self._bag
        get = self._queue.get
        max_size = self.options.max_size_bytes
        flush_s = max(self.options.flush_interval_s, 0.01)
        take = self._queue.get_nowait
        try:
            while True:
                try:
                    item = get(timeout=flush_s)
                except queue.Empty:
                    bag.flush_chunk()
                    continue
                while True:  # everything queued by now, then a pause (WRITE_BATCH_S)
                    if item is _STOP:
                        return
                    if item[0] == "add":
                        _, topic, msgtype, offered, type_hash = item
                        bag.add_topic(topic, msgtype, offered_qos_profiles=offered, type_hash=type_hash or None)
                    else:
                        index, t, data = item
                        bag.write(index, t, data)
                        self._stats[index].written += 1
                        if max_size is not None and bag.storage_size() >= max_size:
                            self._request_stop(f"--max-size {max_size} bytes reached")
                    try:
                        item = take()
                    except queue.Empty:
                        break
                time.sleep(WRITE_BATCH_S)
        except BaseException as exc:  # noqa: BLE001 - reported by close(), the bag is aborted there
            self._write_error = exc
            self._request_stop(f"writing failed: {exc}")

    def close(self) -> RecordStats:
        """Stop receiving, write everything queued, close the bag (summary + metadata.yaml)."""
        self._stopping = True
        self._timer.cancel()
        for sub in self._subscribed.values():
            self.node.destroy_subscription(sub)
        for i, d in self._before_clock:  # /clock never came: nothing better than time 0
            self._queue.put((i, 0, d))
        self._before_clock.clear()
        self._queue.put(_STOP)
        self._thread.join()
        error = self._write_error
        if error is None:
            try:
                self._bag.set_custom_data("jlo.recorder", "jlo_msgs_py.bag")
                self._bag.set_custom_data("jlo.received_messages", str(self.received))
                self._bag.set_custom_data("jlo.written_messages", str(self.written))
                self._bag.close()
            except Exception as exc:  # noqa: BLE001
                error = exc
        if error is not None:
            self._bag.abort()
        self.node.destroy_node()
        stats = RecordStats(self.options.output, tuple(self._stats), dict(self.skipped),
                            tuple(t for t in self._explicit if t not in self._subscribed and t not in self.skipped),
                            self.stop_reason)
        if error is not None:
            raise RecordError(f"recording {self.options.output} failed: {error}") from error
        return stats


def _drain(ex: Any, rec: Recorder, quiet_s: float = 0.2, limit_s: float = 2.0) -> None:
    """On a stop request, take in what the middleware already holds for the recorder (delivered,
    and acknowledged to its publishers, but not taken yet) before the bag closes: until nothing
    new arrived for ``quiet_s``, at most ``limit_s`` (a recorder beside a lock-step run
    loses nothing its publishers saw acknowledged)."""
    end = time.monotonic() + limit_s
    last, since = rec.received, time.monotonic()
    while time.monotonic() < end and time.monotonic() - since < quiet_s:
        ex.spin_once(timeout_sec=0.02)
        if rec.received != last:
            last, since = rec.received, time.monotonic()


def record(options: RecordOptions, *, stop: threading.Event | None = None, args: list[str] | None = None,
           started: Any = None) -> RecordStats:
    """Record in this process until ``stop`` is set (the CLI sets it on SIGINT/SIGTERM) or a limit hits.
    ``started()`` is called once the bag and the node exist (the CLI announces the recording then,
    so that an error before is its only line)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = stop or threading.Event()
    ctx = rclpy.context.Context()
    try:
        rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - malformed --ros-args
        raise RecordError(f"bad ROS arguments: {str(exc).splitlines()[0]}") from None
    from .. import termination

    termination.hold_participant(ctx)  # a console script's participant lives until its process ends
    try:
        rec = Recorder(ctx, options)
        if started is not None:
            started()
        from rclpy.task import Future

        ex = EventsExecutor(context=ctx)
        ex.add_node(rec.node)
        gc.freeze()  # full collections would scan every object of the set-up: keep them out
        never = Future()  # never completes: the executor's C++ loop runs the callbacks for a slice
        try:
            while not stop.is_set() and not rec.done:
                # 50 ms slices in the executor's own loop, not a spin_once per message: with ~6
                # messages per cycle of a lock-step loop, a Python turn per message made the
                # recorder the slowest reader, and the loop waited for its acknowledgements
                ex.spin_until_future_complete(never, timeout_sec=SPIN_SLICE_S)
            if not rec.done:
                _drain(ex, rec)
        finally:
            stats = rec.close()
        return stats
    except BagError:
        raise
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)
