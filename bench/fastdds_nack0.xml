<?xml version="1.0" encoding="UTF-8"?>
<!-- The stack's profile (jlo_msgs_py/fastdds_profiles.xml: the same participant lease) with Fast DDS's
     default NACK suppression of the data writers (0) instead of the stack's 5 ms, to measure what the
     stack's setting does: FASTRTPS_DEFAULT_PROFILES_FILE=bench/fastdds_nack0.xml before a bench puts it
     in the loop, the watchers and the bench alike (docs/foxglove.md). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="jlo_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseDuration><sec>1</sec><nanosec>500000000</nanosec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
