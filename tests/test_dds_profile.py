"""The stack's Fast DDS profile (jlo_msgs_py/fastdds_profiles.xml) is well-formed XML with the
settings its comment gives reasons for. Fast DDS's own parser (tinyxml2) accepts a comment holding
``--``, which XML forbids; a standard parser (and any tool a user points at the file) does not."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from jlo_msgs_py import dds_profile

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _seconds(elem: ET.Element | None) -> float:
    assert elem is not None
    return int(elem.findtext("d:sec", "0", NS)) + int(elem.findtext("d:nanosec", "0", NS)) * 1e-9


def test_the_profile_is_well_formed_and_sets_the_lease_and_the_nack_suppression() -> None:
    root = ET.parse(dds_profile.PROFILES_FILE).getroot()  # raises on XML that is not well-formed
    participant = root.find("d:profiles/d:participant[@is_default_profile='true']", NS)
    writer = root.find("d:profiles/d:data_writer[@is_default_profile='true']", NS)
    assert participant is not None and writer is not None
    discovery = participant.find("d:rtps/d:builtin/d:discovery_config", NS)
    assert discovery is not None
    assert _seconds(discovery.find("d:leaseDuration", NS)) == 1.5
    assert _seconds(discovery.find("d:leaseAnnouncement", NS)) == 0.25
    assert _seconds(writer.find("d:times/d:nackSupressionDuration", NS)) == 0.005
