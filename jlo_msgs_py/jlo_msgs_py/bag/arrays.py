"""Raw CDR messages of one topic -> named numpy columns (:class:`~.reader.TopicArrays`).

Every type gets generic columns: numeric scalars flatten to dotted names (``vector.x``;
integers as int64, floats as float64, bools as bool), times (``builtin_interfaces/Time`` and
``Duration``) to int64 nanoseconds, numeric sequences of constant length to (n, k) arrays of
their ROS type, strings and anything ragged to object arrays. On top of that the types of the
topic contract (:mod:`jlo_msgs_py.topics`) get named columns:

* ``sensor_msgs/JointState``: ``position.<joint>``, ``velocity.<joint>``, ``effort.<joint>``
  (when the joint names are the same in every message), and ``position``/``velocity``/``effort``
  as (n, joints) arrays.
* ``std_msgs/*MultiArray``: one column per name in ``layout.dim[0].label`` (comma-separated, as
  /jlo/plant/internals writes it), ``data`` as (n, k).
* ``geometry_msgs/Vector3Stamped``: ``x``, ``y``, ``z``.
* ``diagnostic_msgs/DiagnosticStatus``: ``level``, ``name``, ``message``, ``hardware_id`` and
  ``values.<key>`` (strings, "" where a message lacks the key); ``DiagnosticArray`` gives one row
  per status (``message_index`` says which message it came from).
* ``rosgraph_msgs/Clock``: ``clock_ns`` (also the row's stamp); ``std_msgs/Header``: ``frame_id``.

The contract topics also get their physical names, e.g. /jlo/state's ``theta_m_rad`` ...
``tau_s_nm`` and ``measurement`` (n, 6) in the controller law's layout, /jlo/command's
``motor_velocity_command_rad_s``, /jlo/reference's ``tau_des_nm``/``dtau_des_nm_s``/``reference``,
/jlo/gait/phase's ``phase``/``stride``/``stride_period_s``.

Speed: decoding 60 000 JointStates one by one takes over a second. When every message of a
topic has the same CDR layout (same length, same string contents and sequence lengths -- true
for all per-cycle topics of the stack) the numbers sit at the same byte offsets in every
message, so :func:`fixed_layout_columns` reads each column straight out of one (n, bytes) array.
It proves the layout is fixed (compares every structural byte) and falls back to decoding
message by message otherwise; the tests check both paths give identical columns. It stays
hand-written: no library reads columns from CDR; ``bench/bench_cdr.py`` measures it
9-35x faster per message than rosbags' ``deserialize_cdr`` alone (before any column is built).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np
from rosbags.interfaces import Nodetype

from .. import topics as contract
from .typestore import decode_cdr

_TIME_TYPES = ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration")
_SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
          "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
_NP = {"bool": "bool", "byte": "uint8", "char": "uint8", "int8": "int8", "uint8": "uint8", "int16": "int16",
       "uint16": "uint16", "int32": "int32", "uint32": "uint32", "int64": "int64", "uint64": "uint64",
       "float32": "float32", "float64": "float64"}
# rosbags decodes a scalar to a Python int/float/bool, which np.asarray turns into these:
_SCALAR_COLUMN = {k: ("bool" if k == "bool" else "float64" if k.startswith("float") else "int64") for k in _NP}


def _msgtype_of(obj: Any) -> str:
    return getattr(obj, "__msgtype__", "")


def _is_msg(obj: Any) -> bool:
    return dataclasses.is_dataclass(obj) and not isinstance(obj, type)


def _time_ns(t: Any) -> int:
    return int(t.sec) * 1_000_000_000 + int(getattr(t, "nanosec", 0))


# ---- message by message --------------------------------------------------------------------
def _flatten(obj: Any, prefix: str, out: dict[str, Any]) -> None:
    for f in dataclasses.fields(obj):
        if f.name.startswith("__"):  # rosbags' __msgtype__
            continue
        v = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if _is_msg(v):
            if _msgtype_of(v) in _TIME_TYPES:
                out[name] = _time_ns(v)
            else:
                _flatten(v, name + ".", out)
        else:
            out[name] = v


def _stack(values: list[Any]) -> np.ndarray:
    """Column from per-message values: numeric 1-D/2-D when possible, else an object array."""
    if not values:
        return np.zeros(0)
    first = values[0]
    if isinstance(first, np.ndarray):
        if first.dtype != object and all(isinstance(v, np.ndarray) and v.shape == first.shape for v in values):
            return np.stack(values)
    elif isinstance(first, (bool, int, float, np.number)):
        arr = np.asarray(values)
        if arr.dtype != object:
            return arr
    out = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        out[i] = v
    return out


def decoded_columns(msgs: list[Any]) -> dict[str, np.ndarray]:
    rows: list[dict[str, Any]] = []
    for m in msgs:
        d: dict[str, Any] = {}
        _flatten(m, "", d)
        rows.append(d)
    if not rows:
        return {}
    return {k: _stack([r.get(k) for r in rows]) for k in rows[0]}


# ---- fixed layout: all messages at once -----------------------------------------------------
class _Layout:
    """Byte layout of one message: column offsets, structural bytes, constant (non-numeric) values."""

    def __init__(self) -> None:
        self.columns: list[tuple[str, int, str, int | None]] = []  # name, offset, ros type, count (None=scalar)
        self.times: list[tuple[str, int]] = []  # name, offset of sec (nanosec follows)
        self.constants: list[tuple[str, int]] = []  # dotted name, position: value from the first message
        self.structural: list[tuple[int, int]] = []  # byte ranges that must be equal in all messages


def _walk(store: Any, msgtype: str, buf: memoryview, pos: int, prefix: str, lay: _Layout | None,
          order: Literal["<", ">"]) -> int:
    """Walk one message's CDR payload (``buf`` = bytes after the 4-byte encapsulation header).

    Records column offsets into ``lay`` (None: only advance, marking everything structural is
    the caller's job). Returns the position after the message.
    """
    u32 = np.dtype(order + "u4")

    def align(p: int, a: int) -> int:
        return (p + a - 1) & -a

    def read_u32(p: int) -> int:
        return int(np.frombuffer(buf, u32, 1, p)[0])

    def skip_string(p: int) -> int:
        p = align(p, 4)
        return p + 4 + read_u32(p)

    for fname, (node, arg) in store.fielddefs[msgtype][1]:
        name = prefix + fname
        if node == Nodetype.BASE:
            typ = arg[0]
            if typ == "string":
                start = align(pos, 4)
                pos = skip_string(pos)
                if lay is not None:
                    lay.structural.append((start, pos))
                    lay.constants.append((name, start))
            else:
                size = _SIZES[typ]
                pos = align(pos, size)
                if lay is not None:
                    lay.columns.append((name, pos, typ, None))
                pos += size
        elif node == Nodetype.NAME:
            if arg in _TIME_TYPES:
                pos = align(pos, 4)
                if lay is not None:
                    lay.times.append((name, pos))
                pos += 8
            else:
                pos = _walk(store, arg, buf, pos, name + ".", lay, order)
        else:
            (subnode, subarg), count = arg
            start = align(pos, 4)
            if node == Nodetype.SEQUENCE:
                pos = start + 4
                count = read_u32(start)
            if subnode == Nodetype.BASE and subarg[0] != "string":
                size = _SIZES[subarg[0]]
                if count:
                    pos = align(pos, size)
                if lay is not None:
                    if node == Nodetype.SEQUENCE:
                        lay.structural.append((start, start + 4))
                    lay.columns.append((name, pos, subarg[0], count))
                pos += size * count
            else:
                # strings or nested messages: a constant block (the same bytes in every message)
                block_start = start if node == Nodetype.SEQUENCE else pos
                for _ in range(count):
                    if subnode == Nodetype.BASE:
                        pos = skip_string(pos)
                    else:
                        pos = _walk(store, subarg, buf, pos, "", None, order)
                if lay is not None:
                    lay.structural.append((block_start, pos))
                    lay.constants.append((name, block_start))
    return pos


def fixed_layout_columns(store: Any, msgtype: str, datas: list[bytes]) -> dict[str, np.ndarray] | None:
    """Columns of ``datas`` read by byte offset, or None when the messages' layouts differ."""
    n = len(datas)
    if n == 0:
        return None
    first = datas[0]
    length = len(first)
    if length < 4 or any(len(d) != length for d in datas) or first[0] != 0 or first[1] not in (0, 1):
        return None
    order: Literal["<", ">"] = "<" if first[1] == 1 else ">"
    lay = _Layout()
    buf = memoryview(first)[4:]
    try:
        end = _walk(store, msgtype, buf, 0, "", lay, order)
    except (ValueError, IndexError):
        return None
    if end > len(buf):  # trailing bytes after the last field are ignored, as DDS readers do
        return None
    raw = np.frombuffer(b"".join(datas), np.uint8).reshape(n, length)
    payload = raw[:, 4:]
    idx = np.concatenate([np.arange(a, b) for a, b in lay.structural] + [np.zeros(0, np.int64)]).astype(np.int64)
    if len(idx) and not (payload[:, idx] == payload[0, idx]).all():
        return None
    if not (raw[:, :4] == raw[0, :4]).all():
        return None
    decoded = decode_cdr(store, first, msgtype)
    out: dict[str, tuple[int, np.ndarray]] = {}  # name -> (byte position, column) for field order
    for name, off, typ, count in lay.columns:
        size = _SIZES[typ]
        k = 1 if count is None else count
        block = np.ascontiguousarray(payload[:, off:off + size * k])
        vals = block.view(np.dtype(_NP[typ]).newbyteorder(order)).reshape(n, k)
        if count is None:
            out[name] = (off, vals[:, 0].astype(_SCALAR_COLUMN[typ]))
        else:
            out[name] = (off, vals.astype(_NP[typ]))
    for name, off in lay.times:
        block = np.ascontiguousarray(payload[:, off:off + 8])
        sec = block[:, :4].copy().view(np.dtype(order + "i4"))[:, 0].astype(np.int64)
        nsec = block[:, 4:].copy().view(np.dtype(order + "u4"))[:, 0].astype(np.int64)
        out[name] = (off, sec * 1_000_000_000 + nsec)
    for name, start in lay.constants:
        value = decoded
        for part in name.split("."):
            value = getattr(value, part)
        col = np.empty(n, dtype=object)
        for i in range(n):
            col[i] = list(value) if isinstance(value, list) else value
        out[name] = (start, col)
    return {k: v for k, (_pos, v) in sorted(out.items(), key=lambda kv: kv[1][0])}


# ---- type-specific columns -----------------------------------------------------------------
def _joint_state(n: int, fields: dict[str, np.ndarray]) -> None:
    names = fields.get("name")
    names0 = list(names[0]) if names is not None and n else []
    same_names = names is not None and all(list(r) == names0 for r in names)
    for part in ("position", "velocity", "effort"):
        col = fields.get(part)
        if col is None or col.dtype == object:  # ragged: some messages carry fewer values
            continue
        if same_names and col.ndim == 2 and col.shape[1] == len(names0):
            for j, jn in enumerate(names0):
                fields[f"{part}.{jn}"] = col[:, j]


def _multi_array_labels(n: int, fields: dict[str, np.ndarray]) -> None:
    data, dims = fields.get("data"), fields.get("layout.dim")
    if not n or data is None or data.dtype == object or data.ndim != 2 or dims is None:
        return
    labels = {(d[0].label if len(d) else "") for d in dims}
    if len(labels) != 1:
        return
    label = labels.pop()
    names = [s.strip() for s in label.split(",")] if label else []
    if names and len(names) == data.shape[1] and len(set(names)) == len(names):
        for j, name in enumerate(names):
            fields.setdefault(name, data[:, j])


def _diagnostic_status_rows(statuses: list[Any]) -> dict[str, np.ndarray]:
    keys: list[str] = []
    for s in statuses:
        for kv in s.values:
            if kv.key not in keys:
                keys.append(kv.key)
    out: dict[str, np.ndarray] = {
        "level": np.asarray([int(s.level) for s in statuses], dtype=np.int64),
        "name": _stack([s.name for s in statuses]),
        "message": _stack([s.message for s in statuses]),
        "hardware_id": _stack([s.hardware_id for s in statuses]),
    }
    for k in keys:
        out[f"values.{k}"] = _stack([next((kv.value for kv in s.values if kv.key == k), "") for s in statuses])
    return out


def _contract_aliases(topic: str, fields: dict[str, np.ndarray]) -> None:
    def alias(new: str, old: str) -> None:
        if old in fields:
            fields[new] = fields[old]

    # The contract's names are relative: /jlo/state, /left/jlo/state ... all get the aliases.
    def _is(name: str) -> bool:
        return contract.in_namespace(topic, name)

    if _is(contract.STATE):
        names = ("theta_m_rad", "theta_e_rad", "dtheta_m_rad_s", "dtheta_e_rad_s", "tau_m_nm", "tau_s_nm")
        src = ("position.motor", "position.ankle", "velocity.motor", "velocity.ankle", "effort.motor", "effort.ankle")
        if all(s in fields for s in src):
            for n, s in zip(names, src, strict=True):
                alias(n, s)
            fields["measurement"] = np.column_stack([fields[s] for s in src])
    elif _is(contract.COMMAND):
        alias("motor_velocity_command_rad_s", "velocity.motor")
    elif _is(contract.REFERENCE):
        alias("tau_des_nm", "position.spring_torque")
        alias("dtau_des_nm_s", "velocity.spring_torque")
        if "tau_des_nm" in fields and "dtau_des_nm_s" in fields:
            fields["reference"] = np.column_stack([fields["tau_des_nm"], fields["dtau_des_nm_s"]])
    elif _is(contract.GAIT_PHASE):
        alias("phase", "x")
        alias("stride", "y")
        alias("stride_period_s", "z")


def build_topic_arrays(topic: str, msgtype: str, log_time_ns: np.ndarray, datas: list[bytes], store: Any, *,
                       fast: bool = True):
    """:class:`~.reader.TopicArrays` of one topic from its raw CDR messages (log-time order)."""
    from .reader import TopicArrays

    n = len(datas)
    if msgtype == "diagnostic_msgs/msg/DiagnosticArray":
        rows, index, stamps, times = [], [], [], []
        for i, d in enumerate(datas):
            m = decode_cdr(store, d, msgtype)
            for s in m.status:
                rows.append(s)
                index.append(i)
                stamps.append(_time_ns(m.header.stamp))
                times.append(int(log_time_ns[i]))
        fields = _diagnostic_status_rows(rows)
        fields["message_index"] = np.asarray(index, dtype=np.int64)
        return TopicArrays(topic, msgtype, np.asarray(times, np.int64), np.asarray(stamps, np.int64), fields)
    if msgtype == "diagnostic_msgs/msg/DiagnosticStatus":
        fields = _diagnostic_status_rows([decode_cdr(store, d, msgtype) for d in datas])
    else:
        cols = fixed_layout_columns(store, msgtype, datas) if fast else None
        fields = cols if cols is not None else decoded_columns([decode_cdr(store, d, msgtype) for d in datas])

    stamp_ns: np.ndarray | None = None
    if msgtype == "rosgraph_msgs/msg/Clock":
        stamp_ns = fields.get("clock")
        if stamp_ns is not None:
            fields["clock_ns"] = stamp_ns
    elif msgtype == "std_msgs/msg/Header":
        stamp_ns = fields.get("stamp")
    elif "header.stamp" in fields and store.fielddefs[msgtype][1] and \
            store.fielddefs[msgtype][1][0][1] == (Nodetype.NAME, "std_msgs/msg/Header"):
        stamp_ns = fields["header.stamp"]

    if msgtype == "sensor_msgs/msg/JointState":
        _joint_state(n, fields)
    elif msgtype.startswith("std_msgs/msg/") and msgtype.endswith("MultiArray"):
        _multi_array_labels(n, fields)
    elif msgtype == "geometry_msgs/msg/Vector3Stamped":
        for a in ("x", "y", "z"):
            if f"vector.{a}" in fields:
                fields[a] = fields[f"vector.{a}"]
    _contract_aliases(topic, fields)
    if n == 0 and stamp_ns is None and msgtype in store.fielddefs:
        first = store.fielddefs[msgtype][1]
        if first and first[0][1] == (Nodetype.NAME, "std_msgs/msg/Header"):
            stamp_ns = np.zeros(0, np.int64)
    return TopicArrays(topic, msgtype, log_time_ns, None if stamp_ns is None else np.asarray(stamp_ns, np.int64),
                       fields)
