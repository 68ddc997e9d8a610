"""rosbags' rosbag2 Writer (version 9, MCAP storage), made crash-tolerant. No rclpy.

rosbags' MCAP storage collects messages in an in-memory chunk and writes a chunk when it exceeds
1 MiB, but leaves it in Python's file buffer. This wrapper also

* closes the pending chunk after ``max_cache_bytes`` or ``flush_interval_s`` (whichever first),
  so a recorder that is SIGKILLed loses at most that much, and
* flushes the file after every chunk, so each complete chunk is in the operating system's
  hands (a killed process cannot take it with it), and
* writes each chunk's ``uncompressed_crc`` (CRC32 of the uncompressed chunk records, MCAP spec;
  rosbags writes 0 = "not computed"), which the reader checks (:mod:`.mcapfile`), so a chunk
  whose bytes were altered is detected instead of read back silently altered.

The chunk/flush hooks use two attributes of ``rosbags.rosbag2.storage_mcap.McapWriter`` (``chunk``,
``close_chunk``, ``bio``); rosbags is pinned (scripts/requirements.txt) and the bag tests check
the result with two independent readers.
"""

from __future__ import annotations

import io
import os
import shutil
import struct
import time
import zlib
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.errors import WriterError
from rosbags.rosbag2.metadata import parse_qos

from ..atomic import atomic_write_text
from ..topics import resolve
from .errors import BagExistsError, RecordError
from .qos import complete
from .typestore import WriterTypes

ROSBAG2_VERSION: Literal[9] = 9
DEFAULT_MAX_CACHE_BYTES = 512 * 1024
DEFAULT_FLUSH_INTERVAL_S = 0.5
# the Chunk record: opcode u8, length u64, message_start_time u64, message_end_time u64,
# uncompressed_size u64, uncompressed_crc u32 (MCAP spec)
CHUNK_CRC_OFFSET = 1 + 8 + 8 + 8 + 8
# What rosbag2 records as ``ros_distro`` ($ROS_DISTRO); the pinned wheels are Jazzy's.
ROS_DISTRO = os.environ.get("ROS_DISTRO") or "jazzy"
COMPRESSION_FORMATS = ("zstd",)  # MCAP chunk compression, `ros2 bag record --compression-format zstd`


def check_output_path(path: Path) -> None:
    """Refuse, with one line, an output bag path the recorder cannot create (these were
    48-line tracebacks): it exists, its parent is a file, or the parent cannot be written."""
    if path.exists() or path.is_symlink():
        raise BagExistsError(f"{path} exists already; bags are never overwritten (choose another -o)")
    parent = path.parent
    ancestor = parent
    while not ancestor.exists():
        if ancestor.is_symlink():
            raise RecordError(f"cannot create bag {path}: {ancestor} is a broken symbolic link")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise RecordError(f"cannot create bag {path}: {ancestor} is a file, not a directory")
    from ..atomic import OutputPathError, probe_writable

    try:  # a real write test: os.access says yes to root on a read-only file system
        probe_writable(ancestor)
    except OutputPathError as exc:
        raise RecordError(f"cannot create bag {path}: {exc}") from None


def _with_chunk_crc(storage: Any) -> None:
    """Make rosbags' McapWriter write the CRC32 of each chunk's uncompressed records into the
    chunk header: its ``close_chunk`` is wrapped (rosbags calls it for 1 MiB chunks and on close,
    this writer on every flush); the 4 bytes are patched right after the chunk is written, so a
    process killed in between leaves 0, which the spec and our reader read as "no CRC"."""
    original = storage.close_chunk

    def close_chunk() -> None:
        crc = zlib.crc32(storage.chunk.bio.getbuffer())
        start = storage.bio.tell()
        original()
        end = storage.bio.tell()
        storage.bio.seek(start + CHUNK_CRC_OFFSET)
        storage.bio.write(struct.pack("<I", crc))
        storage.bio.seek(end)

    storage.close_chunk = close_chunk


def _with_ros_distro(storage: Any) -> None:
    """rosbags writes ``ros_distro: rosbags`` into the metadata it embeds in the MCAP file; record
    the distro as rosbag2 does (metadata.yaml is rewritten after close, :meth:`BagWriter.close`)."""
    original = storage.close

    def close(version: int, metadata: str) -> None:
        original(version, metadata.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}"))

    storage.close = close


def _with_type_hash(storage: Any) -> None:
    """Give every MCAP channel the ``topic_type_hash`` metadata (the RIHS01 type hash) beside
    ``offered_qos_profiles``, as rosbag2 Jazzy's MCAP storage plugin writes its channels; rosbags
    writes the QoS entry only. Same record layout (rosbags' own helpers), one more key."""
    from rosbags.rosbag2 import storage_mcap as sm

    def add_connection(connection: Any, offered_qos_profiles: str) -> None:
        metadata = io.BytesIO()
        for key, value in (("offered_qos_profiles", offered_qos_profiles), ("topic_type_hash", connection.digest)):
            sm.write_string(metadata, key)
            sm.write_string(metadata, value)
        storage.channels.append(sm.Channel(connection.id, connection.msgtype, connection.topic,
                                           connection.ext.serialization_format, metadata.getvalue()))
        storage.channel_stats[connection.id] = 0
        sm.write_channel(storage.chunk.bio, storage.channels[-1], storage.schemas)

    storage.add_connection = add_connection


class BagWriter:
    """Write one rosbag2 bag: ``add_topic`` then ``write`` raw CDR bytes, then ``close``."""

    def __init__(self, path: Path | str, *, max_cache_bytes: int = DEFAULT_MAX_CACHE_BYTES,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S, types: WriterTypes | None = None,
                 compression: str = "") -> None:
        self.path = Path(path)
        if compression not in ("", "none", *COMPRESSION_FORMATS):
            raise RecordError(f"compression format {compression!r} is not supported (choose from "
                              f"{', '.join(COMPRESSION_FORMATS)})")
        check_output_path(self.path)
        if max_cache_bytes <= 0:
            raise RecordError(f"max cache size must be > 0 bytes, got {max_cache_bytes}")
        self.max_cache_bytes = int(max_cache_bytes)
        self.flush_interval_s = float(flush_interval_s)
        self.types = types or WriterTypes()
        self._writer = Writer(self.path, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
        if compression == "zstd":
            # rosbags' MCAP writer compresses each chunk (CompressionMode.STORAGE: zstd chunks, the
            # summary and metadata.yaml say no bag-level compression, as rosbag2's mcap presets do)
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.compression = "zstd" if compression == "zstd" else ""
        existing = next((p for p in (self.path, *self.path.parents) if p.exists()), None)
        try:
            self._writer.open()
            self._storage.bio.flush()  # the MCAP magic and header are on disk from the start
        except (WriterError, OSError) as exc:
            self._remove_created(existing)
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise RecordError(f"cannot create bag {self.path}: {why}") from None
        _with_chunk_crc(self._storage)
        _with_ros_distro(self._storage)
        _with_type_hash(self._storage)
        self._connections: list[Any] = []
        self.counts: list[int] = []
        self.topics: list[tuple[str, str]] = []
        self._chunks_seen = 0
        self._last_chunk_close = time.monotonic()
        self.closed = False

    def _remove_created(self, existing: Path | None) -> None:
        """Remove the directories a failed open created (nothing that existed before)."""
        top = None
        for p in (self.path, *self.path.parents):
            if p == existing:
                break
            top = p
        if top is not None and top.exists():
            shutil.rmtree(top, ignore_errors=True)

    @property
    def _storage(self) -> Any:
        """rosbags' McapWriter of the open bag (None once closed); typed Any: the chunk hooks use
        attributes rosbags' StorageWriter protocol does not declare."""
        return self._writer.storage

    @property
    def storage_path(self) -> Path:
        return self.path / f"{self.path.name}.mcap"

    def add_topic(self, topic: str, msgtype: str, *, offered_qos_profiles: list[dict[str, Any]] | None = None,
                  msgdef: str | None = None, type_hash: str | None = None) -> int:
        """Add a channel; returns its index for :meth:`write`.

        Without ``msgdef`` the definition comes from the Jazzy store or the installed ``.msg``
        files; a type found in neither is written with an empty schema (as rosbag2 does), which
        readers report as an unknown type. ``type_hash`` (RIHS01) is then required.
        """
        topic = resolve(topic)  # a contract name (``jlo/state``) is stored as ROS resolves it at /
        if msgdef is None:
            found = self.types.definition(msgtype)
            if found is not None:
                msgdef, computed = found
                type_hash = type_hash or computed
            else:
                msgdef = ""
        if not type_hash:
            raise RecordError(f"topic {topic}: no definition of {msgtype} is installed and no type hash was given")
        qos = parse_qos([complete(q) for q in offered_qos_profiles or []])  # type: ignore[misc]
        try:
            conn = self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=type_hash,
                                               serialization_format="cdr", offered_qos_profiles=qos)
        except WriterError as exc:
            raise RecordError(f"cannot add topic {topic}: {exc}") from None
        self._connections.append(conn)
        self.counts.append(0)
        self.topics.append((topic, msgtype))
        return len(self._connections) - 1

    def write(self, index: int, log_time_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(self._connections[index], int(log_time_ns), data)
        self.counts[index] += 1
        storage = self._storage
        if storage.chunk.bio.tell() >= self.max_cache_bytes or \
                time.monotonic() - self._last_chunk_close >= self.flush_interval_s:
            self.flush_chunk()
        elif len(storage.chunks) != self._chunks_seen:  # rosbags closed a 1 MiB chunk itself
            self._chunks_seen = len(storage.chunks)
            storage.bio.flush()
            self._last_chunk_close = time.monotonic()

    def flush_chunk(self) -> None:
        """Write the pending chunk (if it holds messages) and hand it to the OS."""
        storage = self._storage
        if storage is None:
            return
        if storage.chunk.msgs:
            storage.close_chunk()
        self._chunks_seen = len(storage.chunks)
        storage.bio.flush()
        self._last_chunk_close = time.monotonic()

    def storage_size(self) -> int:
        """Bytes of the MCAP file so far (written chunks; the pending chunk is not counted)."""
        storage = self._storage
        return storage.bio.tell() if storage is not None else self.storage_path.stat().st_size

    def set_custom_data(self, key: str, value: str) -> None:
        self._writer.set_custom_data(key, value)

    @property
    def message_count(self) -> int:
        return sum(self.counts)

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        self._writer.close()
        meta = self.path / "metadata.yaml"
        text = meta.read_text()
        if "ros_distro: rosbags" in text:
            atomic_write_text(meta, text.replace("ros_distro: rosbags", f"ros_distro: {ROS_DISTRO}"))

    def abort(self) -> None:
        """Stop without summary and metadata (what a crash leaves behind, minus the lost chunk)."""
        if not self.closed:
            self.closed = True
            self._writer.abort()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
