"""Message <-> numpy helpers for the topics of :mod:`jlo_msgs_py.topics`.

Stamps are integer nanoseconds everywhere in the stack (``stamp_ns``); these helpers are the
only place that splits them into ``sec``/``nanosec``. Values are copied as float64, so a round
trip through a message is exact.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from . import topics


class ContractError(ValueError):
    """A message does not follow the topic contract (names, lengths, finite values)."""


def time_from_ns(stamp_ns: int) -> Time:
    return Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def ns_from_time(t: Any) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


@dataclass(frozen=True)
class State:
    """/jlo/state as numbers: the measurement vector a controller sees."""

    stamp_ns: int
    theta_m_rad: float
    theta_e_rad: float
    dtheta_m_rad_s: float
    dtheta_e_rad_s: float
    tau_m_nm: float
    tau_s_nm: float

    def as_array(self) -> np.ndarray:
        """[theta_m, theta_e, dtheta_m, dtheta_e, tau_m, tau_s] (the controller law's layout)."""
        return np.array([self.theta_m_rad, self.theta_e_rad, self.dtheta_m_rad_s, self.dtheta_e_rad_s,
                         self.tau_m_nm, self.tau_s_nm])

    @staticmethod
    def from_array(stamp_ns: int, m: np.ndarray) -> State:
        return State(stamp_ns, float(m[0]), float(m[1]), float(m[2]), float(m[3]), float(m[4]), float(m[5]))


def state_to_msg(stamp_ns: int, measurement: np.ndarray, msg: JointState | None = None) -> JointState:
    """Fill a /jlo/state JointState from the measurement vector (see :class:`State`)."""
    m = measurement
    if msg is None:
        msg = JointState()
        msg.name = list(topics.STATE_JOINT_NAMES)
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.position = [float(m[0]), float(m[1])]
    msg.velocity = [float(m[2]), float(m[3])]
    msg.effort = [float(m[4]), float(m[5])]
    return msg


def state_from_msg(msg: JointState) -> State:
    if list(msg.name) != list(topics.STATE_JOINT_NAMES) or len(msg.position) != 2 or \
            len(msg.velocity) != 2 or len(msg.effort) != 2:
        raise ContractError(f"{topics.STATE} must carry names {list(topics.STATE_JOINT_NAMES)} with 2 "
                            f"positions, velocities and efforts; got names {list(msg.name)}")
    return State(ns_from_time(msg.header.stamp), msg.position[0], msg.position[1], msg.velocity[0],
                 msg.velocity[1], msg.effort[0], msg.effort[1])


def command_to_msg(stamp_ns: int, velocity_rad_s: float, source: str = "") -> JointState:
    """/jlo/command; ``source`` (header.frame_id) names the sender, so that the plant's drive can
    tell a duplicate (same source) from a second controller (another source) for the same cycle."""
    msg = JointState()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = source
    msg.name = list(topics.COMMAND_JOINT_NAMES)
    msg.velocity = [float(velocity_rad_s)]
    return msg


def command_from_msg(msg: JointState) -> tuple[int, float]:
    """(stamp_ns, desired motor velocity rad/s). Raises ContractError on a malformed command.

    A NaN/inf value is *returned* (not raised): the drive decides what a non-finite command does.
    """
    _check_command(list(msg.name), len(msg.velocity))
    return ns_from_time(msg.header.stamp), float(msg.velocity[0])


def _check_command(names: list[str], n_velocities: int) -> None:
    """The one rule for a well-formed /jlo/command, whichever way it was read: the names are
    exactly ``COMMAND_JOINT_NAMES`` (an empty list names no joint, so it is as malformed as
    ``[ankle]``) and there is exactly one velocity."""
    if n_velocities != 1 or names != list(topics.COMMAND_JOINT_NAMES):
        raise ContractError(f"{topics.COMMAND} must carry name {list(topics.COMMAND_JOINT_NAMES)} and "
                            f"exactly one velocity; got names {names} and {n_velocities} velocities")


def reference_to_msg(stamp_ns: int, tau_des_nm: float, dtau_des_nm_s: float) -> JointState:
    msg = JointState()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.name = list(topics.REFERENCE_JOINT_NAMES)
    msg.position = [float(tau_des_nm)]
    msg.velocity = [float(dtau_des_nm_s)]
    return msg


def reference_from_msg(msg: JointState) -> tuple[int, np.ndarray]:
    """(stamp_ns, [tau_des Nm, dtau_des/dt Nm/s])."""
    if len(msg.position) != 1 or len(msg.velocity) != 1:
        raise ContractError(f"{topics.REFERENCE} must carry one position (tau_des) and one velocity")
    return ns_from_time(msg.header.stamp), np.array([msg.position[0], msg.velocity[0]])


def gait_to_msg(stamp_ns: int, phase: float, stride: int, stride_period_s: float) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.vector.x = float(phase)
    msg.vector.y = float(stride)
    msg.vector.z = float(stride_period_s)
    return msg


def gait_from_msg(msg: Vector3Stamped) -> tuple[int, float, int]:
    """(stamp_ns, phase [0, 1), stride index)."""
    return ns_from_time(msg.header.stamp), float(msg.vector.x), int(msg.vector.y)


def clock_msg(stamp_ns: int) -> Clock:
    return Clock(clock=time_from_ns(stamp_ns))


def internals_to_msg(values: np.ndarray, msg: Float64MultiArray | None = None) -> Float64MultiArray:
    if msg is None:
        msg = Float64MultiArray()
        dim = MultiArrayDimension(label=",".join(topics.INTERNALS_FIELDS),
                                  size=len(topics.INTERNALS_FIELDS), stride=len(topics.INTERNALS_FIELDS))
        msg.layout.dim = [dim]
    msg.data = [float(v) for v in values]
    return msg


def internals_from_msg(msg: Float64MultiArray) -> dict[str, float]:
    names = msg.layout.dim[0].label.split(",") if msg.layout.dim else list(topics.INTERNALS_FIELDS)
    # strict=False: a publisher may send more values than it labels; the labelled ones count.
    return dict(zip(names, (float(v) for v in msg.data), strict=False))


# ---- /jlo/command straight from its serialized bytes -----------------------------
# The plant takes commands as CDR bytes with the publisher's GID (jlo_msgs_py.endpoint); rclpy's
# deserialize_message costs ~100 us per call on the loaded 2-core machine, reading the three
# fields from the bytes a few microseconds. Plain little-endian CDR (what Fast DDS writes);
# anything else goes through rclpy.
_CDR_U32 = struct.Struct("<I")
_CDR_STAMP = struct.Struct("<iI")
_CDR_F64 = struct.Struct("<d")


def _cdr_align(off: int, n: int) -> int:
    return 4 + ((off - 4 + n - 1) & ~(n - 1))  # alignment counts from the end of the 4-byte header


def command_from_cdr(raw: bytes) -> tuple[int, float, str]:
    """(stamp_ns, desired motor velocity rad/s, header.frame_id) of a serialized /jlo/command, with
    :func:`command_from_msg`'s checks. Raises ContractError on a malformed command."""
    if not (len(raw) >= 16 and raw[0] == 0 and raw[1] == 1):
        from rclpy.serialization import deserialize_message

        try:
            msg = deserialize_message(raw, JointState)
        except Exception as exc:  # noqa: BLE001 - not a JointState at all
            raise ContractError(f"{topics.COMMAND}: not a sensor_msgs/JointState ({exc})") from None
        stamp, value = command_from_msg(msg)
        return stamp, value, msg.header.frame_id
    try:
        sec, nanosec = _CDR_STAMP.unpack_from(raw, 4)
        (n,) = _CDR_U32.unpack_from(raw, 12)
        frame = raw[16:16 + n - 1].decode("utf-8", "replace") if n else ""
        off = _cdr_align(16 + n, 4)
        (count,) = _CDR_U32.unpack_from(raw, off)
        off += 4
        names = []
        for _ in range(count):
            off = _cdr_align(off, 4)
            (n,) = _CDR_U32.unpack_from(raw, off)
            names.append(raw[off + 4:off + 4 + n - 1].decode("utf-8", "replace"))
            off += 4 + n
        off = _cdr_align(off, 4)
        (n_pos,) = _CDR_U32.unpack_from(raw, off)
        off += 4
        if n_pos:
            off = _cdr_align(off, 8) + 8 * n_pos
        off = _cdr_align(off, 4)
        (n_vel,) = _CDR_U32.unpack_from(raw, off)
        off += 4
        value = _CDR_F64.unpack_from(raw, _cdr_align(off, 8))[0] if n_vel == 1 else math.nan
    except (struct.error, IndexError) as exc:
        raise ContractError(f"{topics.COMMAND}: truncated message ({exc})") from None
    _check_command(names, n_vel)
    return sec * 1_000_000_000 + nanosec, value, frame
