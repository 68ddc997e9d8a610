"""Why the hand-written CDR paths stay: each against the library call it would be replaced by,
measured side by side on the same bytes.

    .venv/bin/python bench/bench_cdr.py [--messages 20000]

* per-cycle: ``jlo_controller.cdr.decode_joint_state`` (a controller's /jlo/state) vs rclpy's
  ``deserialize_message`` into a JointState;
* bags: ``jlo_msgs_py.bag.arrays.fixed_layout_columns`` (all messages of a topic as columns) vs
  rosbags' ``deserialize_cdr`` per message.
Prints microseconds per message and the ratio. A few seconds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=20000)
    n = ap.parse_args().messages
    from jlo_controller.cdr import decode_joint_state
    from jlo_msgs_py.bag.arrays import fixed_layout_columns
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import JointState

    store = get_typestore(Stores.ROS2_JAZZY)
    # exact CDR (rosbags' serializer: rclpy's leaves trailing bytes rosbags refuses)
    raws = [bytes(store.serialize_cdr(store.types["sensor_msgs/msg/JointState"](
        header=store.types["std_msgs/msg/Header"](stamp=store.types["builtin_interfaces/msg/Time"](
            sec=k // 1000, nanosec=(k % 1000) * 1_000_000), frame_id=""),
        name=["motor", "ankle"], position=np.array([0.1 * k, 0.2]), velocity=np.array([1.0, 2.0]),
        effort=np.array([0.5, float(k)])), "sensor_msgs/msg/JointState")) for k in range(n)]

    def timed(fn) -> float:
        t0 = time.perf_counter()
        fn()
        return (time.perf_counter() - t0) / n * 1e6

    ours = timed(lambda: [decode_joint_state(r) for r in raws])
    rclpy_us = timed(lambda: [deserialize_message(r, JointState) for r in raws])
    print(f"per message, /jlo/state in a controller: cdr.decode_joint_state {ours:.2f} us, "
          f"rclpy deserialize_message {rclpy_us:.2f} us, ratio {rclpy_us / ours:.1f}x")
    cols = timed(lambda: fixed_layout_columns(store, "sensor_msgs/msg/JointState", raws))
    rosbags_us = timed(lambda: [store.deserialize_cdr(r, "sensor_msgs/msg/JointState") for r in raws])
    print(f"per message, a bag topic to columns: fixed_layout_columns {cols:.3f} us, "
          f"rosbags deserialize_cdr {rosbags_us:.2f} us (objects only, no columns yet), "
          f"ratio {rosbags_us / cols:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
