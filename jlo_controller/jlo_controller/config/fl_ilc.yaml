# FL+FF + iterative learning control: `ros2 run jlo_controller fl_ilc --ros-args --params-file FILE`.
# Loaded into jlo_controller.core.ilc_controllers.FLILCParams (validated; a test keeps this file equal
# to the dataclass defaults). The FL part is feedback_linearizing.yaml's (Eqs. 5.3-5.11; model.* as
# there, defaults = the plant's), the ilc.* group is the learning layer shared with pd_star_ilc.
/**/fl_ilc:
  ros__parameters:
    kp_per_s: 62.83                 # k_p of Eq. 5.8: 2 pi 10 Hz (Sec. 5.1); rise time 2.2/k_p = 35 ms (Eq. 5.13)
    feedforward: true               # Eq. 5.3: add the modelled wearer torque (off: Fig. 5.8's comparison)
    # Where f and g of Eq. 5.4 are evaluated (the inversion is singular for a slack cable):
    # desired = Eq. 5.6 as printed (theta_m,des from the analytic inverse), measured = theta+ from
    # the loadcell torque, larger = the larger of the two torques (default, see docs/controllers.md).
    linearization_point: larger
    torque_floor_nm: 0.05           # floor of the operating-point torque (g > 0), slack threshold
    slack_velocity_limit_rad_s: 400.0  # slack is taken up (paid out) at most this fast
    command_limit_rad_s: 628.0      # drive velocity limit (6000 rpm, Sec. 5.2)
    slack_margin_rad: 2.0           # known slack: motor this far below taut, ankle plantarflexed
    loadcell_offset_time_constant_s: 0.2  # online loadcell offset estimate (0 = off)
    wearer_fit_time_constant_s: 2.0  # online fit of the wearer model's transmission ratio (0 = trust the model)
    wearer_fit_range: 1.3           # the fitted ratio within [1/1.3, 1.3] x the model's (assumption)
    # Learning layer (jlo_controller/core/ilc.py; ASSUMPTIONS of this project, the thesis gives no
    # learning law; the gains and the window were chosen on the training scenario 'tuning', not on the
    # scored pulse run: experiments/tuning.py, docs/ilc.md):
    #   c_{j+1}[n] = sat(Q{forgetting * c_j[n] + learning_gain * e_j[n + lead]}), added to the reference.
    ilc:
      enabled: true                 # false: the plain feedback controller
      learning_gain: 0.2            # L [Nm/Nm]
      lead_s: 0.015                 # learning-phase lead l [s]
      q_cutoff_hz: 15.0             # zero-phase Q-filter (2nd-order Butterworth, forward + backward)
      q_pad_s: 0.2                  # circular extension of the trial for the Q-filter
      forgetting: 0.99              # gamma (1 = no forgetting)
      correction_limit_nm: 10.0     # bound of |c|
      detection_threshold_nm: 0.5   # pulse start: reference this far above its recent minimum
      detection_window_s: 0.01      # ... over this window (<= 64 cycles)
      max_trial_s: 1.5              # longest pulse period learned
      window: period                # period: the window in shares of the measured pulse period; seconds: fixed
      window_after_start_fraction: 0.3   # c is learned from the start over this share of the period
      window_before_start_fraction: 0.05 # and over this share before the next start (anticipation)
      window_after_start_s: 0.3     # window seconds: from the start to this long after it
      window_before_start_s: 0.1    # window seconds: and over this long before the next start
    node:
      autostart: active             # active | inactive | unconfigured
      shadow: true
      reset_on_takeover: true
      control_rate_hz: 1000.0
      source: ''
      reference_buffer: 64
      realtime_priority: -1          # SCHED_FIFO of the process: -1 = as the plant (realtime: its priority; lock-step: none), 0 = none
