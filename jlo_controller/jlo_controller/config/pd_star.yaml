# PD* controller (thesis Sec. 5.2, Eq. 5.12): `ros2 run jlo_controller pd_star --ros-args --params-file FILE`.
# Loaded into jlo_controller.core.pd_star.PDStarParams (validated on load; a test keeps this file
# equal to the dataclass defaults). node.* / handover.* are the lifecycle shell's (docs/controllers.md).
/**/pd_star:
  ros__parameters:
    kp_rad_s_per_nm: 100.0          # k_p,pd of Eq. 5.12 (Sec. 5.2, as in [11])
    kd: 0.8                         # k_d,pd of Eq. 5.12 (Sec. 5.2, as in [11])
    # Sign of the motor-velocity term: 'as_printed' = k_p e + k_d dtheta_m exactly as Eq. 5.12 is
    # printed (the thesis's controller; positive velocity feedback, k_p effectively x 1/(1 - k_d);
    # refused for kd >= 1); 'damping' = k_p e - k_d dtheta_m (damping injection).
    derivative_sign: as_printed
    command_limit_rad_s: 628.0      # drive velocity limit (6000 rpm, Sec. 5.2)
    node:
      autostart: active             # active | inactive | unconfigured
      shadow: true                  # run in the background while inactive
      reset_on_takeover: true       # reset(state) before the first command (bumpless)
      control_rate_hz: 1000.0       # the plant's control rate (dt of the law)
      source: ''                    # header.frame_id of the commands; '' = node name
      reference_buffer: 64
      realtime_priority: -1          # SCHED_FIFO of the process: -1 = as the plant (realtime: its priority; lock-step: none), 0 = none
