"""Topic contract of the JLO stack: names, QoS, message <-> numpy helpers, parameter loading, bag I/O
and the ros2 front."""

from .dds_profile import apply as _apply_dds_profile

_apply_dds_profile()  # the stack's Fast DDS profile, before any rclpy participant exists (dds_profile)
