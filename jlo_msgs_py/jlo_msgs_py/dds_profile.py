"""The stack's Fast DDS profile (``fastdds_profiles.xml`` beside this module): a 1.5 s participant
lease, so a dead observer (a SIGKILLed recorder) is dropped within ~1.6 s instead of Fast DDS's 20 s
and cannot hold a lock-step loop's keep-all writers hostage; and a 5 ms NACK suppression for every
data writer, so a reliable writer does not wake its participant's event thread once per sample.

:func:`apply` points ``FASTRTPS_DEFAULT_PROFILES_FILE`` at it unless the variable is set (a user's
own profile file wins: copy the participant section into it). The package's ``__init__`` calls it,
so every process that imports jlo_msgs_py -- each node, the recorder, the player, the launch front
and the processes it starts, the tests -- has it before rclpy creates its participant (Fast DDS reads
the file then), and child processes inherit it. Never imports rclpy."""

from __future__ import annotations

import os
from pathlib import Path

PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")
ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
LEASE_S = 1.5  # the participant lease in PROFILES_FILE (for messages)


def apply() -> str:
    """Set ``FASTRTPS_DEFAULT_PROFILES_FILE`` to the stack's profile unless it is set; the file in use."""
    return os.environ.setdefault(ENV, str(PROFILES_FILE))
