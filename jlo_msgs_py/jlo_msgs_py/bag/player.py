"""``ros2 bag play``: publish a bag's raw CDR messages again, timed, as fast as possible, or in lock-step.

Modes (``PlayOptions.mode``):

``timed`` (default)
    Message i is published at ``t0 + (log_time_i - log_time_first) / rate`` (wall clock), the
    original timing from the log times. ``--start-offset`` skips the first seconds of the bag.
``fast``
    No timing: every message is published in log-time order as fast as DDS accepts them, once
    every publisher has a subscriber. For loss-free delivery into the subscribers' queues the
    player waits for the DDS acknowledgements of reliable subscribers every ``depth / 2``
    messages of a topic (``Publisher.wait_for_all_acked``). A subscriber that processes slower
    than this and has a short queue still drops messages in its own queue; use ``lockstep``.
``lockstep``
    For feeding an offline controller or an identification node exactly like the plant's
    lock-step mode does: each message of the *trigger* topic (default /jlo/state) is published
    and the player waits until a message on the *ack* topic (default /jlo/command) arrives whose
    ``header.stamp`` equals the trigger's (types without a header: the next ack message counts).
    Other topics are published, in log-time order, between triggers. A trigger that stays
    unanswered is sent again every ``lockstep_resend_s`` (as the plant does: a controller that
    joins late or lost a message catches up) and the player gives up with :class:`PlayError`
    after ``lockstep_timeout_s``. The replay runs as fast as the partner answers.

``--clock HZ`` publishes /clock (rosgraph_msgs/Clock). A bag that recorded a /clock topic (a
plant's simulated time, the time base of its messages' stamps) has it replayed as recorded, in
log-time order with the other topics, whatever ``--topics`` selects. A bag without one gets a
clock made from the log times: in timed mode at HZ with the bag time
``log_time_first + elapsed * rate``; in fast and lock-step modes before every message whose log
time advances the clock, so a node on ``use_sim_time`` sees the bag's time exactly. One clock
source either way.
"""

from __future__ import annotations

import gc
import itertools
import sys
import threading
import time
from typing import Any, Literal

import numpy as np

from .errors import MissingTopicError, PlayError
from .play_options import MODES, PlayOptions, PlayStats, parse_remap
from .qos import dict_to_profile
from .reader import BagMessage, BagReader
from .recorder import message_class

__all__ = ["CLOCK_TOPIC", "MODES", "PlayOptions", "PlayStats", "Player", "parse_remap", "play"]

CLOCK_TOPIC = "/clock"


def _header_first(reader: BagReader, msgtype: str) -> bool:
    from rosbags.interfaces import Nodetype

    store = reader._types.store
    if msgtype not in store.fielddefs:
        return False
    fields = store.fielddefs[msgtype][1]
    return bool(fields) and fields[0][1] == (Nodetype.NAME, "std_msgs/msg/Header")


def _wait_acked(pub: Any, timeout_s: float) -> bool:
    """``pub.wait_for_all_acked`` without holding the GIL: rclpy 7.1.6 keeps the GIL for the whole
    wait, which would freeze every other thread of the process (e.g. an in-process recorder)."""
    from rclpy.duration import Duration

    zero = Duration(seconds=0)
    deadline = time.monotonic() + timeout_s
    while not pub.wait_for_all_acked(zero):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.0005)
    return True


def _stamp_key(data: bytes) -> bytes:
    # CDR: 4-byte encapsulation header, then Header.stamp (int32 sec, uint32 nanosec).
    return bytes(data[4:12])


def _stamp_int(data: bytes) -> int:
    """header.stamp in ns of a CDR message that starts with a Header (either byte order)."""
    order: Literal["little", "big"] = "little" if data[1] == 1 else "big"
    sec = int.from_bytes(data[4:8], order, signed=True)
    return sec * 1_000_000_000 + int.from_bytes(data[8:12], order)


class Player:
    """Publishes one bag. Owns its node and a private executor (for lock-step acks)."""

    def __init__(self, context: Any, options: PlayOptions) -> None:
        import rclpy
        import rclpy.executors

        self.options = options
        self.reader = BagReader(options.bag, recover=options.recover, skip_corrupt=options.skip_corrupt)
        try:
            self._setup(context, rclpy, rclpy.executors)
        except BaseException:
            if getattr(self, "node", None) is not None:
                self.node.destroy_node()
            self.reader.close()
            raise
        self._stop = threading.Event()

    def _setup(self, context: Any, rclpy: Any, executors: Any) -> None:
        o = self.options
        bag_topics = self.reader.topics
        for t in o.topics:
            if t not in bag_topics:
                self.reader._require(t)
        for old in o.remaps:
            if old not in bag_topics:
                raise PlayError(f"remap {old}:={o.remaps[old]}: {old} is not in the bag "
                                f"(it has {', '.join(bag_topics)})")
        selected = list(o.topics) if o.topics else list(bag_topics)
        # --clock: the bag's own /clock where it has one (the time base its stamps were made in),
        # else one made from the log times; one clock source either way.
        self.bag_clock = o.clock_hz is not None and CLOCK_TOPIC in bag_topics
        if self.bag_clock and CLOCK_TOPIC not in selected:
            selected.append(CLOCK_TOPIC)
        if o.mode == "lockstep" and o.lockstep_trigger not in selected:
            raise MissingTopicError(f"lock-step trigger topic {o.lockstep_trigger} is not among the played topics "
                                    f"({', '.join(selected) or 'none'})")
        self.selected = selected
        self.node = rclpy.create_node(o.node_name, context=context, start_parameter_services=False)
        self.executor = executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.publishers: dict[str, Any] = {}
        self.depths: dict[str, int] = {}
        self.skipped: dict[str, str] = {}
        for t in selected:
            info = bag_topics[t]
            try:
                cls = message_class(info.msgtype)
            except Exception as exc:  # noqa: BLE001 - RecordError: type not installed
                self.skipped[t] = str(exc)
                print(f"[bag play] not playing {t}: {exc}", file=sys.stderr)
                continue
            out = o.remaps.get(t, t)
            qos = self._qos(t, out, info.offered_qos_profiles)
            self.publishers[t] = self.node.create_publisher(cls, out, qos)
            self.depths[t] = qos.depth
        if not self.publishers:
            why = "; ".join(f"{t}: {r}" for t, r in self.skipped.items()) or "the bag has no topics"
            raise PlayError(f"nothing to play in {o.bag}: {why}")
        if o.mode == "lockstep" and o.lockstep_trigger in self.skipped:
            raise PlayError(f"cannot play lock-step trigger {o.lockstep_trigger}: {self.skipped[o.lockstep_trigger]}")
        self.clock_pub = None
        if o.clock_hz is not None and not self.bag_clock:
            from rclpy.qos import QoSProfile
            from rosgraph_msgs.msg import Clock

            self.clock_pub = self.node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=100))
        self._acks: set[bytes] = set()
        self._ack_count = 0
        self._ack_sub = None
        if o.mode == "lockstep":
            self._trigger_has_header = _header_first(self.reader, bag_topics[o.lockstep_trigger].msgtype)
            ack_type = self._ack_type()
            from rclpy.qos import QoSProfile

            self._ack_sub = self.node.create_subscription(message_class(ack_type), o.lockstep_ack, self._on_ack,
                                                          QoSProfile(depth=1000), raw=True)

    def _qos(self, topic: str, out: str, offered: list[dict[str, Any]]) -> Any:
        o = self.options
        if out in o.qos_overrides or topic in o.qos_overrides:
            return dict_to_profile(o.qos_overrides.get(out) or o.qos_overrides[topic])
        if not offered:
            return dict_to_profile({"reliability": "reliable", "durability": "volatile", "depth": 1000})
        reliable = all(str(p.get("reliability")).lower() == "reliable" for p in offered)
        latched = all(str(p.get("durability")).lower() == "transient_local" for p in offered)
        depth = max(int(p.get("depth", 10) or 10) for p in offered)
        if not latched:
            depth = max(depth, 1000)  # room for the fast mode's unacknowledged samples
        return dict_to_profile({"reliability": "reliable" if reliable else "best_effort",
                                "durability": "transient_local" if latched else "volatile", "depth": depth})

    def _ack_type(self) -> str:
        o = self.options
        if o.lockstep_ack in self.reader.topics:
            return self.reader.topics[o.lockstep_ack].msgtype
        deadline = time.monotonic() + o.wait_timeout_s
        while time.monotonic() < deadline:
            for name, types in self.node.get_topic_names_and_types():
                if name == o.lockstep_ack and types:
                    return types[0]
            self.executor.spin_once(timeout_sec=0.05)
        raise PlayError(f"lock-step ack topic {o.lockstep_ack} has no publisher after {o.wait_timeout_s:g} s "
                        f"(start the node that answers {o.lockstep_trigger} first)")

    def _on_ack(self, data: bytes) -> None:
        self._ack_count += 1
        self._acks.add(_stamp_key(data))

    # ---- running ------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask :meth:`run` to return after the message it is at (thread-safe)."""
        self._stop.set()

    def _wait_for_subscribers(self) -> None:
        o = self.options
        wait = o.wait_for_subscribers if o.wait_for_subscribers is not None else o.mode != "timed"
        if not wait:
            return
        if o.mode == "lockstep":
            pubs = {o.lockstep_trigger: self.publishers[o.lockstep_trigger]}
        else:
            pubs = self.publishers
        deadline = time.monotonic() + o.wait_timeout_s
        while not self._stop.is_set():
            missing = [o.remaps.get(t, t) for t, p in pubs.items() if p.get_subscription_count() == 0]
            if self._ack_sub is not None and self._ack_sub.get_publisher_count() == 0:
                missing.append(f"{o.lockstep_ack} (publisher of the acks)")
            # Every publisher must also have matched each subscription the graph already shows on
            # its topic (e.g. a controller's /jlo/reference next to its /jlo/state in lock-step): a
            # volatile message sent before that match is lost, and lock-step would wait forever.
            unmatched = [out for t, p in self.publishers.items()
                         if p.get_subscription_count() < self.node.count_subscribers(out := o.remaps.get(t, t))]
            if not missing and not unmatched:
                return
            if time.monotonic() > deadline:
                if missing:
                    raise PlayError(f"no subscriber after {o.wait_timeout_s:g} s for: {', '.join(missing)}")
                raise PlayError(f"subscribers of {', '.join(unmatched)} did not match within {o.wait_timeout_s:g} s")
            self.executor.spin_once(timeout_sec=0.02)

    def run(self) -> PlayStats:
        """Play the bag (``loop``: until :meth:`stop`). Blocks; returns what was published."""
        o = self.options
        stats = PlayStats({t: 0 for t in self.publishers}, skipped=dict(self.skipped))
        self._wait_for_subscribers()
        start = self.reader.start_ns + int(o.start_offset_s * 1e9)
        if self.reader.message_count and start > self.reader.end_ns:
            raise PlayError(f"--start-offset {o.start_offset_s:g} s is past the end of the bag "
                            f"({self.reader.duration_ns * 1e-9:.3f} s long)")
        timing: list[int] = []
        # A full garbage collection of a big process (a test session, a notebook) stalls every
        # thread for tens of ms: freeze what exists now so collections only see the replay's objects.
        gc.freeze()
        t_wall0 = time.perf_counter()
        try:
            while not self._stop.is_set():
                if o.delay_s and self._stop.wait(o.delay_s):
                    break
                stats.loops += 1
                if o.mode == "timed":
                    self._play_timed(start, stats, timing)
                elif o.mode == "fast":
                    self._play_untimed(start, stats)
                else:
                    self._play_lockstep(start, stats)
                if not o.loop:
                    break
        finally:
            gc.unfreeze()
        stats.wall_s = time.perf_counter() - t_wall0
        for t, p in self.publishers.items():  # let reliable subscribers receive the tail
            if stats.published.get(t):
                _wait_acked(p, 1.0)
        stats.timing_error_ns = np.asarray(timing, dtype=np.int64)
        return stats

    def _publish_clock(self, t_ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        from ..convert import time_from_ns

        assert self.clock_pub is not None
        self.clock_pub.publish(Clock(clock=time_from_ns(t_ns)))

    def _clock_loop(self, start: int, wall0_ns: int, done: threading.Event) -> None:
        assert self.options.clock_hz is not None
        period = 1.0 / self.options.clock_hz
        nxt = time.perf_counter()
        while not done.is_set() and not self._stop.is_set():
            elapsed = time.perf_counter_ns() - wall0_ns
            self._publish_clock(start + int(elapsed * self.options.rate))
            nxt += period
            done.wait(max(0.0, nxt - time.perf_counter()))

    def _end_ns(self, start: int) -> int | None:
        d = self.options.playback_duration_s
        return None if d is None else start + int(d * 1e9) + 1

    def _play_timed(self, start: int, stats: PlayStats, timing: list[int]) -> None:
        o = self.options
        pubs = self.publishers
        rate = o.rate
        record = o.record_timing
        perf = time.perf_counter_ns
        messages = self.reader.messages(list(pubs), start_ns=start, end_ns=self._end_ns(start))
        first = next(messages, None)  # read the first chunk before the clock starts
        if first is None:
            return
        wall0 = perf()
        done = threading.Event()
        clock_thread = None
        if self.clock_pub is not None:
            clock_thread = threading.Thread(target=self._clock_loop, args=(start, wall0, done), daemon=True)
            clock_thread.start()
        try:
            for m in itertools.chain((first,), messages):
                if self._stop.is_set():
                    break
                target = wall0 + int((m.log_time_ns - start) / rate)
                while True:  # sleep most of the wait, spin the last 0.25 ms (sleep overshoots)
                    d = target - perf()
                    if d <= 0:
                        break
                    # sleep(0) releases the GIL, so in-process subscribers keep running while we spin
                    time.sleep((d - 250_000) * 1e-9 if d > 400_000 else 0)
                pubs[m.topic].publish(m.data)
                if record:
                    timing.append(perf() - target)
                stats.published[m.topic] += 1
        finally:
            done.set()
            if clock_thread is not None:
                clock_thread.join()

    def _play_untimed(self, start: int, stats: PlayStats) -> None:
        """Fast mode: log-time order, waiting for the reliable subscribers' acks every depth/2."""
        o = self.options
        pubs = self.publishers
        since_ack = {t: 0 for t in pubs}
        self._last_clock: int | None = None
        for m in self.reader.messages(list(pubs), start_ns=start, end_ns=self._end_ns(start)):
            if self._stop.is_set():
                return
            self._clock_for(m.log_time_ns)
            pub = pubs[m.topic]
            pub.publish(m.data)
            since_ack[m.topic] += 1
            if since_ack[m.topic] >= max(1, self.depths[m.topic] // 2):
                if not _wait_acked(pub, o.lockstep_timeout_s):
                    raise PlayError(f"subscribers of {o.remaps.get(m.topic, m.topic)} did not acknowledge "
                                    f"within {o.lockstep_timeout_s:g} s")
                since_ack[m.topic] = 0
            stats.published[m.topic] += 1

    def _clock_for(self, t_ns: int) -> None:
        if self.clock_pub is not None and (self._last_clock is None or t_ns > self._last_clock):
            self._publish_clock(t_ns)
            self._last_clock = t_ns

    def _play_lockstep(self, start: int, stats: PlayStats) -> None:
        """One trigger per cycle; each waits for its ack.

        The messages logged between trigger k and the next trigger are a *segment*. Those of its
        stamped messages (header first) whose stamp is <= k belong to cycle k although the
        recorder logged them after the trigger (e.g. a reference node that answered late): they are
        published before trigger k, the rest of the segment after its ack, in log-time order.
        Copies of an already played trigger (the plant's re-sends in the original run) are
        skipped: the player re-sends by itself.
        """
        o = self.options
        trig = o.lockstep_trigger
        stamped = {t: _header_first(self.reader, self.reader.topics[t].msgtype) for t in self.publishers}
        self._last_clock = None
        played: set[bytes] = set()
        pending = None  # the trigger waiting for its segment to be read
        segment: list[BagMessage] = []
        for m in self.reader.messages(list(self.publishers), start_ns=start, end_ns=self._end_ns(start)):
            if self._stop.is_set():
                return
            if m.topic != trig:
                segment.append(m)
                continue
            key = _stamp_key(m.data) if self._trigger_has_header else None
            if key is not None and (key in played or (pending is not None and key == _stamp_key(pending.data))):
                stats.duplicates += 1
                continue
            if pending is None:
                for x in segment:  # before the first trigger
                    self._send(x, stats)
            else:
                self._step(pending, segment, stamped, stats)
                if self._trigger_has_header:
                    played.add(_stamp_key(pending.data))
            pending, segment = m, []
        if self._stop.is_set():
            return
        if pending is not None:
            self._step(pending, segment, stamped, stats)
        else:
            for x in segment:
                self._send(x, stats)

    def _send(self, m: BagMessage, stats: PlayStats) -> None:
        self._clock_for(m.log_time_ns)
        self.publishers[m.topic].publish(m.data)
        stats.published[m.topic] += 1

    def _step(self, trigger: BagMessage, segment: list[BagMessage], stamped: dict[str, bool],
              stats: PlayStats) -> None:
        early: list[int] = []
        if self._trigger_has_header:
            k = _stamp_int(trigger.data)
            early = [i for i, x in enumerate(segment) if stamped[x.topic] and _stamp_int(x.data) <= k]
            for i in early:
                self._send(segment[i], stats)
        self._clock_for(trigger.log_time_ns)
        self._publish_and_wait(self.publishers[trigger.topic], trigger.data, stats)
        stats.published[trigger.topic] += 1
        done = set(early)
        for i, x in enumerate(segment):
            if self._stop.is_set():
                return
            if i not in done:
                self._send(x, stats)

    def _publish_and_wait(self, pub: Any, data: bytes, stats: PlayStats) -> None:
        o = self.options
        key = _stamp_key(data)
        count0 = self._ack_count
        pub.publish(data)
        t0 = time.monotonic()
        resend_at = t0 + o.lockstep_resend_s
        spin = self.executor.spin_once
        while True:
            if self._trigger_has_header:
                if key in self._acks:
                    self._acks.clear()
                    break
            elif self._ack_count > count0:
                break
            now = time.monotonic()
            if now - t0 > o.lockstep_timeout_s:
                sec = int.from_bytes(key[:4], "little", signed=True)
                nsec = int.from_bytes(key[4:], "little")
                raise PlayError(f"lock-step: no message on {o.lockstep_ack} answered {o.lockstep_trigger} "
                                f"stamped {sec}.{nsec:09d} within {o.lockstep_timeout_s:g} s")
            if now >= resend_at and self._trigger_has_header:
                pub.publish(data)
                stats.resends += 1
                resend_at = now + o.lockstep_resend_s
            spin(timeout_sec=0.005)
        stats.acks += 1

    def close(self) -> None:
        self._stop.set()
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.reader.close()


def play(options: PlayOptions, *, stop: threading.Event | None = None, args: list[str] | None = None) -> PlayStats:
    """Play in this process (own Context) until the bag ends or ``stop`` is set."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .. import termination

    ctx = rclpy.context.Context()
    rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    termination.hold_participant(ctx)  # a console script's participant lives until its process ends
    try:
        player = Player(ctx, options)
        try:
            if stop is not None:
                def watch(stop: threading.Event = stop) -> None:
                    stop.wait()
                    player.stop()

                threading.Thread(target=watch, daemon=True).start()
            return player.run()
        finally:
            player.close()
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)
