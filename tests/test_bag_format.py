"""``ros2 bag info`` prints rosbag2's layout (rosbag2_py format_bag_meta_data, Jazzy) and
nothing else, bags record ``ros_distro: jazzy``, and ``--compression-format zstd`` writes zstd MCAP
chunks that rosbags, the mcap reader and our reader all read back identically."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from jlo_msgs_py.bag import BagReader
from jlo_msgs_py.bag.cli import main as bag_main
from jlo_msgs_py.bag.mcapfile import McapFile
from jlo_msgs_py.bag.recorder import Recorder, RecordOptions
from jlo_msgs_py.bag.writer import BagWriter
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosutil import make_executor, spin_until

from jlo_msgs_py import convert, topics

R = topics.resolve  # the contract's names as a bag holds them without a namespace

N = 3000
T0 = 1_797_000_000_123_456_789


def _write(path: Path, compression: str) -> list[bytes]:
    datas = [serialize_message(convert.command_to_msg(k * 1_000_000, 0.5 * np.sin(k / 50))) for k in range(N)]
    with BagWriter(path, compression=compression) as w:
        i = w.add_topic(topics.COMMAND, "sensor_msgs/msg/JointState")
        j = w.add_topic(topics.STATE, "sensor_msgs/msg/JointState")
        for k, d in enumerate(datas):
            w.write(i, T0 + k * 1_000_000, d)
        w.write(j, T0, serialize_message(convert.state_to_msg(0, np.zeros(6))))
    return datas


def _fmt_time(ns: int) -> str:
    """rosbag2's format_time_point, written from its C++ source (localtime, %b %e %Y)."""
    sec, frac = divmod(ns, 10**9)
    lt = time.localtime(sec)
    return f"{time.strftime('%b', lt)} {lt.tm_mday:>2} {lt.tm_year} {lt.tm_hour:02d}:{lt.tm_min:02d}:" \
           f"{lt.tm_sec:02d}.{frac:09d} ({sec}.{frac:09d})"


def test_info_is_rosbag2s_layout_and_the_distro_is_jazzy(tmp_path: Path, capsys) -> None:
    path = tmp_path / "plain"
    _write(path, "")
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    with open(path / "plain.mcap", "rb") as f:  # the copy rosbag2 embeds in the MCAP file, too
        (record,) = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert yaml.safe_load(record.metadata["serialized_metadata"])["ros_distro"] == "jazzy"
    assert bag_main(["info", str(path)]) == 0
    out, err = capsys.readouterr()
    size = (path / "plain.mcap").stat().st_size
    duration = (N - 1) * 1_000_000
    expected = [
        "",
        "Files:             plain.mcap",
        f"Bag size:          {size / 1024:.1f} KiB",
        "Storage id:        mcap",
        "ROS Distro:        jazzy",
        f"Duration:          {duration // 10**9}.{duration % 10**9:09d}s",
        f"Start:             {_fmt_time(T0)}",
        f"End:               {_fmt_time(T0 + duration)}",
        f"Messages:          {N + 1}",
        f"Topic information: Topic: {R(topics.COMMAND)} | Type: sensor_msgs/msg/JointState | Count: {N} | "
        "Serialization Format: cdr",
        f"                   Topic: {R(topics.STATE)} | Type: sensor_msgs/msg/JointState | Count: 1 | "
        "Serialization Format: cdr",
        "Service:           0",
        "Service information: ",
    ]
    assert out.split("\n")[:-1] == expected and err == ""
    assert bag_main(["info", "-t", str(path)]) == 0
    assert capsys.readouterr().out.splitlines() == [R(topics.COMMAND), R(topics.STATE)]


def test_zstd_chunks_are_smaller_and_read_back_identically_by_three_readers(tmp_path: Path) -> None:
    datas = _write(tmp_path / "raw", "")
    _write(tmp_path / "zstd", "zstd")
    raw_size = (tmp_path / "raw" / "raw.mcap").stat().st_size
    z = tmp_path / "zstd" / "zstd.mcap"
    assert z.stat().st_size < 0.5 * raw_size
    f = McapFile(z)
    assert f.chunks and all(c.compression == "zstd" for c in f.chunks)
    with BagReader(tmp_path / "zstd") as bag:  # our scanner (zstandard)
        got = [bytes(m.data) for m in bag.messages() if m.topic == R(topics.COMMAND)]
        assert bag.health.closed_cleanly and not list(bag.verify())  # chunk CRCs of the uncompressed data hold
    assert got == datas
    with AnyReader([tmp_path / "zstd"]) as r:  # rosbags
        conn = [c for c in r.connections if c.topic == R(topics.COMMAND)]
        assert [bytes(raw) for _c, _t, raw in r.messages(connections=conn)] == datas
    with open(z, "rb") as fh:  # the mcap reader with mcap-ros2-support's decoder
        dec = [m for _s, ch, _m, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
               if ch.topic == R(topics.COMMAND)]
    assert [m.velocity[0] for m in dec] == [0.5 * np.sin(k / 50) for k in range(N)]
    meta = yaml.safe_load((tmp_path / "zstd" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""  # chunk-level, as rosbag2's mcap


def test_record_with_compression_format_zstd(ros_context, tmp_path: Path) -> None:
    node = rclpy.create_node("zstd_pub", context=ros_context)
    from sensor_msgs.msg import JointState

    pub = node.create_publisher(JointState, topics.COMMAND, 100)
    rec = Recorder(ros_context, RecordOptions(tmp_path / "rec", topics=(topics.COMMAND,), polling_interval_s=0.02,
                                              compression="zstd"))
    ex = make_executor(ros_context, node, rec.node)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    for k in range(50):
        pub.publish(convert.command_to_msg(k * 1_000_000, float(k)))
    assert spin_until(ex, lambda: rec.received == 50)
    stats = rec.close()
    node.destroy_node()
    assert stats.written == 50
    assert all(c.compression == "zstd" for c in McapFile(tmp_path / "rec" / "rec.mcap").chunks)
    with BagReader(tmp_path / "rec") as bag:
        v = bag.topic_arrays(topics.COMMAND)["motor_velocity_command_rad_s"]
    np.testing.assert_array_equal(v, np.arange(50.0))
    with pytest.raises(SystemExit):
        from jlo_msgs_py.bag.cli import _parser

        _parser().parse_args(["record", "-a", "--compression-format", "lz4"])


def test_channels_carry_the_type_hash_as_rosbag2s_mcap_plugin_writes_it(tmp_path: Path) -> None:
    # rosbag2 Jazzy's MCAP storage writes two channel metadata entries: offered_qos_profiles and
    # topic_type_hash (the topic's type_description_hash, RIHS01_<sha256 hex>).
    path = tmp_path / "hashed"
    _write(path, "")
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["topics_with_message_count"]}
    with open(path / "hashed.mcap", "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
    assert {c.topic for c in channels} == {R(topics.COMMAND), R(topics.STATE)}
    for c in channels:
        assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}, c.metadata
        assert c.metadata["topic_type_hash"] == hashes[c.topic]
        assert c.metadata["topic_type_hash"].startswith("RIHS01_") and len(c.metadata["topic_type_hash"]) == 71
    with BagReader(path) as bag:  # our reader still reads the channels (QoS from the same metadata)
        assert bag.topics[R(topics.STATE)].offered_qos_profiles == \
            yaml.safe_load(next(c for c in channels if c.topic == R(topics.STATE)).metadata["offered_qos_profiles"])
