"""ros2topic's ``--qos-*`` options and rules (Jazzy): a preset profile (``--qos-profile``) with
per-policy overrides; a subscriber given none of them matches the publishers it finds (reliable
only if all are, transient local only if all are), except on the contract's keep-all per-cycle
topics, which it reads best effort (:func:`subscription_qos`)."""

from __future__ import annotations

import argparse
from typing import Any

_OVERRIDES = ("qos_reliability", "qos_durability", "qos_depth", "qos_history", "qos_liveliness",
              "qos_liveliness_lease_duration_seconds")


def add_qos_arguments(p: argparse.ArgumentParser, what: str, default_profile: str) -> None:
    from rclpy.qos import (
        QoSDurabilityPolicy,
        QoSHistoryPolicy,
        QoSLivelinessPolicy,
        QoSPresetProfiles,
        QoSReliabilityPolicy,
    )

    p.add_argument("--qos-profile", choices=QoSPresetProfiles.short_keys(), default=default_profile,
                   help=f"quality of service preset profile to {what} with (default: {default_profile})")
    p.add_argument("--qos-depth", metavar="N", type=int, help="queue size (overrides the profile's)")
    p.add_argument("--qos-history", choices=QoSHistoryPolicy.short_keys(), help="history (overrides the profile's)")
    p.add_argument("--qos-reliability", choices=QoSReliabilityPolicy.short_keys(),
                   help="reliability (overrides the profile's; subscribers: default matches the publishers)")
    p.add_argument("--qos-durability", choices=QoSDurabilityPolicy.short_keys(),
                   help="durability (overrides the profile's; subscribers: default matches the publishers)")
    p.add_argument("--qos-liveliness", choices=QoSLivelinessPolicy.short_keys(), help="liveliness")
    p.add_argument("--qos-liveliness-lease-duration-seconds", type=float, help="liveliness lease duration [s]")


def profile_from_args(args: argparse.Namespace) -> Any:
    """The preset profile with the given overrides (ros2topic's profile_configure_short_keys)."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        QoSDurabilityPolicy,
        QoSHistoryPolicy,
        QoSLivelinessPolicy,
        QoSPresetProfiles,
        QoSReliabilityPolicy,
    )

    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    if args.qos_reliability:
        profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_durability:
        profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_history:
        profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_liveliness:
        profile.liveliness = QoSLivelinessPolicy.get_from_short_key(args.qos_liveliness)
    lease = args.qos_liveliness_lease_duration_seconds
    if lease is not None and lease >= 0:
        profile.liveliness_lease_duration = Duration(seconds=lease)
    if args.qos_depth is not None and args.qos_depth >= 0:
        profile.depth = args.qos_depth
    elif profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 0:
        profile.depth = 1
    return profile


def keep_all_per_cycle(topic: str) -> bool:
    """True if the absolute ``topic`` is one of the contract's per-cycle topics with keep-all writers
    (in lock-step or always: ``jlo/state``, ``jlo/command`` ...), in any namespace."""
    from jlo_msgs_py import topics

    return any(t.qos.history in ("keep_all", "keep_all_lockstep") and topics.in_namespace(topic, t.name)
               for t in topics.TOPICS)


def subscription_qos(node: Any, topic: str, args: argparse.Namespace) -> Any:
    """The profile ``ros2 topic echo|hz`` subscribes with (ros2topic's choose_qos), but best effort
    on a keep-all per-cycle topic of the contract when no ``--qos-*`` option says otherwise: as
    ros2topic chooses it there (reliable keep-last 5), ``echo`` held a lock-step run for good once
    it had been stopped (Ctrl-Z) for a second while the loop ran (Fast DDS 2.14: see
    ``topics.CYCLE_SUB_QOS``; bench/bench_stalled_stack.py ``echo``). Best effort, as the Foxglove
    bridge reads them, never holds the loop; it may skip samples when the reader falls behind."""
    from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy

    if any(getattr(args, k) is not None for k in _OVERRIDES):
        return profile_from_args(args)
    profile = profile_from_args(args)
    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        return profile
    reliable = (all(i.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for i in infos)
                and not keep_all_per_cycle(topic))
    profile.reliability = QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT
    latched = all(i.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL if latched else QoSDurabilityPolicy.VOLATILE
    return profile
