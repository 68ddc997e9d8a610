"""Chunk CRCs written and checked (an altered chunk is reported, not read back silently
altered), and user errors of ``ros2 bag record`` are one line with exit status 2 and leave nothing."""

from __future__ import annotations

import os
import shutil
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from jlo_msgs_py.bag import BagReader, CorruptChunkError
from jlo_msgs_py.bag.cli import main as bag_main
from jlo_msgs_py.bag.mcapfile import McapFile
from jlo_msgs_py.bag.writer import BagWriter
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore

from jlo_msgs_py import topics

N = 600
PERIOD_NS = 1_000_000
T0_NS = 1_000_000_000_000


def _value(k: int) -> float:
    return 1000.0 + k + 0.25  # a float64 whose bytes occur once in the bag


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """600 JointStates in ~20 chunks (4 KiB cache), written by the project's writer."""
    store = get_typestore(Stores.ROS2_JAZZY)
    js = store.types["sensor_msgs/msg/JointState"]
    hdr = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"]
    path = tmp_path_factory.mktemp("crc") / "bag"
    with BagWriter(path, max_cache_bytes=4096) as w:
        i = w.add_topic(topics.STATE, "sensor_msgs/msg/JointState")
        for k in range(N):
            t = T0_NS + k * PERIOD_NS
            msg = js(hdr(stamp(t // 1_000_000_000, t % 1_000_000_000), ""), ["motor", "ankle"],
                     np.array([_value(k), 0.0]), np.zeros(2), np.zeros(2))
            w.write(i, t, bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState")))
    return path


def _alter(src: Path, dst: Path, chunk_no: int) -> tuple[int, int, int]:
    """Copy the bag and change one byte of a position value inside chunk ``chunk_no`` (the record
    structure stays valid: without a CRC nothing could tell). Returns (start_ns, end_ns, k)."""
    shutil.copytree(src, dst)
    mcap = dst / "bag.mcap"
    f = McapFile(mcap)
    ch = f.chunks[chunk_no]
    f.close()
    data = bytearray(mcap.read_bytes())
    k = (ch.start_ns - T0_NS) // PERIOD_NS + 1
    pos = data.find(np.float64(_value(k)).tobytes(), ch.data_offset, ch.data_offset + ch.data_length)
    assert pos > 0
    data[pos + 3] ^= 0x10
    mcap.write_bytes(bytes(data))
    return ch.start_ns, ch.end_ns, int(k)


def test_chunks_carry_their_crc32_and_other_readers_check_it(bag: Path) -> None:
    f = McapFile(bag / "bag.mcap")
    try:
        assert len(f.chunks) >= 10
        for ch in f.chunks:
            f._f.seek(ch.data_offset)
            assert ch.crc != 0 and ch.crc == zlib.crc32(f._f.read(ch.data_length))  # uncompressed chunks
    finally:
        f.close()
    with open(bag / "bag.mcap", "rb") as fh:  # the mcap library validates chunk CRCs when reading
        assert sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages()) == N
    with BagReader(bag) as b:
        assert b.health.closed_cleanly and b.verify() == []


def test_an_altered_chunk_is_detected_by_info_and_the_reader(bag: Path, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad"
    start_ns, end_ns, k = _alter(bag, bad, 3)
    with BagReader(bad) as b:  # the indexes are intact: opening works, reading the chunk does not
        with pytest.raises(CorruptChunkError, match=rf"log times {start_ns}\.\.{end_ns} ns\) is corrupt: its data "
                                                    "give CRC32"):
            b.topic_arrays(topics.STATE)
    with BagReader(bad, skip_corrupt=True) as b:
        pos = b.topic_arrays(topics.STATE)["position.motor"]
        (name, ch), = b.skipped_chunks
        assert name == "bag.mcap" and (ch.start_ns, ch.end_ns) == (start_ns, end_ns)
    n_chunk = (end_ns - start_ns) // PERIOD_NS + 1
    assert pos.size == N - n_chunk and _value(k) not in pos  # the rest unaltered, the chunk left out
    expected = np.array([_value(i) for i in range(N) if not start_ns <= T0_NS + i * PERIOD_NS <= end_ns])
    np.testing.assert_array_equal(pos, expected)
    assert bag_main(["info", str(bad)]) == 0
    out = capsys.readouterr().err  # a warning on stderr: stdout is rosbag2's layout
    line = next(x for x in out.splitlines() if "CORRUPT CHUNK" in x)
    assert f"log times {start_ns}..{end_ns} ns), {n_chunk} messages" in line
    assert f"({start_ns // 10**9}.{start_ns % 10**9:09d})" in line and "CRC32" in line
    assert bag_main(["info", str(bag)]) == 0
    assert "CORRUPT" not in capsys.readouterr().err


def test_a_chunk_with_no_crc_is_read_as_before(bag: Path, tmp_path: Path) -> None:
    """CRC 0 means "not computed" (MCAP spec; rosbags' own writer and older bags)."""
    old = tmp_path / "old"
    shutil.copytree(bag, old)
    mcap = old / "bag.mcap"
    f = McapFile(mcap)
    offsets = [ch.offset for ch in f.chunks]
    f.close()
    data = bytearray(mcap.read_bytes())
    for off in offsets:
        data[off + 33:off + 37] = struct.pack("<I", 0)
    mcap.write_bytes(bytes(data))
    with BagReader(old) as b:
        assert len(b.topic_arrays(topics.STATE)) == N and b.verify() == []


def test_record_user_errors_are_one_line_exit_2_and_leave_nothing(tmp_path: Path, capsys) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    (tmp_path / "exists").mkdir()
    cases = {
        "/proc/nope/bag": "cannot create bag /proc/nope/bag",  # /proc takes no new directories
        str(afile / "bag"): "is a file, not a directory",
        str(afile / "sub" / "bag"): "is a file, not a directory",
        str(tmp_path / "exists"): "exists already",
    }
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
        cases[str(ro / "bag")] = "no permission to write in"
    before = sorted(p.name for p in tmp_path.iterdir())
    for out, why in cases.items():
        assert bag_main(["record", topics.STATE, "-o", out]) == 2, out
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("ros2 bag record: error: ") and why in err, err
    assert bag_main(["record", topics.STATE, "-o", str(tmp_path / "n"), "--node-name", "bad-name"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not a ROS node name" in err
    assert bag_main(["record", "/jlo/not a topic", "-o", str(tmp_path / "n")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'/jlo/not a topic' is not a topic name" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing created
