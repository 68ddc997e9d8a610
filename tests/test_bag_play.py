"""ros2 bag play: record -> play -> record gives the same messages and the same relative timing;
fast and lock-step modes deliver every message; topic selection, remapping, start offset, /clock,
loop; clear errors."""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import rclpy
from jlo_msgs_py.bag import BagReader, MissingTopicError, PlayError
from jlo_msgs_py.bag.player import Player, PlayOptions, parse_remap
from jlo_msgs_py.bag.recorder import Recorder, RecordOptions
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from rosutil import destroy_nodes_of, make_executor, spin_until, start_process
from sensor_msgs.msg import JointState
from test_bag_fixtures import record_contract_bag

from jlo_msgs_py import convert, topics

NAMES = (topics.STATE, topics.COMMAND, topics.REFERENCE, topics.GAIT_PHASE, topics.PLANT_INTERNALS,
         topics.DRIVE_STATUS)
MS = 1_000_000
# log-time steps of the timing bag: long and short gaps, so a player that ignores timing or rate fails
GAPS_MS = [1, 100, 400, 40, 300, 200, 10, 500, 60, 250]


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        root = tmp_path_factory.mktemp("play")
        record_contract_bag(ctx, root / "cycles", 200, names=NAMES)
        record_contract_bag(ctx, root / "gaps", len(GAPS_MS), names=NAMES, gaps_ns=[g * MS for g in GAPS_MS])
        record_contract_bag(ctx, root / "clocked", 40, names=(topics.STATE, topics.CLOCK),
                            gaps_ns=[3 * MS] * 40)
    finally:
        destroy_nodes_of(ctx)
        rclpy.shutdown(context=ctx)
    return {"cycles": root / "cycles", "gaps": root / "gaps", "clocked": root / "clocked"}


def _raw_by_topic(path: Path) -> dict[str, list[bytes]]:
    with BagReader(path) as bag:
        out: dict[str, list[bytes]] = {t: [] for t in bag.topics}
        for m in bag.messages():
            out[m.topic].append(m.data)
    return out


def _replay_and_record(ctx, src: Path, dst: Path, **play_kw) -> tuple[object, object]:
    """Play ``src`` (in a thread) into a recorder writing ``dst``; returns (play stats, record stats)."""
    player = Player(ctx, PlayOptions(src, wait_for_subscribers=True, **play_kw))
    names = tuple(player.options.remaps.get(t, t) for t in player.publishers)
    rec = Recorder(ctx, RecordOptions(dst, topics=names, polling_interval_s=0.02))
    ex = make_executor(ctx, rec.node)
    assert spin_until(ex, lambda: len(rec.subscribed_topics) == len(names), 30.0)
    result: dict[str, object] = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", player.run()))
    thread.start()
    expected = sum(t.message_count for n, t in player.reader.topics.items() if n in player.publishers)
    try:
        assert spin_until(ex, lambda: rec.received >= expected and not thread.is_alive(), 60.0), rec.received
    finally:
        player.stop()
        thread.join()
        rstats = rec.close()
        player.close()
        ex.shutdown()
    return result["stats"], rstats


def test_record_play_record_keeps_messages_and_timing(ros_context, bags, tmp_path: Path) -> None:
    rate = 2.0
    pstats, rstats = _replay_and_record(ros_context, bags["gaps"], tmp_path / "again", rate=rate)
    assert rstats.lost == 0
    assert _raw_by_topic(tmp_path / "again") == _raw_by_topic(bags["gaps"])
    with BagReader(bags["gaps"]) as b1, BagReader(tmp_path / "again") as b2:
        t1, t2 = b1.log_times(topics.STATE), b2.log_times(topics.STATE)
    np.testing.assert_array_equal(np.diff(t1), np.array(GAPS_MS[1:]) * MS)  # sim-time bag: exact gaps
    expected = np.diff(t1) / rate
    replayed = np.diff(t2).astype(float)
    # A correctness check of the log-time spacing, not a performance bound: the tolerance absorbs
    # 100 ms stalls of a loaded machine, and still fails a player that ignores the timing (the
    # 250 ms gap would be ~0) or the rate (it would be 500 ms).
    tol = 100 * MS + 0.5 * expected
    assert np.all(np.abs(replayed - expected) <= tol), (replayed / MS, expected / MS)
    assert pstats.total == sum(len(v) for v in _raw_by_topic(bags["gaps"]).values())


def test_fast_mode_delivers_every_message_in_order(ros_context, bags, tmp_path: Path) -> None:
    pstats, rstats = _replay_and_record(ros_context, bags["cycles"], tmp_path / "fast", mode="fast")
    assert rstats.lost == 0 and pstats.loops == 1
    assert _raw_by_topic(tmp_path / "fast") == _raw_by_topic(bags["cycles"])


class Responder:
    """A stand-in for an offline controller: answers each /jlo/state with a /jlo/command of the same
    stamp; it ignores the first state it sees (as a controller that joins late), so the player has
    to re-send."""

    def __init__(self, ctx, ignore_first: bool = True, answer: bool = True) -> None:
        self.node = rclpy.create_node("responder", context=ctx)
        self.pub = self.node.create_publisher(JointState, topics.COMMAND, 10)
        self.states: list[tuple[int, float]] = []
        self.references = 0
        self.ignore_first = ignore_first
        self.answer = answer
        self.node.create_subscription(JointState, topics.STATE, self._on_state, 100)
        self.node.create_subscription(JointState, topics.REFERENCE, self._on_ref, 100)

    def _on_ref(self, _msg: JointState) -> None:
        self.references += 1

    def _on_state(self, msg: JointState) -> None:
        s = convert.state_from_msg(msg)
        self.states.append((s.stamp_ns, s.theta_m_rad))
        if self.ignore_first:
            self.ignore_first = False
            return
        if self.answer:
            self.pub.publish(convert.command_to_msg(s.stamp_ns, -2.0 * s.theta_m_rad))


def _run_player_with(ctx, node, options: PlayOptions, done) -> tuple[object, BaseException | None]:
    player = Player(ctx, options)
    ex = make_executor(ctx, node)
    result: dict[str, object] = {}

    def target() -> None:
        try:
            result["stats"] = player.run()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            result["error"] = exc

    thread = threading.Thread(target=target)
    thread.start()
    try:
        assert spin_until(ex, lambda: not thread.is_alive() and done(), 60.0)
    finally:
        player.stop()
        thread.join()
        player.close()
        ex.shutdown()
    return result.get("stats"), result.get("error")


def test_lockstep_feeds_a_controller_cycle_by_cycle(ros_context, bags) -> None:
    resp = Responder(ros_context)
    opts = PlayOptions(bags["cycles"], mode="lockstep", topics=(topics.STATE, topics.REFERENCE),
                       lockstep_resend_s=0.05)
    stats, error = _run_player_with(ros_context, resp.node, opts, lambda: resp.references >= 200)
    assert error is None, error
    assert stats.acks == 200 and stats.published[topics.resolve(topics.STATE)] == 200 and stats.resends >= 1
    with BagReader(bags["cycles"]) as bag:
        state = bag.topic_arrays(topics.STATE)
    seen = list(dict.fromkeys(resp.states))  # re-sent duplicates collapse, order kept
    assert [s for s, _ in seen] == list(state.stamp_ns)
    assert [v for _, v in seen] == list(state["theta_m_rad"])
    assert resp.references == 200


def test_lockstep_gives_up_on_a_silent_partner(ros_context, bags) -> None:
    resp = Responder(ros_context, ignore_first=False, answer=False)
    opts = PlayOptions(bags["cycles"], mode="lockstep", topics=(topics.STATE,), lockstep_timeout_s=0.3,
                       lockstep_resend_s=0.1)
    stats, error = _run_player_with(ros_context, resp.node, opts, lambda: True)
    assert isinstance(error, PlayError), error
    assert "no message on /jlo/command answered /jlo/state stamped 0.000000000 within 0.3 s" in str(error)
    assert len(resp.states) >= 2  # the trigger was re-sent before giving up


def test_topics_remap_start_offset_and_clock(ros_context, bags) -> None:
    node = rclpy.create_node("listener", context=ros_context)
    got: list[int] = []
    clocks: list[int] = []
    node.create_subscription(JointState, "/replay/state", lambda m: got.append(convert.ns_from_time(m.header.stamp)),
                             QoSProfile(depth=1000))
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(convert.ns_from_time(m.clock)),
                             QoSProfile(depth=1000))
    opts = PlayOptions(bags["cycles"], topics=(topics.STATE,), remaps=dict([parse_remap("jlo/state:=/replay/state")]),
                       start_offset_s=0.1, clock_hz=100.0, wait_for_subscribers=True)
    stats, error = _run_player_with(ros_context, node, opts, lambda: len(got) >= 100)
    assert error is None, error
    # cycle k is logged at (k + 1) ms; the offset skips log times before first + 100 ms
    assert got == [k * MS for k in range(100, 200)]
    assert stats.published == {topics.resolve(topics.STATE): 100}
    # /clock is the playback time: from the offset on, advancing with the wall clock (x rate 1) for
    # as long as the play ran (stats.wall_s). It passes the last message's 200 ms only by how far
    # the play fell behind its schedule, which a loaded machine decides (a fixed bound such as 201 ms fails there).
    end = 101 * MS + stats.wall_s * 1e9
    assert clocks and all(101 * MS <= c <= end for c in clocks) and clocks == sorted(clocks), (clocks, end)


def test_clock_replays_the_bags_own_clock_when_it_has_one(ros_context, bags) -> None:
    # The bag's /clock ticks every 3 ms ((k + 1) * 3 ms): a clock made from the log times at
    # 1000 Hz would tick every ~1 ms instead, at values no recorded /clock message has.
    node = rclpy.create_node("clock_listener", context=ros_context)
    clocks: list[int] = []
    states: list[object] = []
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(convert.ns_from_time(m.clock)),
                             QoSProfile(depth=1000))
    node.create_subscription(JointState, topics.STATE, states.append, QoSProfile(depth=1000))
    opts = PlayOptions(bags["clocked"], topics=(topics.STATE,), clock_hz=1000.0, wait_for_subscribers=True)
    stats, error = _run_player_with(ros_context, node, opts, lambda: len(clocks) >= 40 and len(states) >= 40)
    assert error is None, error
    assert clocks == [(k + 1) * 3 * MS for k in range(40)]
    assert stats.published == {topics.resolve(topics.STATE): 40, topics.CLOCK: 40}


def test_loop_plays_again(ros_context, bags) -> None:
    node = rclpy.create_node("loop_listener", context=ros_context)
    got: list[int] = []
    # Timed replay does not wait for slow subscribers: the queue is deep enough for several loops.
    node.create_subscription(JointState, topics.STATE, lambda m: got.append(convert.ns_from_time(m.header.stamp)),
                             QoSProfile(depth=10_000))
    player = Player(ros_context, PlayOptions(bags["cycles"], topics=(topics.STATE,), loop=True, rate=5.0,
                                             wait_for_subscribers=True))
    ex = make_executor(ros_context, node)
    result: dict[str, object] = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", player.run()))
    thread.start()
    try:
        assert spin_until(ex, lambda: len(got) >= 450, 60.0)
    finally:
        player.stop()
        thread.join()
        player.close()
    assert result["stats"].loops >= 3
    assert got[:400] == [k * MS for k in range(200)] * 2


def test_player_errors(ros_context, bags) -> None:
    with pytest.raises(PlayError, match="--rate must be > 0"):
        PlayOptions(bags["cycles"], rate=0.0)
    with pytest.raises(PlayError, match="expected OLD:=NEW"):
        parse_remap("/jlo/state=/x")
    with pytest.raises(MissingTopicError, match=r"topic /nope is not in bag.*/jlo/state"):
        Player(ros_context, PlayOptions(bags["cycles"], topics=("/nope",)))
    with pytest.raises(PlayError, match="remap /nope:=/x: /nope is not in the bag"):
        Player(ros_context, PlayOptions(bags["cycles"], remaps={"/nope": "/x"}))
    with pytest.raises(MissingTopicError, match="lock-step trigger topic /jlo/state is not among"):
        Player(ros_context, PlayOptions(bags["cycles"], mode="lockstep", topics=(topics.COMMAND,)))
    with pytest.raises(PlayError, match="--delay must be >= 0"):
        PlayOptions(bags["cycles"], delay_s=-1.0)
    player = Player(ros_context, PlayOptions(bags["cycles"], start_offset_s=5.0))
    try:
        with pytest.raises(PlayError, match="past the end of the bag"):
            player.run()
    finally:
        player.close()


@pytest.mark.e2e
def test_cli_play_fast_with_remap(ros_context, bags) -> None:
    node = rclpy.create_node("cli_listener", context=ros_context)
    got: list[int] = []
    node.create_subscription(JointState, "/cli/state", lambda m: got.append(convert.ns_from_time(m.header.stamp)),
                             QoSProfile(depth=1000))
    ex = make_executor(ros_context, node)
    proc = start_process([sys.executable, "-m", "jlo_msgs_py.bag", "play", str(bags["cycles"]), "--fast",
                          "--topics", topics.STATE, "--remap", f"{topics.STATE}:=/cli/state"])
    try:
        assert spin_until(ex, lambda: len(got) >= 200 or proc.poll() is not None, 60.0)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    out = proc.stdout.read()
    assert "played 200 messages" in out, out
    assert "deprecated" not in out, out  # rcl must not parse OLD:=NEW of --remap as its own remap rule
    assert spin_until(ex, lambda: len(got) >= 200, 10.0)
    assert got == [k * MS for k in range(200)]


def test_unknown_types_are_skipped_with_a_reason(ros_context, tmp_path: Path) -> None:
    """A topic whose type is not installed is not played (and the report says why); a bag with
    nothing playable is refused."""
    from jlo_msgs_py.bag.writer import BagWriter
    from rclpy.serialization import serialize_message

    path = tmp_path / "mixed"
    with BagWriter(path) as w:
        mystery = w.add_topic("/mystery", "jlo_test/msg/Mystery", type_hash="RIHS01_" + "ab" * 32)
        state = w.add_topic(topics.STATE, "sensor_msgs/msg/JointState")
        for k in range(5):
            w.write(mystery, k * MS, b"\x00\x01\x00\x00" + bytes([k]) * 8)
            w.write(state, k * MS, serialize_message(convert.state_to_msg(k * MS, np.arange(6.0))))
    node = rclpy.create_node("mixed_listener", context=ros_context)
    got: list[int] = []
    node.create_subscription(JointState, topics.STATE, lambda m: got.append(convert.ns_from_time(m.header.stamp)),
                             QoSProfile(depth=100))
    stats, error = _run_player_with(ros_context, node, PlayOptions(path, mode="fast"), lambda: len(got) >= 5)
    assert error is None, error
    assert stats.published == {topics.resolve(topics.STATE): 5}
    assert "jlo_test/msg/Mystery is not installed" in stats.skipped["/mystery"]
    assert "not played: /mystery: message type jlo_test/msg/Mystery is not installed" in stats.report()
    assert got == [k * MS for k in range(5)]
    with pytest.raises(PlayError, match="nothing to play in .*/mystery: message type jlo_test/msg/Mystery"):
        Player(ros_context, PlayOptions(path, topics=("/mystery",)))


class StrictController:
    """Answers /jlo/state k only once it holds /jlo/reference k (as jlo_controller's nodes do)."""

    def __init__(self, ctx) -> None:
        self.node = rclpy.create_node("strict_controller", context=ctx)
        self.pub = self.node.create_publisher(JointState, topics.COMMAND, 10)
        self.refs: set[int] = set()
        self.answered: list[int] = []
        self.node.create_subscription(JointState, topics.STATE, self._on_state, 100)
        self.node.create_subscription(
            JointState, topics.REFERENCE, lambda m: self.refs.add(convert.ns_from_time(m.header.stamp)), 100)

    def _on_state(self, msg: JointState) -> None:
        k = convert.ns_from_time(msg.header.stamp)
        if k in self.refs:
            self.answered.append(k)
            self.pub.publish(convert.command_to_msg(k, 0.0))


def test_lockstep_sends_late_logged_messages_of_the_cycle_first(ros_context, tmp_path: Path) -> None:
    """As in a real recording: the plant re-sent state 0 three times before the reference node
    answered, so reference 0 is logged after state 0. Lock-step must send reference k before
    state k (and skip the recorded re-sends) or a controller that needs both never answers."""
    from jlo_msgs_py.bag.writer import BagWriter
    from rclpy.serialization import serialize_message

    path = tmp_path / "late_refs"
    t = 0
    with BagWriter(path) as w:
        st, ref = w.add_topic(topics.STATE, "sensor_msgs/msg/JointState"), \
            w.add_topic(topics.REFERENCE, "sensor_msgs/msg/JointState")
        for _ in range(3):
            t += MS
            w.write(st, t, serialize_message(convert.state_to_msg(0, np.arange(6.0))))
        for k in range(20):
            t += MS
            w.write(ref, t, serialize_message(convert.reference_to_msg(k * MS, 1.0, 0.0)))
            if k:  # reference k is logged before state k from cycle 1 on, as in the sample bag
                t += MS
                w.write(st, t, serialize_message(convert.state_to_msg(k * MS, np.arange(6.0))))
    ctrl = StrictController(ros_context)
    opts = PlayOptions(path, mode="lockstep", lockstep_timeout_s=3.0, lockstep_resend_s=0.1)
    stats, error = _run_player_with(ros_context, ctrl.node, opts, lambda: len(ctrl.answered) >= 20)
    assert error is None, error
    assert stats.acks == 20 and stats.duplicates == 2
    assert stats.published == {topics.resolve(topics.STATE): 20, topics.resolve(topics.REFERENCE): 20}
    assert list(dict.fromkeys(ctrl.answered)) == [k * MS for k in range(20)]
