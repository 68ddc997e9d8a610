"""Low-level, read-only scan of one MCAP file that survives truncation.

Third-party MCAP readers either need the summary section (written only when the writer closes
the file) or stop with an exception somewhere in a cut file. The recorder can be SIGKILLed, so
this scanner walks the top-level records itself (MCAP spec, https://mcap.dev/spec): it seeks over
each record by its length prefix, remembers where every complete chunk is, and stops at the first
record that the file does not hold completely. It reports exactly what it found: whether the
file was closed (DataEnd + Footer + trailing magic), where it ends, how many complete chunks it
holds and how many bytes at the end belong to an incomplete record. That is why it is kept
next to the libraries: rosbags and the mcap reader read the same bags in the tests,
but neither can describe or recover a bag whose recorder was killed.

Chunk bodies are parsed lazily (:meth:`McapFile.chunk_messages`), so opening a 60 s bag only
reads the record headers and, for a closed file, its summary (schemas, channels, statistics) and
message indexes.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BagFormatError, CorruptChunkError, NotABagError, TruncatedBagError

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_DATA_END = 0x0F

OPCODE_NAMES = {
    OP_HEADER: "Header", OP_FOOTER: "Footer", OP_SCHEMA: "Schema", OP_CHANNEL: "Channel",
    OP_MESSAGE: "Message", OP_CHUNK: "Chunk", OP_MESSAGE_INDEX: "MessageIndex", OP_CHUNK_INDEX: "ChunkIndex",
    0x09: "Attachment", 0x0A: "AttachmentIndex", OP_STATISTICS: "Statistics", OP_METADATA: "Metadata",
    0x0D: "MetadataIndex", 0x0E: "SummaryOffset", OP_DATA_END: "DataEnd",
}

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_CHUNK_HEAD = struct.Struct("<QQQI")  # message start, end, uncompressed size, crc


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class ChunkRef:
    """Where one complete chunk record sits in the file."""

    offset: int  # of the record's opcode byte
    start_ns: int
    end_ns: int
    compression: str
    uncompressed_size: int
    data_offset: int
    data_length: int
    # channel id -> offset of its MessageIndex record (present only if the writer got that far)
    message_index_offsets: dict[int, int] = field(default_factory=dict)
    crc: int = 0  # uncompressed_crc of the chunk header; 0 = not computed (MCAP spec)

    def describe(self) -> str:
        return f"chunk at byte {self.offset} (log times {self.start_ns}..{self.end_ns} ns)"


@dataclass(frozen=True)
class Truncation:
    """The file ends inside a record: what it was and how much is missing."""

    offset: int  # where the incomplete record starts
    opcode: int | None  # None when even the 9-byte record header is incomplete
    needed_bytes: int
    present_bytes: int

    def describe(self) -> str:
        what = OPCODE_NAMES.get(self.opcode, f"opcode 0x{self.opcode:02x}") if self.opcode is not None else "record"
        return (f"file ends at byte {self.offset + self.present_bytes} inside a {what} record that starts at "
                f"byte {self.offset} and needs {self.needed_bytes} bytes ({self.present_bytes} present)")


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    return bytes(buf[pos:pos + n]).decode(), pos + n


def _parse_schema(body: bytes | memoryview) -> Schema:
    (sid,) = _U16.unpack_from(body, 0)
    name, pos = _string(body, 2)
    enc, pos = _string(body, pos)
    (n,) = _U32.unpack_from(body, pos)
    return Schema(sid, name, enc, bytes(body[pos + 4:pos + 4 + n]))


def _parse_channel(body: bytes | memoryview) -> Channel:
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, pos = _string(body, 4)
    enc, pos = _string(body, pos)
    (n,) = _U32.unpack_from(body, pos)
    pos += 4
    end = pos + n
    meta: dict[str, str] = {}
    while pos < end:
        k, pos = _string(body, pos)
        v, pos = _string(body, pos)
        meta[k] = v
    return Channel(cid, sid, topic, enc, meta)


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise BagFormatError(f"unsupported MCAP chunk compression {compression!r}")


class McapFile:
    """One MCAP file, scanned on open. Read-only; keeps its file handle until :meth:`close`."""

    def __init__(self, path: Path | str, *, skip_corrupt: bool = False) -> None:
        self.path = Path(path)
        # a chunk whose CRC32 does not match: raise CorruptChunkError, or (skip_corrupt) read it as
        # empty and list it in corrupt_chunks
        self.skip_corrupt = skip_corrupt
        self.corrupt_chunks: list[ChunkRef] = []
        try:
            self._f = self.path.open("rb")
        except OSError as exc:
            raise NotABagError(f"cannot open {self.path}: {exc.strerror}") from None
        self.size = os.fstat(self._f.fileno()).st_size
        self.profile = ""
        self.library = ""
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunks: list[ChunkRef] = []
        self.unchunked_messages: list[int] = []  # offsets of top-level Message records
        self.statistics_counts: dict[int, int] | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.has_data_end = False
        self.has_footer = False
        self.truncation: Truncation | None = None
        self._scan()

    # ---- scanning -----------------------------------------------------------------------
    def _scan(self) -> None:
        f = self._f
        head = f.read(8)
        if len(head) < 8 and MAGIC.startswith(head):
            self.truncation = Truncation(0, None, 8, len(head))
            raise TruncatedBagError(f"{self.path} holds {len(head)} bytes: the writer stopped before the MCAP "
                                    f"header reached the disk (no message can be recovered)")
        if head != MAGIC:
            raise NotABagError(f"{self.path} is not an MCAP file (it does not start with the MCAP magic bytes)")
        pos = 8
        size = self.size
        last_chunk: ChunkRef | None = None
        while pos < size:
            if size - pos < 9:
                if self.has_footer and size - pos == 8:
                    break  # trailing magic handled below
                self.truncation = Truncation(pos, None, 9, size - pos)
                break
            f.seek(pos)
            opcode, length = _REC.unpack(f.read(9))
            end = pos + 9 + length
            if end > size:
                self.truncation = Truncation(pos, opcode, 9 + length, size - pos)
                break
            if opcode == OP_CHUNK:
                hdr = f.read(_CHUNK_HEAD.size + 4)
                start_ns, end_ns, usize, crc = _CHUNK_HEAD.unpack_from(hdr, 0)
                (clen,) = _U32.unpack_from(hdr, _CHUNK_HEAD.size)
                try:
                    comp = f.read(clen).decode()
                except UnicodeDecodeError:
                    raise BagFormatError(f"{self.path}: chunk at byte {pos} has a malformed header") from None
                (dlen,) = _U64.unpack(f.read(8))
                data_offset = pos + 9 + _CHUNK_HEAD.size + 4 + clen + 8
                last_chunk = ChunkRef(pos, start_ns, end_ns, comp, usize, data_offset, dlen, crc=crc)
                self.chunks.append(last_chunk)
            elif opcode == OP_MESSAGE_INDEX:
                (cid,) = _U16.unpack(f.read(2))
                if last_chunk is not None:
                    last_chunk.message_index_offsets[cid] = pos
            elif opcode in (OP_SCHEMA, OP_CHANNEL, OP_HEADER, OP_STATISTICS, OP_METADATA):
                body = f.read(length)
                if opcode == OP_SCHEMA:
                    s = _parse_schema(body)
                    self.schemas[s.id] = s
                elif opcode == OP_CHANNEL:
                    c = _parse_channel(body)
                    self.channels[c.id] = c
                elif opcode == OP_HEADER:
                    self.profile, p2 = _string(body, 0)
                    self.library, _ = _string(body, p2)
                elif opcode == OP_STATISTICS:
                    self._parse_statistics(body)
                else:
                    name, p2 = _string(body, 0)
                    (n,) = _U32.unpack_from(body, p2)
                    p2 += 4
                    meta_end = p2 + n
                    meta: dict[str, str] = {}
                    while p2 < meta_end:
                        k, p2 = _string(body, p2)
                        v, p2 = _string(body, p2)
                        meta[k] = v
                    self.metadata[name] = meta
            elif opcode == OP_MESSAGE:
                self.unchunked_messages.append(pos)
            elif opcode == OP_DATA_END:
                self.has_data_end = True
            elif opcode == OP_FOOTER:
                self.has_footer = True
                pos = end
                if size - pos >= 8:
                    f.seek(pos)
                    if f.read(8) != MAGIC:
                        raise BagFormatError(f"{self.path}: the MCAP footer is not followed by the magic bytes")
                    pos += 8
                    if pos != size:
                        raise BagFormatError(f"{self.path}: {size - pos} bytes after the closing MCAP magic")
                    break
                self.truncation = Truncation(pos, None, 8, size - pos)
                break
            pos = end
        if not self.channels or not self.schemas:
            # Channels and schemas live inside the chunks in a file that was never closed.
            self._channels_from_chunks()

    def _parse_statistics(self, body: bytes) -> None:
        # message_count u64, schema u16, channel u32, attachment u32, metadata u32, chunk u32,
        # start u64, end u64, then map<u16, u64> of per-channel counts.
        pos = 8 + 2 + 4 + 4 + 4 + 4 + 8 + 8
        (n,) = _U32.unpack_from(body, pos)
        pos += 4
        counts: dict[int, int] = {}
        for _ in range(n // 10):
            cid, cnt = struct.unpack_from("<HQ", body, pos)
            counts[cid] = cnt
            pos += 10
        self.statistics_counts = counts

    def _channels_from_chunks(self) -> None:
        for ch in self.chunks:
            for opcode, body in self._chunk_records(ch):
                if opcode == OP_SCHEMA:
                    s = _parse_schema(body)
                    self.schemas.setdefault(s.id, s)
                elif opcode == OP_CHANNEL:
                    c = _parse_channel(body)
                    self.channels.setdefault(c.id, c)

    # ---- state --------------------------------------------------------------------------
    @property
    def closed_cleanly(self) -> bool:
        return self.has_footer and self.truncation is None

    def describe_problem(self) -> str | None:
        """None for a cleanly closed file, else one sentence saying exactly what is wrong."""
        if self.truncation is not None:
            return self.truncation.describe()
        if not self.has_footer:
            return "file has no MCAP footer (the writer never closed it; it ends after a complete record)"
        return None

    # ---- reading ------------------------------------------------------------------------
    def _chunk_body(self, ch: ChunkRef) -> bytes:
        self._f.seek(ch.data_offset)
        data = self._f.read(ch.data_length)
        try:
            body = _decompress(ch.compression, data, ch.uncompressed_size)
        except BagFormatError:
            raise
        except Exception as exc:  # noqa: BLE001 - a decompressor's own error: the bytes are damaged
            return self._corrupt(ch, f"it does not decompress ({type(exc).__name__})")
        if len(body) != ch.uncompressed_size:
            return self._corrupt(ch, f"it holds {len(body)} bytes, its header says {ch.uncompressed_size}")
        if ch.crc:
            crc = zlib.crc32(body)
            if crc != ch.crc:
                return self._corrupt(ch, f"its data give CRC32 0x{crc:08x}, its header says 0x{ch.crc:08x}")
        return body

    def _corrupt(self, ch: ChunkRef, why: str) -> bytes:
        if ch not in self.corrupt_chunks:
            self.corrupt_chunks.append(ch)
        if self.skip_corrupt:
            return b""
        raise CorruptChunkError(f"{self.path.name}: {ch.describe()} is corrupt: {why}; read the other chunks with "
                                "BagReader(path, skip_corrupt=True) or `ros2 bag play --skip-corrupt`",
                                offset=ch.offset, start_ns=ch.start_ns, end_ns=ch.end_ns)

    def verify_chunks(self) -> list[ChunkRef]:
        """Read every chunk and check it (CRC32, size, decompression); the corrupt ones."""
        skip, self.skip_corrupt = self.skip_corrupt, True
        try:
            for ch in self.chunks:
                self._chunk_body(ch)
        finally:
            self.skip_corrupt = skip
        return [ch for ch in self.chunks if ch in self.corrupt_chunks]

    def _chunk_records(self, ch: ChunkRef):
        body = memoryview(self._chunk_body(ch))
        pos = 0
        n = len(body)
        while pos < n:
            if n - pos < 9:
                raise BagFormatError(f"{self.path}: chunk at byte {ch.offset} ends inside a record")
            opcode, length = _REC.unpack_from(body, pos)
            if pos + 9 + length > n:
                raise BagFormatError(f"{self.path}: chunk at byte {ch.offset} has a record longer than the chunk")
            yield opcode, body[pos + 9:pos + 9 + length]
            pos += 9 + length

    def chunk_messages(self, ch: ChunkRef, channel_ids: set[int] | None = None
                       ) -> list[tuple[int, int, memoryview]]:
        """(log_time_ns, channel_id, data) of the chunk's messages in file order."""
        return list(self.iter_chunk_messages(ch, channel_ids))

    def iter_chunk_messages(self, ch: ChunkRef, channel_ids: set[int] | None = None
                            ) -> Iterator[tuple[int, int, memoryview]]:
        """Like :meth:`chunk_messages`, parsed while iterating (no pause for a whole chunk)."""
        unpack = _MSG_HEAD.unpack_from
        for opcode, body in self._chunk_records(ch):
            if opcode != OP_MESSAGE:
                continue
            cid, _seq, log_time, _pub = unpack(body, 0)
            if channel_ids is None or cid in channel_ids:
                yield log_time, cid, body[_MSG_HEAD.size:]

    def chunk_in_time_order(self, ch: ChunkRef) -> bool:
        """True when the chunk's messages are stored in non-decreasing log time (known from its
        message indexes, without parsing the chunk; False when the indexes are missing)."""
        i = self.chunks.index(ch)
        if not ch.message_index_offsets or not (i + 1 < len(self.chunks) or self.has_data_end):
            return False
        parts = []
        for off in ch.message_index_offsets.values():
            self._f.seek(off + 9)
            _cid, nbytes = struct.unpack("<HI", self._f.read(6))
            parts.append(np.frombuffer(self._f.read(nbytes), dtype="<u8").reshape(-1, 2))
        pairs = np.concatenate(parts)
        times = pairs[np.argsort(pairs[:, 1], kind="stable"), 0]
        return bool(np.all(times[1:] >= times[:-1]))

    def index_entries(self, offset: int) -> int:
        """Number of messages listed by the MessageIndex record at ``offset``."""
        self._f.seek(offset + 9)
        _cid, nbytes = struct.unpack("<HI", self._f.read(6))
        return nbytes // 16

    def unchunked(self, channel_ids: set[int] | None = None) -> list[tuple[int, int, memoryview]]:
        out: list[tuple[int, int, memoryview]] = []
        for off in self.unchunked_messages:
            self._f.seek(off)
            _op, length = _REC.unpack(self._f.read(9))
            body = self._f.read(length)
            cid, _seq, log_time, _pub = _MSG_HEAD.unpack_from(body, 0)
            if channel_ids is None or cid in channel_ids:
                out.append((log_time, cid, memoryview(body)[_MSG_HEAD.size:]))
        return out

    def channel_log_times(self) -> dict[int, np.ndarray]:
        """Log times (ns, file order) of every message per channel.

        Uses the MessageIndex records after each chunk when the writer wrote them (cheap: 16
        bytes per message, no chunk is decompressed) and parses the chunk otherwise.
        """
        parts: dict[int, list[np.ndarray]] = {cid: [] for cid in self.channels}
        for i, ch in enumerate(self.chunks):
            # The indexes of a chunk are complete once another record follows them; those of the
            # last chunk of a file that was never closed may be cut, so that chunk is parsed.
            indexes_complete = i + 1 < len(self.chunks) or self.has_data_end
            if ch.message_index_offsets and indexes_complete:
                for cid, off in ch.message_index_offsets.items():
                    self._f.seek(off + 9)
                    _cid, nbytes = struct.unpack("<HI", self._f.read(6))
                    pairs = np.frombuffer(self._f.read(nbytes), dtype="<u8").reshape(-1, 2)
                    parts.setdefault(cid, []).append(pairs[:, 0].astype(np.int64))
            else:
                by: dict[int, list[int]] = {}
                for t, cid, _ in self.chunk_messages(ch):
                    by.setdefault(cid, []).append(t)
                for cid, ts in by.items():
                    parts.setdefault(cid, []).append(np.asarray(ts, dtype=np.int64))
        for t, cid, _ in self.unchunked():
            parts.setdefault(cid, []).append(np.asarray([t], dtype=np.int64))
        return {cid: (np.concatenate(p) if p else np.zeros(0, np.int64)) for cid, p in parts.items()}

    def close(self) -> None:
        self._f.close()
