# Preview controller: `ros2 run jlo_controller preview --ros-args --params-file FILE`.
# Loaded into jlo_controller.core.preview.PreviewParams (validated; a test keeps this file equal to
# the dataclass defaults). The tracker is FL+FF (feedback_linearizing.yaml's parameters, model.* as
# there, defaults = the plant's); the planner reads jlo/reference/horizon, so the reference node must
# publish it (node.horizon_cycles > 0; 250 covers a 0.1 s pulse with its lead and settling):
#   ros2 run jlo_controller preview --with-reference=FILE   (FILE sets node.horizon_cycles: 250)
#   ros2 launch jlo_controller stack.launch.xml controller:=preview   (does that itself)
# Without a horizon it tracks as FL+FF and warns. docs/experiments.md has the reasoning and numbers.
/**/preview:
  ros__parameters:
    kp_per_s: 62.83                 # k_p of Eq. 5.8 (as feedback_linearizing)
    feedforward: true               # Eq. 5.3
    linearization_point: larger
    torque_floor_nm: 0.05
    slack_velocity_limit_rad_s: 400.0
    command_limit_rad_s: 628.0
    slack_margin_rad: 2.0           # known slack: motor this far below taut, ankle plantarflexed
    loadcell_offset_time_constant_s: 0.2  # online loadcell offset estimate (0 = off)
    wearer_fit_time_constant_s: 2.0  # online fit of the wearer model's transmission ratio (0 = trust the model)
    wearer_fit_range: 1.3           # the fitted ratio within [1/1.3, 1.3] x the model's (assumption)
    plan_lead_cycles: 110           # plan when the horizon shows a departure within this many cycles
    departure_threshold_nm: 1.0e-06
    velocity_limit_rad_s: 628.0     # the limits the plan respects (Sec. 5.2, Sec. 3.2) ...
    acceleration_limit_rad_s2: 24678.0
    limit_margin: 0.875             # ... times this share (room for the drive's lag and the feedback; chosen on the training scenario 'tuning')
    drive_lag_compensation: true    # invert the velocity loop (Eq. 3.4) on the planned acceleration
    drive_a1_per_s: 666.9
    drive_a0_per_s2: 399300.0
    plan_space: command             # command (the drive's commands through Eq. 3.4) | position (motor positions tracked by FL+FF, ~1/3 of the planning time); command: chosen on 'tuning'
    drive_substeps: 4               # plan_space command: the limits kept at 4 sub-steps per cycle (the drive's 4 kHz, assumption)
    plan_iterations: 2              # Gauss-Newton steps per plan (chosen on 'tuning')
    plan_delay_cycles: 30           # a plan made at cycle k drives from k + 30 (worker thread)
    wearer_plan_threshold_nm: 0.5   # also plan the wearer's own changes between the pulses (0 = pulses only)
    ankle_encoder_counts_per_rev: 4096  # the ankle angle estimated within the encoder's count (core/ankle_estimate.py; chosen on 'tuning'; 0 = the reading as it is)
    late_plan: wait                 # wait (lock-step, offline: bit for bit) | fall_back (wall time: FL+FF for that pulse)
    wearer_forecast: periodic       # periodic (the ankle angle one stride ago, an assumption) | hold
    forecast_period_min_s: 0.5
    forecast_period_max_s: 1.6
    forecast_window_s: 0.3
    forecast_blend_s: 0.05
    forecast_prior: template        # template (a calibration walk's gait template fitted to the first stride: core/gait_prior.py; chosen on 'tuning') | none (held until a stride of history exists)
    forecast_prior_csv: ''          # template: '' = the stride average of the training walk 'tuning' (config/gait_prior_tuning.csv)
    forecast_prior_min_s: 0.15
    forecast_prior_max_rms_deg: 2.0 # template: a worse fit is not used
    forecast_smoothing_s: 0.041     # the forecast ankle angle averaged over 41 ms (the encoder's counts out; chosen on 'tuning'; 0 = off)
    node:
      autostart: active             # active | inactive | unconfigured
      shadow: true
      reset_on_takeover: true
      control_rate_hz: 1000.0
      source: ''
      reference_buffer: 64
      realtime_priority: -1          # SCHED_FIFO of the process: -1 = as the plant (realtime: its priority; lock-step: none), 0 = none
