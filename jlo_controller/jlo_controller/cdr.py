"""Fast paths for the per-cycle messages: read and write serialized sensor_msgs/JointState (CDR).

A controller node handles /jlo/state, /jlo/reference and /jlo/command every control cycle. rclpy's
conversion of a JointState to and from a Python object costs ~20 us each way here; reading the
few numbers straight from the serialized bytes (a ``raw=True`` subscription) and publishing a
pre-serialized command whose stamp and value are patched in place costs a few microseconds. The
values are the same float64 bits either way, so nothing changes numerically.

Layout (OMG CDR, XCDR1 as Fast DDS writes it; offsets after the 4-byte encapsulation header,
alignment relative to that point): Header {stamp {int32 sec, uint32 nanosec}, string frame_id},
sequence<string> name, sequence<double> position, velocity, effort. Anything unexpected (big
endian, another encapsulation) falls back to rclpy's own deserialization.

Why hand-written rather than a library (kept on purpose): rclpy's and rosbags' CDR
(de)serializers build a Python message object per call; ``bench/bench_cdr.py`` measures
``decode_joint_state`` 4.8-5.7x faster than rclpy's ``deserialize_message`` side by side (on the
2-core loaded machine), and the controllers do this every 1 ms cycle.
"""

from __future__ import annotations

import struct
from typing import Any

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_F64 = struct.Struct("<d")
_BASE = 4  # CDR alignment is counted from the end of the encapsulation header


def _align(off: int, n: int) -> int:
    return _BASE + ((off - _BASE + n - 1) & ~(n - 1))


def is_plain_cdr_le(raw: bytes) -> bool:
    """Plain little-endian CDR (encapsulation 0x0001), the layout this module reads."""
    return len(raw) >= 16 and raw[0] == 0 and raw[1] == 1


def stamp_ns(raw: bytes) -> int:
    """header.stamp of any serialized message that starts with a std_msgs/Header."""
    sec, nanosec = _STAMP.unpack_from(raw, _BASE)
    return sec * 1_000_000_000 + nanosec


def frame_id(raw: bytes) -> str:
    (n,) = _U32.unpack_from(raw, _BASE + 8)
    return raw[_BASE + 12:_BASE + 12 + n - 1].decode("utf-8", "replace") if n else ""


def joint_state_arrays(raw: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(stamp_ns, position, velocity, effort) of a serialized JointState (little-endian CDR)."""
    sec, nanosec = _STAMP.unpack_from(raw, _BASE)
    (n,) = _U32.unpack_from(raw, _BASE + 8)
    off = _align(_BASE + 12 + n, 4)
    (count,) = _U32.unpack_from(raw, off)
    off += 4
    for _ in range(count):  # the joint names
        off = _align(off, 4)
        (n,) = _U32.unpack_from(raw, off)
        off += 4 + n
    out = []
    for _ in range(3):
        off = _align(off, 4)
        (count,) = _U32.unpack_from(raw, off)
        off += 4
        if count:
            off = _align(off, 8)
            out.append(struct.unpack_from(f"<{count}d", raw, off))
            off += 8 * count
        else:
            out.append(())
    return sec * 1_000_000_000 + nanosec, out[0], out[1], out[2]


def joint_state_size(raw: bytes) -> int:
    """Bytes of a serialized JointState up to the end of its last field (little-endian CDR).

    ``rclpy.serialization.serialize_message`` returns a buffer with up to 8 bytes after that
    (uninitialised memory, different in every process); rosbags' reader refuses messages with
    more than 3 such bytes, so the templates below are cut to this size (what ``publish()`` of
    a message object puts on the wire)."""
    (n,) = _U32.unpack_from(raw, _BASE + 8)
    off = _align(_BASE + 12 + n, 4)
    (count,) = _U32.unpack_from(raw, off)
    off += 4
    for _ in range(count):
        off = _align(off, 4)
        (n,) = _U32.unpack_from(raw, off)
        off += 4 + n
    for _ in range(3):
        off = _align(off, 4)
        (count,) = _U32.unpack_from(raw, off)
        off += 4
        if count:
            off = _align(off, 8) + 8 * count
    return off


def decode_joint_state(raw: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """As :func:`joint_state_arrays`, with rclpy's deserialization for any other encoding."""
    if is_plain_cdr_le(raw):
        try:
            return joint_state_arrays(raw)
        except struct.error:
            pass
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    msg = deserialize_message(raw, JointState)
    st = msg.header.stamp
    return (st.sec * 1_000_000_000 + st.nanosec, tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))


class CommandWriter:
    """A serialized /jlo/command (JointState name [motor], one velocity) patched per cycle."""

    def __init__(self, source: str) -> None:
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import topics

        msg = JointState()
        msg.header.frame_id = source
        msg.name = list(topics.COMMAND_JOINT_NAMES)
        msg.velocity = [0.0]
        raw = bytes(serialize_message(msg))
        if not is_plain_cdr_le(raw):
            raise ValueError("unexpected CDR encoding of JointState")
        self.buffer = bytearray(raw[:joint_state_size(raw)])
        # Find the velocity value: it is the only 8-byte field that reads back as the marker.
        msg.velocity = [1.2345678901234567e-300]
        marked = serialize_message(msg)
        marker = _F64.pack(1.2345678901234567e-300)
        self._value_at = bytes(marked).index(marker)

    def serialize(self, stamp: int, value: float) -> bytes:
        b = self.buffer
        _STAMP.pack_into(b, _BASE, stamp // 1_000_000_000, stamp % 1_000_000_000)
        _F64.pack_into(b, self._value_at, value)
        return bytes(b)


class ReferenceWriter:
    """A serialized /jlo/reference (JointState name [spring_torque], position [tau], velocity [dtau])."""

    _MARK_P = 1.2345678901234567e-300
    _MARK_V = 7.654321098765432e-300

    def __init__(self) -> None:
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import JointState

        from jlo_msgs_py import topics

        msg = JointState()
        msg.name = list(topics.REFERENCE_JOINT_NAMES)
        msg.position = [self._MARK_P]
        msg.velocity = [self._MARK_V]
        raw = bytes(serialize_message(msg))
        if not is_plain_cdr_le(raw):
            raise ValueError("unexpected CDR encoding of JointState")
        self.buffer = bytearray(raw[:joint_state_size(raw)])
        self._tau_at = raw.index(_F64.pack(self._MARK_P))
        self._dtau_at = raw.index(_F64.pack(self._MARK_V))

    def serialize(self, stamp: int, tau: float, dtau: float) -> bytes:
        b = self.buffer
        _STAMP.pack_into(b, _BASE, stamp // 1_000_000_000, stamp % 1_000_000_000)
        _F64.pack_into(b, self._tau_at, tau)
        _F64.pack_into(b, self._dtau_at, dtau)
        return bytes(b)


def as_message(raw: bytes, msg_type: Any) -> Any:
    from rclpy.serialization import deserialize_message

    return deserialize_message(raw, msg_type)
