<?xml version="1.0" encoding="UTF-8"?>
<!-- The stack's Fast DDS settings (jlo_msgs_py/dds_profile.py points FASTRTPS_DEFAULT_PROFILES_FILE
     here in every process that imports jlo_msgs_py, unless that variable is set already).

     A participant that stops announcing itself (a process killed with SIGKILL) is dropped by the
     others once its lease runs out; until then every reliable keep-all writer keeps the samples it
     has not acknowledged, and once that history is full (5000 samples, 1 s of a lock-step loop)
     publishing waits. Fast DDS's default lease is 20 s, which froze the lock-step loop for 12 s
     after a recorder was killed; 1.5 s (announced every 0.25 s: six announcements per lease) drops
     a dead reader 1.3-1.6 s after its death, so a lock-step loop at full speed (~5000 cycles/s,
     the history full ~1 s after the death) waits well under a second (bench/bench_dead_observer.py). The lease a participant announces is
     its own, so every process of the stack, recorders included, needs this file. -->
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
