# Torque reference (`ros2 run jlo_controller reference --ros-args --params-file FILE`).
# Loaded into jlo_controller.core.references.ReferenceParams (validated; a test keeps this file
# equal to the dataclass defaults). Only the group of the chosen shape is used.
/**/reference:
  ros__parameters:
    shape: trapezoid_pulses         # constant | trapezoid_pulses | logistic_pulses | step | sine | chirp | csv
    offset_nm: 0.0                  # added to every shape
    pulses:                         # Fig. 1.1 / Sec. 5.2
      peak_nm: 10.0                 # Sec. 5.2: 10 Nm (~10 % of the maximal ankle torque in walking)
      duration_s: 0.1               # Sec. 5.2: each pulse lasts 0.1 s (rise start to fall end)
      period_s: 0.975               # Sec. 5.2: 25 ms shorter than a 1 s stride (entrainment, Sec. 1.1)
      rise_time_s: 0.02             # ASSUMPTION: not given by the thesis (ramp / 10-90 % time)
      fall_time_s: 0.02             # ASSUMPTION
      first_pulse_start_s: 0.5
      count: 0                      # 0 = unlimited
      trigger: time                 # time | gait_phase (one pulse per stride at trigger_phase)
      trigger_phase: 0.5            # gait phase of the pulse start, 0 = heel strike
      phase_source: estimate        # estimate (/jlo/gait/phase_estimate) | truth (/jlo/gait/phase: simulator only)
    step:                           # Fig. 5.6
      amplitude_nm: 1.0
      time_s: 0.1
    sine:
      amplitude_nm: 1.0
      frequency_hz: 1.0
      phase_rad: 0.0
      start_time_s: 0.0
    chirp:
      amplitude_nm: 1.0
      start_frequency_hz: 0.1
      end_frequency_hz: 20.0
      duration_s: 10.0
      start_time_s: 0.0
      sweep: logarithmic            # linear | logarithmic
    csv:
      path: ''                      # rows 'time_s,torque_nm'
      interpolation: linear         # linear | cubic
      loop: false
      start_time_s: 0.0
    node:
      lead_cycles: 1                # publish this many cycles ahead (time-based shapes)
      control_rate_hz: 1000.0
      horizon_cycles: 0             # > 0 publishes /jlo/reference/horizon (tau_des of the next H cycles)
      realtime_priority: -1         # SCHED_FIFO of the process: -1 = as the plant (realtime: its priority; lock-step: none), 0 = none
