# Realistic sensing: the sensor model the experiments' "realistic" rows use, on top of plant.yaml
# (ros2 run jlo_sim plant --ros-args --params-file plant.yaml --params-file sensors_realistic.yaml).
# The thesis (Ch. 2) names the sensors: a loadcell on the Bowden cable, an absolute magnetic
# encoder on the exoskeleton's ankle, the motor's encoder for position and velocity, all read over
# EtherCAT at 1 kHz (Sec. 4.1); it gives no resolution, noise or filter. Every number below is
# therefore an ASSUMPTION, its reason beside it. The physics is untouched: only /jlo/state changes
# (the kernel's *_TRUE outputs and /jlo/plant/internals keep the exact values).
/**/plant:
  ros__parameters:
    sensors:
      enabled: true
      seed: 1                           # any; the noise is counter-based (seed, cycle)
      loadcell_noise_std_nm: 0.05       # assumption: white noise, 0.5 % of a 10 Nm pulse
      loadcell_offset_nm: 0.0           # the thesis zeroes the loadcell before every experiment
                                        # (Sec. 4.1); calibration errors are studied separately
      motor_encoder_counts_per_rev: 8192  # assumption: a 2048-line incremental encoder, quadrature
      ankle_encoder_counts_per_rev: 4096  # assumption: a 12-bit absolute magnetic encoder (1.5 mrad)
      motor_velocity_filter_hz: 500.0   # assumption: the drive's reported velocity carries the count
                                        # noise through a first-order low-pass (0.3 ms); its lag is
                                        # already in Eq. 3.4, identified from the reported velocity
      ankle_velocity_filter_hz: 50.0    # assumption: the controller differentiates the ankle angle
                                        # and low-passes it (3 ms); at 4096 counts one count per
                                        # cycle is 1.5 rad/s, so it needs the filter
