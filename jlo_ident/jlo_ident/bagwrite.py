"""Write the bag of an offline run, message for message as the lock-step ROS stack records it.

An offline excitation (``jlo_sim.core.closed_loop.run_open_loop`` on an experiment of
:mod:`jlo_ident.core.excitation`) gives the same numbers as the ROS plant node in lock-step, so
its bag is what ``ros2 bag record`` of that run holds: /jlo/state stamped k, the /jlo/command
stamped k that answered it, /jlo/plant/internals and the experiment description. Written with the
bag library's writer (``jlo_msgs_py.bag.writer.BagWriter``, rosbag2 v9 MCAP); messages are
serialized with rosbags' Jazzy typestore once as a template and then patched per cycle (the
layout of a JointState with fixed names is fixed), which keeps a 10-minute bag to seconds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from jlo_msgs_py import topics

from .errors import BagError


def _template(store: Any, msg: Any, msgtype: str, markers: list[float]) -> tuple[np.ndarray, list[int]]:
    """CDR bytes of ``msg`` and the byte offsets of the float64 fields whose values are ``markers``."""
    raw = np.frombuffer(bytes(store.serialize_cdr(msg, msgtype)), dtype=np.uint8).copy()
    offsets = []
    for value in markers:
        pat = np.float64(value).tobytes()
        pos = bytes(raw).find(pat)
        if pos < 0:
            raise BagError(f"cannot locate a field in the {msgtype} template")
        offsets.append(pos)
    return raw, offsets


def _stamped(raw: np.ndarray, stamps_ns: np.ndarray, offsets: list[int], columns: list[np.ndarray]) -> np.ndarray:
    """(n, L) bytes: the template with the header stamp (bytes 4..12) and float64 fields set."""
    n = stamps_ns.size
    buf = np.tile(raw, (n, 1))
    sec = (stamps_ns // 1_000_000_000).astype("<i4")
    nsec = (stamps_ns % 1_000_000_000).astype("<u4")
    buf[:, 4:8] = sec.view(np.uint8).reshape(n, 4)
    buf[:, 8:12] = nsec.view(np.uint8).reshape(n, 4)
    for off, col in zip(offsets, columns, strict=True):
        buf[:, off:off + 8] = np.ascontiguousarray(col, dtype="<f8").view(np.uint8).reshape(n, 8)
    return buf


def write_run_bag(path: str | Path, outputs: np.ndarray, commands: np.ndarray, period_ns: int, *,
                  first_cycle: int = 0, marker: dict[str, Any] | list[dict[str, Any]] | None = None,
                  internals: bool = True, answered: np.ndarray | None = None) -> Path:
    """Write ``outputs[k]`` (kernel output rows, k = 0..n) and ``commands[k]`` (k = 0..n-1) as a bag.

    State k is logged at its stamp, its command 100 us later, the internals of cycle k with the
    state (the plant publishes them together). ``marker``: the experiment description(s), each
    logged at its first stamp; ``answered`` (bool per command): the cycles whose command is in the
    bag (default all; False: nobody answered, e.g. a free-running plant between experiments).
    """
    from jlo_msgs_py.atomic import atomic_dir
    from jlo_msgs_py.bag.typestore import jazzy_store
    from jlo_msgs_py.bag.writer import BagWriter, check_output_path
    from jlo_sim.core import kernel as K

    store = jazzy_store()
    T = store.types["builtin_interfaces/msg/Time"]
    H = store.types["std_msgs/msg/Header"]
    JS = store.types["sensor_msgs/msg/JointState"]
    MA = store.types["std_msgs/msg/Float64MultiArray"]
    ML = store.types["std_msgs/msg/MultiArrayLayout"]
    MD = store.types["std_msgs/msg/MultiArrayDimension"]
    S = store.types["std_msgs/msg/String"]
    js = "sensor_msgs/msg/JointState"
    mk = [1.0e-301 * (i + 1) for i in range(11)]
    hdr = H(stamp=T(sec=0, nanosec=0), frame_id="")
    st_raw, st_off = _template(store, JS(header=hdr, name=list(topics.STATE_JOINT_NAMES),
                                         position=np.array(mk[0:2]), velocity=np.array(mk[2:4]),
                                         effort=np.array(mk[4:6])), js, mk[:6])
    hdr_c = H(stamp=T(sec=0, nanosec=0), frame_id="jlo_ident_excite")
    cm_raw, cm_off = _template(store, JS(header=hdr_c, name=list(topics.COMMAND_JOINT_NAMES),
                                         position=np.zeros(0), velocity=np.array(mk[:1]), effort=np.zeros(0)),
                               js, mk[:1])
    n = int(commands.size)
    y = np.asarray(outputs)[: n + 1]
    stamps = (np.arange(n + 1, dtype=np.int64) + first_cycle) * int(period_ns)
    cols = [y[:, K.Y_THETA_M], y[:, K.Y_THETA_E], y[:, K.Y_DTHETA_M], y[:, K.Y_DTHETA_E], y[:, K.Y_TAU_M],
            y[:, K.Y_TAU_S]]
    states = _stamped(st_raw, stamps, st_off, cols)
    cmds = _stamped(cm_raw, stamps[:n], cm_off, [np.asarray(commands, dtype=float)])
    qos_cycle = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}]
    qos_latched = [{"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}]
    out = Path(path)
    check_output_path(out)
    # written under a temporary name and renamed when closed: an error or Ctrl-C halfway
    # leaves no bag, not an unclosed one
    with atomic_dir(out) as tmp, BagWriter(tmp) as w:
        i_state = w.add_topic(topics.STATE, js, offered_qos_profiles=qos_cycle)
        i_cmd = w.add_topic(topics.COMMAND, js, offered_qos_profiles=qos_cycle)
        i_int = -1
        ints = None
        if internals:
            i_int = w.add_topic(topics.PLANT_INTERNALS, "std_msgs/msg/Float64MultiArray",
                                offered_qos_profiles=qos_cycle)
            dim = MD(label=",".join(topics.INTERNALS_FIELDS), size=len(topics.INTERNALS_FIELDS),
                     stride=len(topics.INTERNALS_FIELDS))
            nf = len(topics.INTERNALS_FIELDS)
            im_raw, im_off = _template(store, MA(layout=ML(dim=[dim], data_offset=0), data=np.array(mk[:nf])),
                                       "std_msgs/msg/Float64MultiArray", mk[:nf])
            icols = [stamps // int(period_ns), np.concatenate(([0.0], commands)), y[:, K.Y_ACCEL], y[:, K.Y_CURRENT],
                     y[:, K.Y_TAU_M], y[:, K.Y_TAU_SM], y[:, K.Y_TAU_SE], y[:, K.Y_R], y[:, K.Y_FRICTION],
                     y[:, K.Y_PHASE], y[:, K.Y_FLAGS]]
            # the stamp patch of _stamped would hit data bytes: Float64MultiArray has no header
            ints = np.tile(im_raw, (n + 1, 1))
            for off, col in zip(im_off, icols, strict=True):
                ints[:, off:off + 8] = np.ascontiguousarray(col, dtype="<f8").view(np.uint8).reshape(n + 1, 8)
        marks = [] if marker is None else [marker] if isinstance(marker, dict) else list(marker)
        pending = sorted((int(m.get("first_stamp_ns", stamps[0])), json.dumps(m)) for m in marks)
        i_mark = -1
        if pending:
            i_mark = w.add_topic(topics.IDENT_EXPERIMENT, "std_msgs/msg/String", offered_qos_profiles=qos_latched)
        ans = np.ones(n, dtype=bool) if answered is None else np.asarray(answered, dtype=bool)
        if ans.shape != (n,):
            raise BagError(f"answered mask has shape {ans.shape}, expected ({n},)")
        for k in range(n + 1):
            t = int(stamps[k])
            while pending and pending[0][0] <= t:
                w.write(i_mark, t, bytes(store.serialize_cdr(S(data=pending.pop(0)[1]), "std_msgs/msg/String")))
            w.write(i_state, t, states[k].tobytes())
            if ints is not None:
                w.write(i_int, t + 1000, ints[k].tobytes())
            if k < n and ans[k]:
                w.write(i_cmd, t + 100_000, cmds[k].tobytes())
    return out


def experiment_marker(excitation: Any, first_cycle: int, period_ns: int) -> dict[str, Any]:
    """The /jlo/ident/experiment description of an excitation that starts at ``first_cycle``."""
    return {"experiment": excitation.experiment, "settings": dict(excitation.settings),
            "first_cycle": int(first_cycle), "first_stamp_ns": int(first_cycle) * int(period_ns),
            "control_period_ns": int(period_ns), "n_cycles": int(excitation.n_cycles),
            "plant_setup": excitation.plant_setup}
