"""/jlo/reference/horizon as serialized std_msgs/Float64MultiArray, both ways.

The reference node publishes H doubles every cycle; building a Float64MultiArray in Python and
letting rclpy convert it costs far more than patching a pre-serialized template (the approach of
:mod:`.cdr`). Layout (plain little-endian CDR, alignment counted after the 4-byte encapsulation
header): layout {sequence<MultiArrayDimension {string label, uint32 size, uint32 stride}> dim,
uint32 data_offset}, sequence<double> data. The label is ``stamp_ns=<20 digits>`` (fixed width, so
the template's layout never moves). Anything else falls back to rclpy's deserialization.
"""

from __future__ import annotations

import struct

import numpy as np

from .cdr import is_plain_cdr_le
from .core.preview import parse_horizon_label

_U32 = struct.Struct("<I")
_BASE = 4
LABEL_DIGITS = 20


def _align(off: int, n: int) -> int:
    return _BASE + ((off - _BASE + n - 1) & ~(n - 1))


def label_for(stamp_ns: int) -> str:
    return f"stamp_ns={int(stamp_ns):0{LABEL_DIGITS}d}"


class HorizonWriter:
    """Serialized horizon messages of ``n`` values: ``serialize(stamp_ns, values) -> bytes``."""

    _MARK = 1.2345678901234567e-300

    def __init__(self, n: int) -> None:
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension

        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=label_for(0), size=n, stride=n)]
        msg.data = [self._MARK] * n
        raw = bytes(serialize_message(msg))
        if not is_plain_cdr_le(raw):
            raise ValueError("unexpected CDR encoding of Float64MultiArray")
        self.n = n
        self.buffer = bytearray(raw)
        self._label_at = raw.index(label_for(0).encode()) + len("stamp_ns=")
        self._data_at = raw.index(struct.pack("<d", self._MARK)) if n else len(raw)

    def serialize(self, stamp_ns: int, values: np.ndarray) -> bytes:
        b = self.buffer
        b[self._label_at:self._label_at + LABEL_DIGITS] = f"{int(stamp_ns):0{LABEL_DIGITS}d}".encode()
        b[self._data_at:self._data_at + 8 * self.n] = np.ascontiguousarray(values, dtype="<f8").tobytes()
        return bytes(b)


def decode_horizon(raw: bytes) -> tuple[int | None, np.ndarray]:
    """(stamp_ns from layout.dim[0].label or None, data) of a serialized Float64MultiArray."""
    if not is_plain_cdr_le(raw):
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import Float64MultiArray

        msg = deserialize_message(raw, Float64MultiArray)
        stamp = parse_horizon_label(msg.layout.dim[0].label) if msg.layout.dim else None
        return stamp, np.asarray(msg.data, dtype=np.float64)
    off = _BASE
    (ndim,) = _U32.unpack_from(raw, off)
    off += 4
    label = ""
    for i in range(ndim):
        off = _align(off, 4)
        (n,) = _U32.unpack_from(raw, off)
        off += 4
        if i == 0:
            label = raw[off:off + max(0, n - 1)].decode("utf-8", "replace")
        off += n
        off = _align(off, 4) + 8  # size, stride
    off = _align(off, 4) + 4  # data_offset
    (count,) = _U32.unpack_from(raw, off)
    off += 4
    off = _align(off, 8)
    data = np.frombuffer(raw, dtype="<f8", count=count, offset=off).astype(np.float64)
    return parse_horizon_label(label), data
