"""``ros2 bag info`` (rosbag2's layout, Jazzy, nothing added) and ``ros2 bag reindex``.

``info`` opens the bag with ``recover=True`` and ``skip_corrupt=True``: a bag whose recorder was
killed, or with a chunk that fails its CRC32, is described, not refused; what is wrong with it
goes to stderr, one warning line per problem (:func:`warnings`), e.g.::

    ros2 bag info: warning: NOT CLOSED CLEANLY: metadata.yaml missing: bag was not closed cleanly; ...

The layout follows rosbag2_py's ``format_bag_meta_data``: a leading empty line, values aligned at
column 19, local time as ``%b %e %Y %H:%M:%S.nnnnnnnnn (sec.nsec)``, sizes in B/KiB/MiB/GiB/TiB.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import yaml

from ..atomic import atomic_write_text
from .errors import BagExistsError, BagFormatError
from .reader import METADATA_FILE, BagReader
from .writer import BagWriter

_INDENT = " " * 19  # rosbag2: "the longest info field (Topics with Type:) plus one space"


def _size(n: int) -> str:
    size, units = float(n), ("B", "KiB", "MiB", "GiB", "TiB")
    i = 0
    while size >= 1024 and i < 4:
        size /= 1024
        i += 1
    return f"{size:.0f} {units[i]}" if i == 0 else f"{size:.1f} {units[i]}"


def _seconds(ns: int) -> str:
    sec, frac = divmod(int(ns), 1_000_000_000)
    return f"{sec}.{frac:09d}"


def _stamp(ns: int) -> str:
    sec, frac = divmod(int(ns), 1_000_000_000)
    t = time.localtime(sec)  # rosbag2 formats with localtime_r
    return f"{time.strftime('%b %e %Y', t)} {time.strftime('%H:%M:%S', t)}.{frac:09d} ({_seconds(ns)})"


def format_info(bag: BagReader, topic_names_only: bool = False) -> str:
    """The ``ros2 bag info`` text of an open bag, as rosbag2 prints it (``-t``: topic names)."""
    if topic_names_only:
        return "\n".join(bag.topics)
    files = [f.path for f in bag.files]
    lines = ["", "Files:             " + (files[0].name if files else "")]
    lines += [_INDENT + f.name for f in files[1:]]
    lines += [
        "Bag size:          " + _size(sum(f.stat().st_size for f in files)),
        "Storage id:        mcap",
        "ROS Distro:        " + str((bag.metadata or {}).get("ros_distro") or "unknown"),
        "Duration:          " + _seconds(bag.duration_ns) + "s",
        "Start:             " + _stamp(bag.start_ns),
        "End:               " + _stamp(bag.start_ns + bag.duration_ns),
        f"Messages:          {bag.message_count}",
    ]
    rows = [f"Topic: {t.name} | Type: {t.msgtype} | Count: {t.message_count} | Serialization Format: "
            f"{t.serialization_format}" for t in bag.topics.values()]
    lines.append("Topic information: " + (rows[0] if rows else ""))
    lines += [_INDENT + r for r in rows[1:]]
    lines.append("Service:           0")
    lines.append("Service information: ")
    return "\n".join(lines)


def warnings(bag: BagReader) -> list[str]:
    """What is wrong with an open bag, one line each (empty for a sound, cleanly closed bag)."""
    out = []
    h = bag.health
    if not h.closed_cleanly:
        out.append("NOT CLOSED CLEANLY: " + "; ".join(h.problems)
                   + f"; {h.readable_messages} messages recovered from {h.complete_chunks} complete chunks"
                   + f" (run `ros2 bag reindex {bag.path}` to make the bag readable by other tools)")
    for name, ch, n in bag.verify():
        out.append(f"CORRUPT CHUNK: {name}: {ch.describe()}, " + (f"{n} messages" if n >= 0 else "messages unknown")
                   + f", log time {_stamp(ch.start_ns)} .. {_stamp(ch.end_ns)}: its data fail their CRC32 check "
                     "(readers raise an error, or skip it with BagReader(path, skip_corrupt=True) / "
                     "`ros2 bag play --skip-corrupt`)")
    return out


def info(path: Path | str, topic_names_only: bool = False) -> tuple[str, list[str]]:
    """(the ``ros2 bag info`` text, warning lines) of the bag at ``path``."""
    with BagReader(path, recover=True, skip_corrupt=True) as bag:
        return format_info(bag, topic_names_only), warnings(bag)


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
