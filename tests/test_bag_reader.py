"""BagReader and ros2 bag info/reindex on damaged and odd bags: truncated files, an unknown message
type, directories that are not bags, missing topics; all give clear errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import rclpy
from jlo_msgs_py.bag import (
    BagFormatError,
    BagReader,
    MissingTopicError,
    NotABagError,
    TruncatedBagError,
    UnknownTypeError,
)
from jlo_msgs_py.bag.arrays import fixed_layout_columns
from jlo_msgs_py.bag.cli import main as bag_main
from jlo_msgs_py.bag.info import info, reindex
from jlo_msgs_py.bag.mcapfile import McapFile
from jlo_msgs_py.bag.writer import BagWriter
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosutil import destroy_nodes_of
from test_bag_fixtures import record_contract_bag

from jlo_msgs_py import topics

NAMES = (topics.STATE, topics.COMMAND, topics.GAIT_PHASE, topics.DRIVE_STATUS)
CYCLES = 400


@pytest.fixture(scope="module")
def small_chunk_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recorded bag with many small chunks (8 KiB cache), so truncation can hit any of them."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        path = tmp_path_factory.mktemp("reader") / "chunks"
        record_contract_bag(ctx, path, CYCLES, names=NAMES, max_cache_bytes=8 * 1024)
    finally:
        destroy_nodes_of(ctx)
        rclpy.shutdown(context=ctx)
    return path


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _all_raw(path: Path, **kw) -> list[tuple[str, int, bytes]]:
    with BagReader(path, **kw) as bag:
        return [(m.topic, m.log_time_ns, m.data) for m in bag.messages()]


def test_fixture_bag_has_many_chunks(small_chunk_bag: Path) -> None:
    f = McapFile(small_chunk_bag / "chunks.mcap")
    try:
        assert len(f.chunks) >= 8 and f.closed_cleanly
    finally:
        f.close()


@pytest.mark.parametrize("where", ["mid_chunk", "record_header", "between_chunks", "summary"])
def test_truncated_bag_is_refused_then_recovered(small_chunk_bag: Path, tmp_path: Path, where: str) -> None:
    bag = _copy(small_chunk_bag, tmp_path / "cut")
    mcap = bag / "chunks.mcap"
    f = McapFile(mcap)
    chunks, size = f.chunks, f.size
    f.close()
    c = chunks[len(chunks) // 2]
    cut = {"mid_chunk": c.data_offset + c.data_length // 2, "record_header": c.offset + 4,
           "between_chunks": c.offset, "summary": size - 40}[where]
    with mcap.open("r+b") as fh:
        fh.truncate(cut)
    with pytest.raises(TruncatedBagError) as err:
        BagReader(bag)
    text = str(err.value)
    expected = {"mid_chunk": "inside a Chunk record", "record_header": "inside a record",
                "between_chunks": "has no MCAP footer", "summary": "inside a"}[where]
    assert expected in text and "chunks.mcap" in text and "recover=True" in text, text
    full = _all_raw(small_chunk_bag)
    part = _all_raw(bag, recover=True)
    assert len(part) == err.value.recoverable_messages
    if where == "summary":  # every chunk is intact: nothing is lost
        assert part == full
    else:
        assert 0 < len(part) < len(full)
        assert part == full[:len(part)]  # exactly the messages of the complete chunks, in order
    assert "NOT CLOSED CLEANLY" in info(bag)[1][0]  # a warning, not part of rosbag2's layout


def test_reindex_makes_a_clean_bag_other_tools_read(small_chunk_bag: Path, tmp_path: Path) -> None:
    bag = _copy(small_chunk_bag, tmp_path / "cut")
    (bag / "metadata.yaml").unlink()
    mcap = bag / "chunks.mcap"
    f = McapFile(mcap)
    cut = f.chunks[3].data_offset + 10
    f.close()
    with mcap.open("r+b") as fh:
        fh.truncate(cut)
    recovered = _all_raw(bag, recover=True)
    report = reindex(bag)
    assert "reindexed" in report and "chunks.mcap.unindexed" in report
    assert (bag / "chunks.mcap.unindexed").stat().st_size == cut
    assert _all_raw(bag) == recovered
    with AnyReader([bag]) as r:
        assert r.message_count == len(recovered)
        assert [bytes(raw) for _c, _t, raw in r.messages()] == [d for _t, _l, d in recovered]
    with open(mcap, "rb") as fh:
        assert sum(1 for _ in make_reader(fh).iter_messages()) == len(recovered)
    assert "nothing to reindex" in reindex(bag)


def test_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(NotABagError, match="does not exist"):
        BagReader(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(NotABagError, match="is not a bag: it has no metadata.yaml and no .mcap file .it is empty"):
        BagReader(empty)
    (empty / "notes.txt").write_text("hello")
    with pytest.raises(NotABagError, match=r"holds: notes.txt"):
        BagReader(empty)
    with pytest.raises(NotABagError, match="is not an MCAP file"):
        BagReader(empty / "notes.txt")
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "fake.mcap").write_bytes(b"PK\x03\x04 this is a zip")
    with pytest.raises(NotABagError, match="not an MCAP file"):
        BagReader(fake)
    assert bag_main(["info", str(empty)]) == 2


def test_bad_metadata(small_chunk_bag: Path, tmp_path: Path) -> None:
    bag = _copy(small_chunk_bag, tmp_path / "meta")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(BagFormatError, match="is not valid YAML"):
        BagReader(bag)
    (bag / "metadata.yaml").write_text("hello: 1\n")
    with pytest.raises(BagFormatError, match="no 'rosbag2_bagfile_information'"):
        BagReader(bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {storage_identifier: sqlite3}\n")
    with pytest.raises(BagFormatError, match="uses storage 'sqlite3'"):
        BagReader(bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {storage_identifier: mcap, "
                                       "relative_file_paths: [other.mcap]}\n")
    with pytest.raises(TruncatedBagError, match="lists other.mcap, which is missing"):
        BagReader(bag)


def test_missing_topic_names_the_topics_there_are(small_chunk_bag: Path) -> None:
    with BagReader(small_chunk_bag) as bag:
        with pytest.raises(MissingTopicError) as err:
            bag.topic_arrays("/jlo/nope")
        text = str(err.value)
        assert "topic /jlo/nope is not in bag" in text
        for name in NAMES:
            assert name in text
        assert f"{topics.resolve(topics.STATE)} (sensor_msgs/msg/JointState, {CYCLES})" in text
        assert isinstance(err.value, KeyError)
        with pytest.raises(MissingTopicError):
            list(bag.messages(["/jlo/state", "/jlo/nope"]))


def _rosbags_state(ts, k: int, names: list[str]) -> bytes:
    JS = ts.types["sensor_msgs/msg/JointState"]
    H = ts.types["std_msgs/msg/Header"]
    T = ts.types["builtin_interfaces/msg/Time"]
    n = len(names)
    m = JS(header=H(stamp=T(sec=k, nanosec=0), frame_id=""), name=names,
           position=np.arange(n, dtype=float) + k, velocity=np.full(n, 0.5 * k), effort=np.zeros(0))
    return bytes(ts.serialize_cdr(m, "sensor_msgs/msg/JointState"))


def test_unknown_type_and_varying_layout(tmp_path: Path) -> None:
    """A topic without a definition is listed but cannot be decoded (clear error, raw bytes stay
    readable, the other topics decode); a JointState whose joint list changes falls back from the
    fixed-layout reader to message-by-message decoding with the same result."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / "odd"
    with BagWriter(path) as w:
        mystery = w.add_topic("/mystery", "jlo_test/msg/Mystery", type_hash="RIHS01_" + "ab" * 32)
        state = w.add_topic("/states", "sensor_msgs/msg/JointState")
        for k in range(20):
            w.write(mystery, k, b"\x00\x01\x00\x00" + bytes([k]) * 8)
            w.write(state, k, _rosbags_state(ts, k, ["a", "b"] if k < 10 else ["a", "b", "c"]))
    with BagReader(path) as bag:
        assert bag.topics["/mystery"].msgtype == "jlo_test/msg/Mystery"
        assert bag.topics["/mystery"].message_count == 20
        with pytest.raises(UnknownTypeError, match="jlo_test/msg/Mystery is unknown .the bag carries no definition"):
            bag.topic_arrays("/mystery")
        with pytest.raises(UnknownTypeError):
            list(bag.decoded("/mystery"))
        assert [m.data[4] for m in bag.messages("/mystery")] == list(range(20))
        datas = [m.data for m in bag.messages("/states")]
        assert fixed_layout_columns(bag._types.store, "sensor_msgs/msg/JointState", datas) is None
        assert fixed_layout_columns(bag._types.store, "sensor_msgs/msg/JointState", datas[:10]) is not None
        arr = bag.topic_arrays("/states")
        assert arr["position"].dtype == object  # ragged: 2 then 3 joints
        assert "position.a" not in arr  # joint names are not constant
        np.testing.assert_array_equal(arr.stamp_ns, np.arange(20) * 1_000_000_000)
        first = bag.topic_arrays("/states", end_ns=10)
        np.testing.assert_array_equal(first["position.b"], np.arange(10) + 1.0)
        np.testing.assert_array_equal(first["effort"], np.zeros((10, 0)))
    assert "jlo_test/msg/Mystery" in info(path)[0]


def test_info_lists_topics(small_chunk_bag: Path, capsys) -> None:
    assert bag_main(["info", str(small_chunk_bag)]) == 0
    text, err = capsys.readouterr()
    assert "Storage id:        mcap" in text
    assert f"Messages:          {CYCLES * 2 + CYCLES + CYCLES // 50}" in text
    assert f"Topic: {topics.resolve(topics.STATE)} | Type: sensor_msgs/msg/JointState | Count: {CYCLES} | " \
           "Serialization Format: cdr\n" in text
    drive = topics.resolve(topics.DRIVE_STATUS)
    assert f"Topic: {drive} | Type: diagnostic_msgs/msg/DiagnosticStatus | Count: {CYCLES // 50}" in text
    assert "Duration:          0.399000000s" in text
    assert "Rate:" not in text and "Status:" not in text and err == ""  # rosbag2's fields only


def test_single_mcap_file_is_readable(small_chunk_bag: Path) -> None:
    with BagReader(small_chunk_bag / "chunks.mcap") as bag:
        assert bag.metadata is None and bag.health.closed_cleanly
        assert bag.topics[topics.STATE].message_count == CYCLES


def test_trailing_bytes_after_the_last_field_are_ignored(tmp_path: Path) -> None:
    """rclpy's serialize_message leaves trailing bytes (rosbags refuses > 3); a publisher that sends
    it raw puts them on the wire. The reader ignores them, as DDS readers do."""
    from rclpy.serialization import serialize_message

    from jlo_msgs_py import convert

    datas = [serialize_message(convert.command_to_msg(k * 1_000_000, 0.25 * k)) for k in range(30)]
    assert len(datas[0]) - 4 > 60  # the exact CDR of this command is 60 bytes after the header
    path = tmp_path / "padded"
    with BagWriter(path) as w:
        i = w.add_topic(topics.COMMAND, "sensor_msgs/msg/JointState")
        for k, d in enumerate(datas):
            w.write(i, k, d)
    with BagReader(path) as bag:
        fast, slow = bag.topic_arrays(topics.COMMAND), bag.topic_arrays(topics.COMMAND, fast=False)
        for arr in (fast, slow):
            np.testing.assert_array_equal(arr["motor_velocity_command_rad_s"], 0.25 * np.arange(30))
            np.testing.assert_array_equal(arr.stamp_ns, np.arange(30) * 1_000_000)
