<?xml version="1.0" encoding="UTF-8"?>
<!-- For bench_foxglove's watcher bridge+profile=bench/fastdds_port_8192.xml: the watcher's shared-memory
     port holds 8192 messages (Fast DDS's default 512), with the stack's participant lease
     (jlo_msgs_py/fastdds_profiles.xml). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>watcher_shm</transport_id>
        <type>SHM</type>
        <port_queue_capacity>8192</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>watcher_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="jlo_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>watcher_shm</transport_id>
          <transport_id>watcher_udp</transport_id>
        </userTransports>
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
