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
     its own, so every process of the stack, recorders included, needs this file.

     Every data writer (rmw_fastrtps takes the default data_writer profile for each publisher and sets
     only the ROS QoS on it): a 5 ms NACK suppression instead of Fast DDS's 0. Fast DDS 2.14 restarts a
     reliable reader's NACK-suppression timer with each sample it sends that reader
     (ReaderProxy::from_unsent_to_status), and a timer restarted after it has fired wakes the
     participant's event thread (dds.ev.N; TimedEvent::restart_timer -> ResourceEvent::notify), which
     then takes the writer's mutex to fire it (StatefulWriter::perform_nack_supression) while the loop's
     thread publishes the next sample. At 0 that is about one wake-up of the event thread, and often a
     wait on that mutex, per sample and reliable reader; at 5 ms the timer is still running for the
     next samples, so at most one per 5 ms and reader (the perf option of bench/bench_foxglove.py, docs/foxglove.md).
     What it changes otherwise: a reliable reader's NACK of a sample is ignored for 5 ms after the
     sample was sent (repairs of samples lost on the way wait that long; shared memory loses a sample
     only when a reader's port is full). Assumption beyond the thesis: DDS tuning only. -->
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
    <data_writer profile_name="jlo_writer" is_default_profile="true">
      <times>
        <nackSupressionDuration><sec>0</sec><nanosec>5000000</nanosec></nackSupressionDuration>
      </times>
    </data_writer>
  </profiles>
</dds>
