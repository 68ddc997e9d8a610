"""``ros2 bag info`` (rosbag2's layout plus per-topic rates and the bag's health) and ``ros2 bag reindex``.

``info`` opens the bag with ``recover=True``: a bag whose recorder was killed is described, not
refused, and its first line says what is wrong, e.g.::

    Status:            NOT CLOSED CLEANLY: metadata.yaml missing: bag was not closed cleanly;
                       run.mcap: file has no MCAP footer ...; 5400 messages recovered from 12 complete chunks
"""

from __future__ import annotations

import datetime as _dt
import shutil
from pathlib import Path

import yaml

from ..atomic import atomic_write_text
from .errors import BagExistsError, BagFormatError
from .reader import METADATA_FILE, BagReader
from .writer import BagWriter

_LABEL = 19  # rosbag2 aligns values after "Topic information: "


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} GiB"


def _stamp(ns: int) -> str:
    t = _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.UTC)
    sec, frac = divmod(ns, 1_000_000_000)
    return f"{t.strftime('%b %d %Y %H:%M:%S')}.{frac:09d} ({sec}.{frac:09d})"


def _row(label: str, value: str) -> str:
    return f"{label + ':':<{_LABEL}}{value}"


def format_info(bag: BagReader) -> str:
    """The ``ros2 bag info`` text of an open bag."""
    files = [f.path for f in bag.files]
    lines = [
        _row("Files", files[0].name if files else ""),
        *[" " * _LABEL + f.name for f in files[1:]],
        _row("Bag size", _size(sum(f.stat().st_size for f in files))),
        _row("Storage id", "mcap"),
        _row("ROS Distro", str((bag.metadata or {}).get("ros_distro", "unknown"))),
        _row("Duration", f"{bag.duration_ns / 1e9:.9f}s"),
        _row("Start", _stamp(bag.start_ns)),
        _row("End", _stamp(bag.end_ns)),
        _row("Messages", str(bag.message_count)),
    ]
    rows = []
    for t in bag.topics.values():
        rate = t.rate_hz
        rows.append(f"Topic: {t.name} | Type: {t.msgtype} | Count: {t.message_count} | Serialization Format: "
                    f"{t.serialization_format} | Rate: " + (f"{rate:.1f} Hz" if rate is not None else "-"))
    lines.append(_row("Topic information", rows[0] if rows else ""))
    lines += [" " * _LABEL + r for r in rows[1:]]
    lines.append(_row("Service", "0"))
    lines.append(_row("Service information", ""))
    h = bag.health
    if h.closed_cleanly:
        lines.append(_row("Status", "closed cleanly"))
    else:
        lines.append(_row("Status", "NOT CLOSED CLEANLY: " + "; ".join(h.problems)
                          + f"; {h.readable_messages} messages recovered from {h.complete_chunks} complete chunks"
                          + f" (run `ros2 bag reindex {bag.path}` to make the bag readable by other tools)"))
    for name, ch, n in bag.verify():
        lines.append(_row("Status", f"CORRUPT CHUNK: {name}: {ch.describe()}, "
                                    + (f"{n} messages" if n >= 0 else "messages unknown")
                                    + f", log time {_stamp(ch.start_ns)} .. {_stamp(ch.end_ns)}: its data fail "
                                      "their CRC32 check (readers raise an error, or skip it with "
                                      "BagReader(path, skip_corrupt=True) / `ros2 bag play --skip-corrupt`)"))
    custom = bag.custom_data
    if "jlo.received_messages" in custom:
        lines.append(_row("Recorder", f"received {custom['jlo.received_messages']}, written "
                                      f"{custom.get('jlo.written_messages', '?')}"))
    return "\n".join(lines)


def info(path: Path | str) -> str:
    with BagReader(path, recover=True, skip_corrupt=True) as bag:
        return format_info(bag)


def reindex(path: Path | str) -> str:
    """Rebuild a bag that was not closed cleanly: every message of its complete chunks, a fresh MCAP
    summary and metadata.yaml. The incomplete original files are kept as ``<name>.mcap.unindexed``.

    Returns a one-line report. A bag that is already clean is left alone.
    """
    path = Path(path)
    with BagReader(path, recover=True) as bag:
        if bag.health.closed_cleanly:
            return f"{path}: closed cleanly, nothing to reindex"
        if not path.is_dir():
            raise BagFormatError(f"{path} is a single file; reindex works on a bag directory")
        tmp = path.parent / f".{path.name}.reindex"
        if tmp.exists():
            raise BagExistsError(f"{tmp} exists (an interrupted reindex?): remove it and run again")
        originals = [f.path for f in bag.files]
        from .typestore import WriterTypes

        types = WriterTypes()
        writer = BagWriter(tmp, types=types)
        try:
            index: dict[str, int] = {}
            for name, t in bag.topics.items():
                _enc, text = bag.msgdef(name)
                found = types.definition(t.msgtype)
                type_hash = t.type_description_hash or (found[1] if found else "")
                if not type_hash:
                    type_hash = _hash_from_definition(bag, t.msgtype)
                index[name] = writer.add_topic(name, t.msgtype, offered_qos_profiles=t.offered_qos_profiles,
                                               msgdef=text if text else (found[0] if found else ""),
                                               type_hash=type_hash)
            n = 0
            for m in bag.messages():
                writer.write(index[m.topic], m.log_time_ns, m.data)
                n += 1
            writer.set_custom_data("jlo.reindexed_from", ", ".join(p.name for p in originals))
            writer.close()
        except BaseException:
            writer.abort()
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        problems = "; ".join(bag.health.problems)
    new_name = originals[0].name if len(originals) == 1 else f"{path.name}.mcap"
    for p in originals:
        p.rename(p.with_name(p.name + ".unindexed"))
    (tmp / f"{tmp.name}.mcap").rename(path / new_name)
    meta = yaml.safe_load((tmp / METADATA_FILE).read_text())
    info_ = meta["rosbag2_bagfile_information"]
    info_["relative_file_paths"] = [new_name]
    for f in info_.get("files") or []:
        f["path"] = new_name
    old_meta = path / METADATA_FILE
    if old_meta.exists():
        old_meta.rename(path / (METADATA_FILE + ".unindexed"))
    atomic_write_text(path / METADATA_FILE, yaml.safe_dump(meta, sort_keys=False))
    shutil.rmtree(tmp, ignore_errors=True)
    return (f"{path}: reindexed {n} messages into {new_name} (was: {problems}); "
            f"original kept as {', '.join(p.name + '.unindexed' for p in originals)}")


def _hash_from_definition(bag: BagReader, msgtype: str) -> str:
    store = bag._types.store
    if msgtype in store.fielddefs:
        return store.hash_rihs01(msgtype)
    # No definition anywhere: keep the channel, with a hash that says so (all-zero RIHS01).
    return "RIHS01_" + "0" * 64
