"""ros2 bag record: bags written by the recorder are read back identically by our reader, by
rosbags' AnyReader and by the mcap reader with mcap-ros2-support's decoder; nothing is lost;
SIGINT/SIGTERM close the bag, SIGKILL leaves a bag that info/reader/reindex handle."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from jlo_msgs_py.bag import BagReader, TruncatedBagError
from jlo_msgs_py.bag.cli import main as bag_main
from jlo_msgs_py.bag.mcapfile import McapFile
from jlo_msgs_py.bag.recorder import Recorder, RecordOptions
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosutil import destroy_nodes_of, make_executor, spin_until, start_process, stop_process
from sensor_msgs.msg import JointState
from test_bag_fixtures import CONTRACT_TYPES, cycle_values, record_contract_bag

from jlo_msgs_py import convert, topics

CYCLES = 300


@pytest.fixture(scope="module")
def contract_bag(tmp_path_factory: pytest.TempPathFactory):
    """300 cycles of every contract topic, recorded on sim time; (path, published, stats)."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        path = tmp_path_factory.mktemp("rec") / "contract"
        published, stats = record_contract_bag(ctx, path, CYCLES)
    finally:
        destroy_nodes_of(ctx)
        rclpy.shutdown(context=ctx)
    return path, published, stats


def test_recorder_counts_every_message(contract_bag) -> None:
    path, published, stats = contract_bag
    total = sum(len(v) for v in published.values())
    assert stats.received == stats.written == total
    assert stats.lost == 0
    for t in stats.topics:
        assert t.received == t.written == len(published[t.topic]), t
    with BagReader(path) as bag:
        assert bag.health.closed_cleanly
        assert bag.message_count == total
        assert bag.custom_data["jlo.received_messages"] == str(total)
        assert bag.custom_data["jlo.written_messages"] == str(total)


def test_bag_layout_is_rosbag2_v9_mcap(contract_bag) -> None:
    path, published, _ = contract_bag
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == [f"{path.name}.mcap"]
    by_topic = {e["topic_metadata"]["name"]: e for e in meta["topics_with_message_count"]}
    assert set(by_topic) == set(published)
    for name, entry in by_topic.items():
        tm = entry["topic_metadata"]
        assert entry["message_count"] == len(published[name])
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_")
        q = tm["offered_qos_profiles"][0]
        spec = topics.spec(name).qos
        # DDS discovery does not carry the history: the graph (and so rosbag2) reports unknown/0
        assert (q["reliability"], q["durability"], q["history"], q["depth"]) == \
            (spec.reliability, spec.durability, "unknown", 0)
    f = McapFile(path / f"{path.name}.mcap")
    try:
        assert f.profile == "ros2" and f.closed_cleanly
        assert {s.encoding for s in f.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in f.channels.values()} == {"cdr"}
        for c in f.channels.values():
            assert yaml.safe_load(c.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        js = next(s for s in f.schemas.values() if s.name == "sensor_msgs/msg/JointState").data.decode()
        # full dependency definitions, as rosbag2 writes them
        assert "MSG: std_msgs/Header" in js and "MSG: builtin_interfaces/Time" in js
        diag = next(s for s in f.schemas.values() if s.name == "diagnostic_msgs/msg/DiagnosticArray").data.decode()
        assert "MSG: diagnostic_msgs/KeyValue" in diag
    finally:
        f.close()


def _published_value(name: str, msg) -> tuple:
    """A comparable tuple of the fields that matter, from any decoder's message object."""
    if any(topics.in_namespace(name, t) for t in (topics.STATE, topics.COMMAND, topics.REFERENCE)):
        return (convert.ns_from_time(msg.header.stamp), tuple(msg.name), tuple(msg.position), tuple(msg.velocity),
                tuple(msg.effort))
    if topics.in_namespace(name, topics.CLOCK):
        return (convert.ns_from_time(msg.clock),)
    if topics.in_namespace(name, topics.GAIT_PHASE):
        return (convert.ns_from_time(msg.header.stamp), msg.vector.x, msg.vector.y, msg.vector.z)
    if topics.in_namespace(name, topics.PLANT_INTERNALS):
        return (msg.layout.dim[0].label, tuple(msg.data))
    if topics.in_namespace(name, topics.HEEL_STRIKE):
        return (convert.ns_from_time(msg.stamp), msg.frame_id)
    if topics.in_namespace(name, topics.DRIVE_STATUS):
        return (int.from_bytes(msg.level, "little") if isinstance(msg.level, bytes) else int(msg.level), msg.name,
                msg.message, tuple((kv.key, kv.value) for kv in msg.values))
    if topics.in_namespace(name, topics.DIAGNOSTICS):
        return (convert.ns_from_time(msg.header.stamp),
                tuple(_published_value(topics.DRIVE_STATUS, s) for s in msg.status))
    if topics.in_namespace(name, topics.ACTIVE_CONTROLLER):
        return (msg.data,)
    raise AssertionError(name)


def test_three_readers_give_identical_values(contract_bag) -> None:
    path, published, _ = contract_bag
    expected = {n: [_published_value(n, m) for m in msgs] for n, msgs in published.items()}

    ours: dict[str, list] = {n: [] for n in published}
    raw_ours: dict[str, list[bytes]] = {n: [] for n in published}
    with BagReader(path) as bag:
        for name in published:
            for _t, msg in bag.decoded(name):
                ours[name].append(_published_value(name, msg))
        for m in bag.messages():
            raw_ours[m.topic].append(m.data)

    any_vals: dict[str, list] = {n: [] for n in published}
    raw_any: dict[str, list[bytes]] = {n: [] for n in published}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            any_vals[conn.topic].append(_published_value(conn.topic, reader.deserialize(raw, conn.msgtype)))
            raw_any[conn.topic].append(bytes(raw))

    mcap_vals: dict[str, list] = {n: [] for n in published}
    with open(path / f"{path.name}.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=True):
            mcap_vals[channel.topic].append(_published_value(channel.topic, decoded))

    for name in published:
        if topics.in_namespace(name, topics.CLOCK):  # clock values are those published; publish order per topic
            assert ours[name] == expected[name] == any_vals[name] == mcap_vals[name]
            continue
        assert ours[name] == expected[name], name
        assert any_vals[name] == expected[name], name
        assert mcap_vals[name] == expected[name], name
        assert raw_ours[name] == raw_any[name], name


def test_topic_arrays_match_the_published_numbers(contract_bag) -> None:
    path, published, _ = contract_bag
    with BagReader(path) as bag:
        state = bag.topic_arrays(topics.STATE)
        k = np.arange(CYCLES)
        np.testing.assert_array_equal(state.stamp_ns, k * 1_000_000)
        np.testing.assert_array_equal(state.log_time_ns, (k + 1) * 1_000_000)  # sim time: cycle k at (k+1) ms
        np.testing.assert_array_equal(state["measurement"], np.array([cycle_values(i) for i in k]))
        np.testing.assert_array_equal(state["position.motor"], state["theta_m_rad"])
        np.testing.assert_array_equal(state["effort.ankle"], state["tau_s_nm"])
        cmd = bag.topic_arrays(topics.COMMAND)
        np.testing.assert_array_equal(cmd["motor_velocity_command_rad_s"],
                                      [published[topics.COMMAND][i].velocity[0] for i in k])
        ref = bag.topic_arrays(topics.REFERENCE)
        assert ref["reference"].shape == (CYCLES, 2)
        internals = bag.topic_arrays(topics.PLANT_INTERNALS)
        for j, field in enumerate(topics.INTERNALS_FIELDS):
            np.testing.assert_array_equal(internals[field], [m.data[j] for m in published[topics.PLANT_INTERNALS]])
        gait = bag.topic_arrays(topics.GAIT_PHASE)
        np.testing.assert_array_equal(gait["phase"], (k % 1000) / 1000.0)
        np.testing.assert_array_equal(gait["x"], gait["vector.x"])
        drive = bag.topic_arrays(topics.DRIVE_STATUS)
        assert list(drive["values.cycle"]) == [str(i) for i in range(0, CYCLES, 50)]
        assert list(drive["level"]) == [1 if i % 100 == 0 else 0 for i in range(0, CYCLES, 50)]
        diag = bag.topic_arrays(topics.DIAGNOSTICS)
        assert len(diag) == 2 * len(published[topics.DIAGNOSTICS])
        assert list(diag["name"][:2]) == ["jlo/drive", "jlo/plant"]
        np.testing.assert_array_equal(diag["message_index"][:4], [0, 0, 1, 1])
        heel = bag.topic_arrays(topics.HEEL_STRIKE)
        assert list(heel["frame_id"]) == [str(i) for i in range(CYCLES // 50)]
        clock = bag.topic_arrays(topics.CLOCK)
        np.testing.assert_array_equal(clock["clock_ns"], (k + 1) * 1_000_000)
        np.testing.assert_array_equal(bag.log_times(topics.STATE), state.log_time_ns)
        with pytest.raises(KeyError, match="has no field 'nope'.*position.motor"):
            state["nope"]


def test_fixed_layout_and_per_message_decoding_agree(contract_bag) -> None:
    path, published, _ = contract_bag
    with BagReader(path) as bag:
        for name in published:
            fast, slow = bag.topic_arrays(name), bag.topic_arrays(name, fast=False)
            assert fast.names == slow.names or set(fast.names) == set(slow.names), name
            np.testing.assert_array_equal(fast.log_time_ns, slow.log_time_ns)
            assert (fast.stamp_ns is None) == (slow.stamp_ns is None)
            for col in fast.names:
                a, b = fast[col], slow[col]
                assert a.dtype == b.dtype and a.shape == b.shape, (name, col, a.dtype, b.dtype, a.shape, b.shape)
                if a.dtype == object:
                    assert [list(x) if isinstance(x, list) else x for x in a] == \
                        [list(x) if isinstance(x, list) else x for x in b], (name, col)
                else:
                    np.testing.assert_array_equal(a, b, err_msg=f"{name} {col}")


def test_type_outside_the_rosbags_store_gets_its_definition(ros_context, tmp_path: Path) -> None:
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Goals

    node = rclpy.create_node("goals_pub", context=ros_context)
    pub = node.create_publisher(Goals, "/goals", 10)
    rec = Recorder(ros_context, RecordOptions(tmp_path / "goals", topics=("/goals",), polling_interval_s=0.02))
    ex = make_executor(ros_context, node, rec.node)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    msg = Goals(goals=[PoseStamped(), PoseStamped()])
    msg.goals[1].pose.position.x = 2.5
    msg.header.frame_id = "map"
    pub.publish(msg)
    assert spin_until(ex, lambda: rec.received == 1)
    stats = rec.close()
    node.destroy_node()
    assert stats.written == 1
    with BagReader(tmp_path / "goals") as bag:
        enc, text = bag.msgdef("/goals")
        assert enc == "ros2msg" and "MSG: geometry_msgs/PoseStamped" in text and "MSG: geometry_msgs/Point" in text
        (_t, decoded), = list(bag.decoded("/goals"))
        assert decoded.goals[1].pose.position.x == 2.5 and decoded.header.frame_id == "map"
    with open(tmp_path / "goals" / "goals.mcap", "rb") as f:
        (_s, _c, _m, dec), = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
        assert dec.goals[1].pose.position.x == 2.5


# A keep-last publisher may overwrite a sample the recorder has not acknowledged yet when the machine
# is loaded (DDS keep-last semantics: the writer, not the recorder, drops it). Tests that count on
# every published message reaching the recorder publish keep-all, so a loss can only be the recorder's.
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def test_burst_without_loss(ros_context, tmp_path: Path) -> None:
    """Short version of bench/bench_bag.py: 3 x 3000 messages published back to back."""
    names = (topics.STATE, topics.COMMAND, topics.REFERENCE)
    node = rclpy.create_node("burst", context=ros_context)
    pubs = [node.create_publisher(JointState, n, LOSSLESS_QOS) for n in names]
    rec = Recorder(ros_context, RecordOptions(tmp_path / "burst", topics=names, polling_interval_s=0.02))
    ex = make_executor(ros_context, node, rec.node, events=True)
    assert spin_until(ex, lambda: all(p.get_subscription_count() > 0 for p in pubs))
    n = 3000
    for k in range(n):
        m = convert.state_to_msg(k, cycle_values(k % 7))
        for p in pubs:
            p.publish(m)
        if k % 100 == 0:
            ex.spin_once(timeout_sec=0)
    assert spin_until(ex, lambda: rec.received == 3 * n, 60.0), rec.received
    stats = rec.close()
    node.destroy_node()
    assert stats.received == stats.written == 3 * n
    with BagReader(tmp_path / "burst") as bag:
        for name in names:
            np.testing.assert_array_equal(bag.topic_arrays(name).stamp_ns, np.arange(n))


def test_sim_time_messages_before_the_first_clock_get_its_time(ros_context, tmp_path: Path) -> None:
    """With --use-sim-time, what arrives before the node's clock saw a /clock is held and logged at
    the first clock time (rosbag2 logs it at 0, decades before the rest of the bag)."""
    from rosgraph_msgs.msg import Clock

    node = rclpy.create_node("early_pub", context=ros_context)
    state_pub = node.create_publisher(JointState, topics.STATE, 10)
    clock_pub = node.create_publisher(Clock, topics.CLOCK, 10)
    rec = Recorder(ros_context, RecordOptions(tmp_path / "early", topics=(topics.STATE,), use_sim_time=True,
                                              polling_interval_s=0.02))
    ex = make_executor(ros_context, node, rec.node)
    assert spin_until(ex, lambda: state_pub.get_subscription_count() > 0 and clock_pub.get_subscription_count() > 0)
    for k in range(3):
        state_pub.publish(convert.state_to_msg(k * 1_000_000, cycle_values(k)))
    assert spin_until(ex, lambda: rec.received == 3)
    assert rec.node.get_clock().now().nanoseconds == 0
    t1 = 7_000_000_000
    clock_pub.publish(convert.clock_msg(t1))
    assert spin_until(ex, lambda: rec.node.get_clock().now().nanoseconds == t1)
    state_pub.publish(convert.state_to_msg(3_000_000, cycle_values(3)))
    assert spin_until(ex, lambda: rec.received == 4)
    stats = rec.close()
    node.destroy_node()
    assert stats.received == stats.written == 4
    with BagReader(tmp_path / "early") as bag:
        state = bag.topic_arrays(topics.STATE)
        np.testing.assert_array_equal(state.stamp_ns, np.arange(4) * 1_000_000)
        np.testing.assert_array_equal(state.log_time_ns, [t1] * 4)


# ---- end to end: the CLI in a subprocess ------------------------------------------------------
def _start_recorder(bag: Path, *extra: str):
    return start_process([sys.executable, "-m", "jlo_msgs_py.bag", "record", topics.STATE, "-o", str(bag),
                          "--flush-interval", "0.05", "--polling-interval", "20", *extra])


def _publish_until_chunks(ctx, bag: Path, proc, min_chunks: int = 2) -> int:
    """Publish states until the bag file holds ``min_chunks`` complete chunks; returns how many
    were published."""
    node = rclpy.create_node("e2e_pub", context=ctx)
    pub = node.create_publisher(JointState, topics.STATE, LOSSLESS_QOS)
    ex = make_executor(ctx, node)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0 or proc.poll() is not None, 60.0)
    assert proc.poll() is None, proc.stdout.read()
    k = 0

    def chunks() -> int:
        f = bag / f"{bag.name}.mcap"
        if not f.exists() or f.stat().st_size < 8:
            return 0
        m = McapFile(f)
        try:
            return len(m.chunks)
        finally:
            m.close()

    while chunks() < min_chunks:
        for _ in range(50):
            pub.publish(convert.state_to_msg(k * 1_000_000, cycle_values(k % 7)))
            k += 1
        ex.spin_once(timeout_sec=0.01)
        assert k < 200_000 and proc.poll() is None
    node.destroy_node()
    return k


def _contiguous(stamps: np.ndarray) -> None:
    """Nothing lost once the recorder got its first message. (What the publisher sent before the
    recorder's DDS reader had matched it never reached the recorder.)"""
    np.testing.assert_array_equal(stamps, stamps[0] + np.arange(len(stamps)) * 1_000_000)


@pytest.mark.e2e
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_signal_closes_the_bag(ros_context, tmp_path: Path, sig: int) -> None:
    bag = tmp_path / "run"
    proc = _start_recorder(bag)
    sent = _publish_until_chunks(ros_context, bag, proc)
    proc.send_signal(sig)
    assert proc.wait(timeout=30) == 0
    out = proc.stdout.read()
    assert "lost 0" in out, out
    with BagReader(bag) as b:
        assert b.health.closed_cleanly
        stamps = b.topic_arrays(topics.STATE).stamp_ns
        assert 0 < len(stamps) <= sent
        _contiguous(stamps)
        assert f"received {len(stamps)}, written {len(stamps)}" in out


@pytest.mark.e2e
def test_cli_sigkill_leaves_a_recoverable_bag(ros_context, tmp_path: Path, capsys) -> None:
    bag = tmp_path / "killed"
    proc = _start_recorder(bag)
    _publish_until_chunks(ros_context, bag, proc, min_chunks=3)
    proc.kill()
    proc.wait(timeout=30)
    stop_process(proc)
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(TruncatedBagError, match="metadata.yaml missing: bag was not closed cleanly") as err:
        BagReader(bag)
    n = err.value.recoverable_messages
    assert n > 0 and err.value.complete_chunks >= 3
    with BagReader(bag, recover=True) as b:
        stamps = b.topic_arrays(topics.STATE).stamp_ns
        assert len(stamps) == n
        _contiguous(stamps)
    assert bag_main(["info", str(bag)]) == 0
    text = capsys.readouterr().err  # the problem is a warning on stderr; stdout is rosbag2's layout
    assert "ros2 bag info: warning: NOT CLOSED CLEANLY: metadata.yaml missing: bag was not closed cleanly" in text
    assert f"{n} messages recovered from" in text
    assert bag_main(["reindex", str(bag)]) == 0
    assert "reindexed" in capsys.readouterr().out
    with AnyReader([bag]) as r:
        assert r.message_count == n
    with BagReader(bag) as b:
        assert b.health.closed_cleanly and b.message_count == n


def test_cli_user_errors_exit_2_with_one_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "exists").mkdir()
    cases = [
        ["record", topics.STATE, "-o", str(tmp_path / "exists")],
        ["record", "-o", str(tmp_path / "x")],  # nothing to record
        ["record", topics.STATE, "--max-bag-size", "100"],
        ["record", topics.STATE, "--max-duration", "-1"],
        ["info", str(tmp_path)],
        ["info", str(tmp_path / "nope")],
        ["play", str(tmp_path / "nope")],
        ["frobnicate"],
    ]
    for argv in cases:
        assert bag_main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err and "Traceback" not in err, (argv, err)
        assert len(err.splitlines()) <= 2 or err.splitlines()[0].startswith("usage"), (argv, err)


def test_contract_types_are_all_recorded(contract_bag) -> None:
    path, _published, _ = contract_bag
    with BagReader(path) as bag:
        assert {n: t.msgtype for n, t in bag.topics.items()} == \
            {topics.resolve(n): topics.spec(n).type for n in CONTRACT_TYPES}
