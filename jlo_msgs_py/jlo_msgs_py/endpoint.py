"""A subscription that hands every message over together with the GID of the publisher that sent it.

Why: the drive and the controller manager must tell command *sources* apart. A name in
the message (``header.frame_id``) can be copied by any process -- two controllers started under
the same name look like one. The publishing endpoint's GID (``rmw_message_info_t.publisher_gid``,
set by the middleware on the receiving side from the writer's GUID) cannot: every publisher has
its own, and the same one that ``Node.get_publishers_info_by_topic`` reports as ``endpoint_gid``.

rclpy 7.1.6 does not pass it on: its message-info dict holds the two timestamps and the two
sequence numbers only (and the EventsExecutor raises ``SystemError`` for a callback that asks
for message info at all). So this module takes the messages itself, through rcl's C API
(``ctypes`` on the librcl that rclpy has loaded). The subscription is created with rclpy's own
binding on the given node, so the ROS graph shows it like any other, and wrapped in a
:class:`rclpy.waitable.Waitable` that the node's executor (the EventsExecutor, or rclpy's Python
executors) watches like a subscription; when it is ready, ``take_data`` takes every waiting
message with ``rcl_take_serialized_message`` (CDR bytes and the message info, GID included) and
calls ``callback(cdr_bytes, gid)`` for each, in the executor's thread.

Cost: ``bench/bench_ros.py --gid`` measures the lock-step loop with it against the plain
subscription, side by side (docs/plant_node.md).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from collections.abc import Callable
from typing import Any

from rclpy.waitable import NumberOfEntities, Waitable

_RCL_RET_OK = 0
_RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
_GID_SIZE = 16  # RMW_GID_STORAGE_SIZE (rmw/types.h, Jazzy)


class _Gid(ctypes.Structure):
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * _GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool)]


class _Allocator(ctypes.Structure):  # rcutils_allocator_t
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p),
                ("reallocate", ctypes.c_void_p), ("zero_allocate", ctypes.c_void_p),
                ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t = rmw_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


def _loaded_library(stem: str) -> str:
    """Path of the shared library ``lib<stem>.so`` this process has already loaded (rclpy's)."""
    with open(f"/proc/{os.getpid()}/maps") as maps:
        for line in maps:
            path = line.rsplit(None, 1)[-1]
            if os.path.basename(path).startswith(f"lib{stem}.so"):
                return path
    found = ctypes.util.find_library(stem)
    if found is None:
        raise OSError(f"lib{stem}.so is not loaded and not found")
    return found


_LIBS: dict[str, Any] = {}


def _libs() -> tuple[Any, Any]:
    if not _LIBS:
        import rclpy.impl.implementation_singleton  # noqa: F401 - loads librcl and friends

        rcl = ctypes.CDLL(_loaded_library("rcl"))
        rcutils = ctypes.CDLL(_loaded_library("rcutils"))
        rcl.rcl_take_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array),
                                                    ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        rcl.rcl_take_serialized_message.restype = ctypes.c_int32
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_init.restype = ctypes.c_int32
        rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
        rcutils.rcutils_uint8_array_fini.restype = ctypes.c_int32
        _LIBS["rcl"], _LIBS["rcutils"] = rcl, rcutils
    return _LIBS["rcl"], _LIBS["rcutils"]


def gid_bytes(endpoint_gid: Any) -> bytes:
    """A ``TopicEndpointInfo.endpoint_gid`` (list of ints) as the bytes :class:`GidSubscription` hands over."""
    return bytes(bytearray(endpoint_gid)[:_GID_SIZE])


class GidSubscription:
    """Subscribe ``topic`` on ``node``; ``callback(cdr: bytes, gid: bytes)`` runs in the executor
    of ``node`` for every message (see the module docstring). :meth:`destroy` before the node."""

    def __init__(self, node: Any, msg_type: Any, topic: str, qos: Any,
                 callback: Callable[[bytes, bytes], None]) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.type_support import check_is_valid_msg_type

        check_is_valid_msg_type(msg_type)
        self._rcl, self._rcutils = _libs()
        self.callback = callback
        self.topic = topic
        self.taken = 0
        self._node = node
        self._buf = _Uint8Array()
        self._info = _MessageInfo()
        alloc = self._rcutils.rcutils_get_default_allocator()
        if self._rcutils.rcutils_uint8_array_init(ctypes.byref(self._buf), 1024, ctypes.byref(alloc)) != 0:
            raise MemoryError("rcutils_uint8_array_init failed")
        with node.handle:
            self._impl = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())
        self._ptr = ctypes.c_void_p(self._impl.pointer)
        self._waitable = _Waitable(self, node.default_callback_group)
        node.add_waitable(self._waitable)

    def get_publisher_count(self) -> int:
        with self._impl:
            return int(self._impl.get_publisher_count())

    def take(self) -> tuple[bytes, bytes] | None:
        """One waiting message as (CDR bytes, publisher GID), or None."""
        if self._impl is None:
            return None
        buf, info = self._buf, self._info
        with self._impl:
            ret = self._rcl.rcl_take_serialized_message(self._ptr, ctypes.byref(buf), ctypes.byref(info), None)
        if ret == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != _RCL_RET_OK:
            raise RuntimeError(f"rcl_take_serialized_message on {self.topic} failed ({ret})")
        self.taken += 1
        return ctypes.string_at(buf.buffer, buf.buffer_length), bytes(info.publisher_gid.data)

    def destroy(self) -> None:
        """Stop delivering and free the subscription. The executor drops the waitable on its next
        wake-up; the rcl subscription goes once the executor no longer holds it (``__exit__``)."""
        if self._impl is None:
            return
        self._impl = None  # take() returns None from now on
        try:
            self._node.remove_waitable(self._waitable)
        except Exception:  # noqa: BLE001 - the node is going away anyway
            pass
        self._waitable.release()


class _Waitable(Waitable):  # type: ignore[misc]
    """The executor's view of a :class:`GidSubscription`: one subscription in the wait set.

    It owns the rcl subscription: the executor enters it while it watches it, and the
    subscription (and the take buffer) is freed only once nobody does any more and the owner
    asked for it (:meth:`release`), since the EventsExecutor clears its callback on a removed
    waitable later, from its own loop."""

    def __init__(self, owner: GidSubscription, callback_group: Any) -> None:
        super().__init__(callback_group)
        self.owner = owner
        self.impl = owner._impl
        self._index: int | None = None
        self._users = 0
        self._released = False

    def __enter__(self) -> None:
        if self.impl is None:
            from rclpy.exceptions import InvalidHandle

            raise InvalidHandle("the subscription was destroyed")
        self._users += 1
        self.impl.__enter__()

    def __exit__(self, t: Any, v: Any, tb: Any) -> None:
        if self.impl is not None and self._users > 0:
            self.impl.__exit__(t, v, tb)
            self._users -= 1
            self._free_if_unused()

    def release(self) -> None:
        self._released = True
        self._free_if_unused()

    def _free_if_unused(self) -> None:
        if self._released and self._users == 0 and self.impl is not None:
            impl, self.impl = self.impl, None
            impl.destroy_when_not_in_use()
            self.owner._rcutils.rcutils_uint8_array_fini(ctypes.byref(self.owner._buf))

    def get_num_entities(self) -> NumberOfEntities:
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set: Any) -> None:
        if self.impl is not None:
            self._index = wait_set.add_subscription(self.impl)

    def is_ready(self, wait_set: Any) -> bool:
        return self._index is not None and bool(wait_set.is_ready("subscription", self._index))

    def take_data(self) -> None:
        # The callbacks run here, in the executor's "ready" handling, rather than in execute():
        # the EventsExecutor runs execute() as a Task one event later, which doubled the cost and
        # the latency of every message.
        take, callback = self.owner.take, self.owner.callback
        while (item := take()) is not None:
            callback(item[0], item[1])

    async def execute(self, taken_data: None) -> None:
        return None
