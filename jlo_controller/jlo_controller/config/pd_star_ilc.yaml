# PD* + iterative learning control (thesis Sec. 1.2, refs [11], [13]):
# `ros2 run jlo_controller pd_star_ilc --ros-args --params-file FILE`.
# Loaded into jlo_controller.core.ilc_controllers.PDStarILCParams (validated; a test keeps this file
# equal to the dataclass defaults). The PD* part is pd_star.yaml's (Eq. 5.12), the ilc.* group is
# the learning layer shared with fl_ilc.
/**/pd_star_ilc:
  ros__parameters:
    kp_rad_s_per_nm: 100.0          # k_p,pd of Eq. 5.12 (Sec. 5.2, as in [11])
    kd: 0.8                         # k_d,pd of Eq. 5.12 (Sec. 5.2, as in [11])
    # Sign of the motor-velocity term: 'as_printed' = k_p e + k_d dtheta_m exactly as Eq. 5.12 is
    # printed (the thesis's controller; positive velocity feedback, k_p effectively x 1/(1 - k_d);
    # refused for kd >= 1); 'damping' = k_p e - k_d dtheta_m (damping injection).
    derivative_sign: as_printed
    command_limit_rad_s: 628.0      # drive velocity limit (6000 rpm, Sec. 5.2)
    # Learning layer (jlo_controller/core/ilc.py; ASSUMPTIONS of this project, the thesis gives no
    # learning law; the gains and the window were chosen on the training scenario 'tuning', not on the
    # scored pulse run: experiments/tuning.py, docs/ilc.md):
    #   c_{j+1}[n] = sat(Q{forgetting * c_j[n] + learning_gain * e_j[n + lead]}), added to the reference.
    ilc:
      enabled: true                 # false: the plain feedback controller
      learning_gain: 0.3            # L [Nm/Nm]
      lead_s: 0.02                  # learning-phase lead l [s]
      q_cutoff_hz: 15.0             # zero-phase Q-filter (2nd-order Butterworth, forward + backward)
      q_pad_s: 0.2                  # circular extension of the trial for the Q-filter
      forgetting: 0.99              # gamma (1 = no forgetting)
      correction_limit_nm: 10.0     # bound of |c|
      detection_threshold_nm: 0.5   # pulse start: reference this far above its recent minimum
      detection_window_s: 0.01      # ... over this window (<= 64 cycles)
      max_trial_s: 1.5              # longest pulse period learned
      window: period                # period: the window in shares of the measured pulse period; seconds: fixed
      window_after_start_fraction: 0.4   # c is learned from the start over this share of the period
      window_before_start_fraction: 0.05 # and over this share before the next start (anticipation)
      window_after_start_s: 0.3     # window seconds: from the start to this long after it
      window_before_start_s: 0.1    # window seconds: and over this long before the next start
    node:
      autostart: active             # active | inactive | unconfigured
      shadow: true                  # run in the background while inactive
      reset_on_takeover: true       # reset(state) before the first command (bumpless)
      control_rate_hz: 1000.0       # the plant's control rate (dt of the law)
      source: ''                    # header.frame_id of the commands; '' = node name
      reference_buffer: 64
      realtime_priority: -1          # SCHED_FIFO of the process: -1 = as the plant (realtime: its priority; lock-step: none), 0 = none
