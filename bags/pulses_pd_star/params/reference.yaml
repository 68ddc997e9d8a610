reference:
  ros__parameters:
    shape: trapezoid_pulses
    offset_nm: 0.0
    pulses:
      peak_nm: 10.0
      duration_s: 0.1
      period_s: 0.975
      rise_time_s: 0.02
      fall_time_s: 0.02
      first_pulse_start_s: 0.5
      count: 0
      trigger: time
      trigger_phase: 0.5
      phase_source: truth
    step:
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
      sweep: logarithmic
    csv:
      path: ''
      interpolation: linear
      loop: false
      start_time_s: 0.0
    node:
      lead_cycles: 20
      control_rate_hz: 1000.0
      horizon_cycles: 0
