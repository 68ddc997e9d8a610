"""Read rosbag2 MCAP bags into numpy arrays: the reader API for identification and experiments.

    from jlo_msgs_py.bag import BagReader

    with BagReader("bags/pulses_pd_star/bag") as bag:
        state = bag.topic_arrays("/jlo/state")
        t = state.stamp_ns * 1e-9                 # header stamps (cycle k -> k * 1 ms)
        theta_m = state["position.motor"]         # or state["theta_m_rad"], state["measurement"][:, 0]
        cmd = bag.topic_arrays("/jlo/command")["velocity.motor"]

A bag is a rosbag2 directory (``metadata.yaml`` + ``.mcap`` files) or a bare ``.mcap`` file.
Bags are read with this package's own MCAP scanner (:mod:`.mcapfile`), so a bag whose recorder
was killed is not a mystery: opening it raises :class:`TruncatedBagError` saying exactly what is
missing, and ``BagReader(path, recover=True)`` reads every message in the complete chunks.

The reader never imports rclpy. Decoding uses rosbags' typestore built from the bag's own schemas.
"""

from __future__ import annotations

import dataclasses
import heapq
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import yaml

from ..topics import Names, normalize_namespace, resolve
from .errors import BagFormatError, MissingTopicError, NotABagError, TruncatedBagError
from .mcapfile import ChunkRef, McapFile
from .typestore import ReaderTypes, decode_cdr

METADATA_FILE = "metadata.yaml"


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag (all its channels together)."""

    name: str
    msgtype: str
    message_count: int
    serialization_format: str
    offered_qos_profiles: list[dict[str, Any]]
    type_description_hash: str
    first_ns: int | None  # log time of the first / last message (None when it has none)
    last_ns: int | None

    @property
    def rate_hz(self) -> float | None:
        """Mean message rate: (count - 1) / (last - first); None with fewer than two messages."""
        if self.message_count < 2 or self.first_ns is None or self.last_ns is None or self.last_ns <= self.first_ns:
            return None
        return (self.message_count - 1) / ((self.last_ns - self.first_ns) * 1e-9)


@dataclass(frozen=True)
class BagHealth:
    """What the reader found: a clean bag has ``closed_cleanly`` and no ``problems``."""

    closed_cleanly: bool
    metadata_present: bool
    problems: tuple[str, ...]
    complete_chunks: int
    readable_messages: int
    metadata_messages: int | None  # message_count in metadata.yaml, if there is one

    def summary(self) -> str:
        if self.closed_cleanly:
            return "bag closed cleanly"
        return "; ".join(self.problems)


@dataclass(frozen=True)
class BagMessage:
    """One message in log-time order: raw CDR bytes plus where it came from."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


class TopicArrays:
    """The messages of one topic as columns: ``log_time_ns``, ``stamp_ns`` and named fields.

    ``arrays["position"]`` is an (n, 2) float64 array for /jlo/state, ``arrays["position.motor"]``
    its first column. Indexing with an unknown name raises a KeyError listing the names there are.
    ``len(arrays)`` is the number of messages (rows); ``arrays.names`` the field names.
    """

    def __init__(self, topic: str, msgtype: str, log_time_ns: np.ndarray, stamp_ns: np.ndarray | None,
                 fields: dict[str, np.ndarray]) -> None:
        self.topic = topic
        self.msgtype = msgtype
        self.log_time_ns = log_time_ns
        self.stamp_ns = stamp_ns
        self.fields = fields

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.fields)

    @property
    def stamp_s(self) -> np.ndarray:
        """Header stamps in seconds (float64); log times when the type has no stamp."""
        return (self.stamp_ns if self.stamp_ns is not None else self.log_time_ns) * 1e-9

    @property
    def log_time_s(self) -> np.ndarray:
        return self.log_time_ns * 1e-9

    def __len__(self) -> int:
        return len(self.log_time_ns)

    def __contains__(self, name: object) -> bool:
        return name in self.fields

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f"{self.topic} ({self.msgtype}) has no field {name!r}; it has: "
                           + ", ".join(self.fields)) from None

    def __repr__(self) -> str:
        return f"TopicArrays({self.topic!r}, {self.msgtype}, {len(self)} messages, fields={list(self.fields)})"


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise BagFormatError(f"{path} is not valid YAML: {str(exc).splitlines()[0]}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagFormatError(f"{path} has no 'rosbag2_bagfile_information' section: not rosbag2 metadata")
    return info


class BagReader:
    """Context-manager reader of one bag (see the module docstring).

    Args:
        path: a rosbag2 directory, or a single ``.mcap`` file.
        recover: read a bag that was not closed cleanly (recorder killed, file cut short) up to its
            last complete chunk instead of raising :class:`TruncatedBagError`.
        skip_corrupt: skip a chunk whose data fail their CRC32 check (listed in
            :attr:`skipped_chunks`) instead of raising :class:`CorruptChunkError` when it is read.
        namespace: the namespace relative topic names are resolved in: with the
            default ``/``, ``topic_arrays("jlo/state")`` reads ``/jlo/state``; with ``/left`` it
            reads ``/left/jlo/state``. Absolute names are always taken as they are.
    """

    def __init__(self, path: Path | str, *, recover: bool = False, skip_corrupt: bool = False,
                 namespace: str | None = "/") -> None:
        self.path = Path(path)
        self.recover = recover
        self.skip_corrupt = skip_corrupt
        self.namespace = normalize_namespace(namespace)
        self.metadata: dict[str, Any] | None = None
        self.files: list[McapFile] = []
        self._topics: dict[str, TopicInfo] = {}
        self._channels: dict[str, list[tuple[int, int]]] = {}  # topic -> [(file index, channel id)]
        self._types = ReaderTypes()
        self._times: list[dict[int, np.ndarray]] | None = None
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    # ---- opening ------------------------------------------------------------------------
    def _mcap_paths(self) -> list[Path]:
        p = self.path
        if not p.exists():
            raise NotABagError(f"{p} does not exist")
        if p.is_file():
            if p.name == METADATA_FILE:
                self.path = p = p.parent
            else:
                return [p]
        meta = p / METADATA_FILE
        if meta.is_file():
            self.metadata = _load_metadata(meta)
            storage = self.metadata.get("storage_identifier", "")
            if storage != "mcap":
                raise BagFormatError(f"{p} uses storage {storage!r}; only 'mcap' bags are supported "
                                     f"(convert with `rosbags-convert`)")
            rel = self.metadata.get("relative_file_paths") or []
            files = [p / r for r in rel]
            missing = [str(f.name) for f in files if not f.is_file()]
            if missing:
                raise TruncatedBagError(f"bag {p}: metadata.yaml lists {', '.join(missing)}, which "
                                        f"{'is' if len(missing) == 1 else 'are'} missing from the directory")
            if not files:
                raise BagFormatError(f"bag {p}: metadata.yaml lists no storage files")
            return files
        mcaps = sorted(p.glob("*.mcap"))
        if mcaps:
            return mcaps
        contents = sorted(x.name for x in p.iterdir())[:8]
        raise NotABagError(f"{p} is not a bag: it has no {METADATA_FILE} and no .mcap file"
                           + (f" (it holds: {', '.join(contents)})" if contents else " (it is empty)"))

    def _open(self) -> None:
        paths = self._mcap_paths()
        for mp in paths:
            self.files.append(McapFile(mp, skip_corrupt=self.skip_corrupt))
        problems: list[str] = []
        if self.metadata is None and self.path.is_dir():
            problems.append(f"{METADATA_FILE} missing: bag was not closed cleanly")
        for f in self.files:
            prob = f.describe_problem()
            if prob:
                problems.append(f"{f.path.name}: {prob}")
        # topics from the channels of every file
        counts: dict[str, int] = {}
        for fi, f in enumerate(self.files):
            for cid, ch in f.channels.items():
                schema = f.schemas.get(ch.schema_id)
                msgtype = schema.name if schema else ch.metadata.get("type", "")
                if schema is not None:
                    self._types.add_schema(schema.name, schema.encoding, schema.data.decode(errors="replace"))
                elif msgtype:
                    self._types.add_schema(msgtype, "", "")
                self._channels.setdefault(ch.topic, []).append((fi, cid))
                counts.setdefault(ch.topic, 0)
                if ch.topic not in self._topics:
                    qos = ch.metadata.get("offered_qos_profiles", "")
                    try:
                        qos_list = yaml.safe_load(qos) if qos else []
                    except yaml.YAMLError:
                        qos_list = []
                    self._topics[ch.topic] = TopicInfo(ch.topic, msgtype, 0, ch.message_encoding,
                                                       qos_list if isinstance(qos_list, list) else [], "", None, None)
        self._fill_counts()
        readable = sum(t.message_count for t in self._topics.values())
        meta_count = None
        if self.metadata is not None:
            meta_count = int(self.metadata.get("message_count", 0))
            hashes = {}
            for entry in self.metadata.get("topics_with_message_count") or []:
                tm = entry.get("topic_metadata", {})
                hashes[tm.get("name")] = tm.get("type_description_hash", "")
            for name, info in self._topics.items():
                self._topics[name] = dataclasses.replace(info, type_description_hash=hashes.get(name, ""))
            if meta_count != readable and not problems:
                problems.append(f"metadata.yaml says {meta_count} messages, the storage files hold {readable}")
        chunks = sum(len(f.chunks) for f in self.files)
        closed = not problems
        self.health = BagHealth(closed, self.metadata is not None, tuple(problems), chunks, readable, meta_count)
        if not closed and not self.recover:
            raise TruncatedBagError(
                f"bag {self.path} is incomplete: {'; '.join(problems)}. {readable} messages in {chunks} complete "
                f"chunks are readable: open it with BagReader(path, recover=True), or run "
                f"`ros2 bag reindex {self.path}` to rebuild it",
                recoverable_messages=readable, complete_chunks=chunks)

    def _fill_counts(self) -> None:
        times = self._log_times()
        for name, chans in self._channels.items():
            n, first, last = 0, None, None
            for fi, cid in chans:
                t = times[fi].get(cid)
                if t is None or not len(t):
                    continue
                n += len(t)
                lo, hi = int(t.min()), int(t.max())
                first = lo if first is None else min(first, lo)
                last = hi if last is None else max(last, hi)
            self._topics[name] = dataclasses.replace(self._topics[name], message_count=n, first_ns=first, last_ns=last)

    def _log_times(self) -> list[dict[int, np.ndarray]]:
        if self._times is None:
            self._times = [f.channel_log_times() for f in self.files]
        return self._times

    # ---- summary ------------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> :class:`TopicInfo`, in the order the channels appear in the bag; lookups
        also take relative names (resolved in the reader's namespace, :class:`topics.Names`)."""
        return Names(self._topics, self.namespace)

    def resolve(self, topic: str) -> str:
        """The name ``topic`` has in the bag: relative names go under the reader's namespace."""
        return resolve(topic, self.namespace)

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self._topics.values())

    @property
    def start_ns(self) -> int:
        firsts = [t.first_ns for t in self._topics.values() if t.first_ns is not None]
        return min(firsts) if firsts else 0

    @property
    def end_ns(self) -> int:
        lasts = [t.last_ns for t in self._topics.values() if t.last_ns is not None]
        return max(lasts) if lasts else 0

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def skipped_chunks(self) -> list[tuple[str, ChunkRef]]:
        """(file name, chunk) of every corrupt chunk met so far (skipped with ``skip_corrupt``)."""
        return [(f.path.name, ch) for f in self.files for ch in f.corrupt_chunks]

    def verify(self) -> list[tuple[str, ChunkRef, int]]:
        """Check every chunk's data against its CRC32 (and size); returns (file name, chunk,
        messages in it by the message indexes, -1 when unknown) of the corrupt ones."""
        out = []
        for f in self.files:
            for ch in f.verify_chunks():
                n = -1
                if ch.message_index_offsets:
                    n = 0
                    for off in ch.message_index_offsets.values():
                        n += f.index_entries(off)
                out.append((f.path.name, ch, n))
        return out

    @property
    def custom_data(self) -> dict[str, str]:
        return dict((self.metadata or {}).get("custom_data") or {})

    def log_times(self, topic: str) -> np.ndarray:
        """Log times (ns, sorted) of ``topic``, from the MCAP message indexes (nothing decoded)."""
        chans = self._require(self.resolve(topic))
        times = self._log_times()
        parts = [times[fi].get(cid, np.zeros(0, np.int64)) for fi, cid in chans]
        return np.sort(np.concatenate(parts)) if parts else np.zeros(0, np.int64)

    def _require(self, topic: str) -> list[tuple[int, int]]:
        topic = self.resolve(topic)
        if topic not in self._channels:
            have = ", ".join(f"{t.name} ({t.msgtype}, {t.message_count})" for t in self._topics.values())
            raise MissingTopicError(f"topic {topic} is not in bag {self.path}; it has: {have or 'no topics'}")
        return self._channels[topic]

    # ---- messages -----------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | str | None = None, *, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Raw messages in log-time order (messages with equal log times keep their file order).

        ``start_ns`` is inclusive, ``end_ns`` exclusive; both are absolute log times.
        """
        if isinstance(topics, str):
            topics = [topics]
        wanted: dict[int, dict[int, tuple[str, str]]] = {}
        names = list(self._channels) if topics is None else [self.resolve(t) for t in topics]
        for name in names:
            for fi, cid in self._require(name):
                wanted.setdefault(fi, {})[cid] = (name, self._topics[name].msgtype)
        refs: list[tuple[int, int, ChunkRef | None]] = []
        for fi, f in enumerate(self.files):
            if fi not in wanted:
                continue
            for chunk in f.chunks:
                if (start_ns is not None and chunk.end_ns < start_ns) or \
                        (end_ns is not None and chunk.start_ns >= end_ns):
                    continue
                refs.append((chunk.start_ns, fi, chunk))
            if f.unchunked_messages:
                refs.append((0, fi, None))
        refs.sort(key=lambda r: r[0])

        def in_range(t: int) -> bool:
            return (start_ns is None or t >= start_ns) and (end_ns is None or t < end_ns)

        def source(fi: int, ch: ChunkRef | None) -> Iterator[tuple[int, int, memoryview]]:
            f, ids = self.files[fi], set(wanted[fi])
            if ch is not None and f.chunk_in_time_order(ch):
                # parsed lazily: a timed replay never pauses to parse a whole chunk
                return (m for m in f.iter_chunk_messages(ch, ids) if in_range(m[0]))
            every = f.chunk_messages(ch, ids) if ch is not None else f.unchunked(ids)
            msgs = [m for m in every if in_range(m[0])]
            msgs.sort(key=lambda m: m[0])  # stable: equal log times keep file order
            return iter(msgs)

        # k-way merge over chunks (they may overlap in time); entries: (time, chunk order, msg, rest)
        heap: list[tuple[int, int, tuple, Iterator]] = []
        ri = 0
        while True:
            while ri < len(refs) and (not heap or refs[ri][0] <= heap[0][0]):
                _s, fi, ch = refs[ri]
                it = source(fi, ch)
                first = next(it, None)
                if first is not None:
                    heapq.heappush(heap, (first[0], ri, (fi, *first), it))
                ri += 1
            if not heap:
                return
            _t, order, (fi, t, cid, data), it = heap[0]
            name, msgtype = wanted[fi][cid]
            yield BagMessage(name, msgtype, t, bytes(data))
            nxt = next(it, None)
            if nxt is not None:
                heapq.heapreplace(heap, (nxt[0], order, (fi, *nxt), it))
            else:
                heapq.heappop(heap)

    def deserialize(self, data: bytes, msgtype: str, topic: str = "") -> Any:
        """Decode CDR bytes with the bag's own definitions (rosbags message object)."""
        self._types.require(msgtype, topic or msgtype)
        return decode_cdr(self._types.store, data, msgtype)

    def decoded(self, topic: str, *, start_ns: int | None = None, end_ns: int | None = None
                ) -> Iterator[tuple[int, Any]]:
        """(log_time_ns, decoded message) of one topic in log-time order."""
        topic = self.resolve(topic)
        self._require(topic)
        msgtype = self._topics[topic].msgtype
        self._types.require(msgtype, topic)
        store = self._types.store
        for m in self.messages(topic, start_ns=start_ns, end_ns=end_ns):
            yield m.log_time_ns, decode_cdr(store, m.data, msgtype)

    def topic_arrays(self, topic: str, *, start_ns: int | None = None, end_ns: int | None = None,
                     fast: bool = True) -> TopicArrays:
        """The messages of ``topic`` as numpy columns (see :class:`TopicArrays` and docs/bags.md).

        ``fast=False`` decodes message by message instead of reading fixed-layout columns by byte
        offset (the result is the same; the tests check that).
        """
        from .arrays import build_topic_arrays

        topic = self.resolve(topic)
        self._require(topic)
        msgtype = self._topics[topic].msgtype
        self._types.require(msgtype, topic)
        log_times, datas = [], []
        for m in self.messages(topic, start_ns=start_ns, end_ns=end_ns):
            log_times.append(m.log_time_ns)
            datas.append(m.data)
        return build_topic_arrays(topic, msgtype, np.asarray(log_times, dtype=np.int64), datas, self._types.store,
                                  fast=fast)

    def arrays(self, *topics_: str) -> dict[str, TopicArrays]:
        """``{topic: topic_arrays(topic)}`` for several topics (all topics when none is given), read
        in one pass over the file (a pass per topic parses every chunk once per topic)."""
        from .arrays import build_topic_arrays

        names = list(dict.fromkeys(self.resolve(t) for t in (topics_ or tuple(self._topics))))
        for name in names:
            self._require(name)
            self._types.require(self._topics[name].msgtype, name)
        cols: dict[str, tuple[list[int], list[bytes]]] = {name: ([], []) for name in names}
        for m in self.messages(names):
            log_times, datas = cols[m.topic]
            log_times.append(m.log_time_ns)
            datas.append(m.data)
        return Names({name: build_topic_arrays(name, self._topics[name].msgtype,
                                               np.asarray(cols[name][0], dtype=np.int64), cols[name][1],
                                               self._types.store) for name in names}, self.namespace)

    def msgdef(self, topic: str) -> tuple[str, str]:
        """(schema encoding, definition text) stored in the bag for ``topic``'s type."""
        fi, cid = self._require(topic)[0]
        f = self.files[fi]
        schema = f.schemas.get(f.channels[cid].schema_id)
        return (schema.encoding, schema.data.decode()) if schema else ("", "")

    # ---- life cycle ---------------------------------------------------------------------
    def close(self) -> None:
        for f in self.files:
            f.close()
        self.files = []

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
