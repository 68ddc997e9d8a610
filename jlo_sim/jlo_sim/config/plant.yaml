# Default parameters of the JLO plant (`ros2 run jlo_sim plant --ros-args --params-file FILE`).
# Loaded into jlo_model.params.PlantParams, which validates every value on load; a test keeps
# this file equal to the dataclass defaults. SI units, the unit is in each name. Equation numbers
# refer to the thesis (shared/seeds/000_1c2bf3c714daa945.txt).
#
# ASSUMPTIONS (not given by the thesis), see docs/plant_model.md:
#   geometry.*                  Eq. 5.5's a, b, alpha, beta are in the JLO design document [12],
#                               not in the thesis; chosen so that r = 0.0962 m at theta_e = 0
#                               (cable perpendicular to the ankle-attachment line), 0.084-0.099 m
#                               over the default gait.
#   load.transmission_ratio     share of the ankle attachment travel r*theta_e that deflects the
#                               spring (cuff, straps, soft tissue take the rest): 0.19 -> 2.44 mm,
#                               9.8 Nm peak wearer disturbance on the default gait, following the
#                               gait smoothly (Sec. 5.2: ~10 Nm). Unscaled, Eq. 4.8 gives 514 Nm.
#   load.deflection_limit_m     validity bound of the Eq. 4.8 polynomial: the model is held at its
#                               value there (10.2 Nm at 2.5 mm) and the hold is flagged.
#   motor.third_order_pole_rad_s  p of Eq. 3.5, not reported (Eq. 3.5 read with unit DC gain).
/**/plant:
  ros__parameters:
    configuration: connected        # 'disconnected' = motor off the screw: no spring, friction, endstops (Ch. 3)
    physics_rate_hz: 4000.0         # Sec. 3.1 sampled at 4 kHz
    control_rate_hz: 1000.0         # control cycle; the command is held over it (ZOH)
    initial_motor_position_rad: 0.0 # 0 = Bowden cable just taut after zeroing (Sec. 4.1)
    motor:
      model: second_order           # Eq. 3.4 (chosen, Sec. 3.2); third_order = Eq. 3.5
      tf_a1_per_s: 666.9            # Eq. 3.11: 2 zeta omega_n
      tf_a0_per_s2: 399300.0        # Eq. 3.11: omega_n^2 = 3.993e5
      third_order_pole_rad_s: 2000.0  # ASSUMPTION, p of Eq. 3.5
      acceleration_limit_rad_s2: 24678.0  # Sec. 3.2
      velocity_limit_rad_s: 628.0   # 6000 rpm safety limit (Ch. 3, Sec. 5.2)
      position_min_rad: -40.0       # software endstop (Ch. 3)
      position_max_rad: 90.0        # software endstop (Ch. 3)
      rotor_inertia_kg_m2: 0.00014  # Sec. 3.3, used as I_c of Eq. 2.4
      damping_nm_s_rad: 0.0         # B_c of Eq. 2.4, lumped into friction alpha2 (Eq. B.5)
      torque_constant_nm_a: 0.4     # K_t, Table 2.1 / Eq. 2.7
      torque_limit_nm: 2.85         # Ch. 7; exceeding it is flagged, not enforced
      screw_lead_m: 0.005           # lambda = 0.005 / 2 pi m/rad (Table 2.1)
      cable_mass_kg: 0.0            # m_c of Eq. 2.4, negligible (Sec. B.1)
      gravity_m_s2: 9.81            # Table 2.1
      position_limit_mode: decelerate  # ASSUMPTION: endstops brake at the acceleration limit; clamp = thesis
      # motion = the motor's acceleration is limited (measured plateau, Sec. 3.2; default);
      # command_derivative = Eq. 3.11 read literally (sat on d/dt of the command; docs/plant_model.md)
      acceleration_limit_mode: motion
    spring:
      motor_side_model: power_law   # Eq. 4.3 (chosen, Sec. 4.3); polynomial = Eq. 4.1 with Eq. 4.7
      power_law_k: 49039.0          # k_s,m [N/m^p], Sec. 4.2
      power_law_p: 1.6274           # p_m, Sec. 4.2
      polynomial_k: [1171.3, 116220.0, 4222200.0, 148240000.0, 1346000000.0]  # Eq. 4.7 [N/m^n]
    load:
      model: polynomial             # Eq. 4.2 with Eq. 4.8 (chosen, Sec. 4.3); power_law = Eq. 4.4; none
      polynomial_k: [18620.0, 5769500.0, 1186000000.0, 54640000000.0, 1670400000.0]  # Eq. 4.8 [N/m^n]
      power_law_k: 492560.0         # k_s,e [N/m^p], Sec. 4.2
      power_law_p: 1.6668           # p_e, Sec. 4.2
      transmission_ratio: 0.19      # ASSUMPTION: deflection = 0.19 * r * theta_e (9.8 Nm peak on the default gait)
      deflection_limit_m: 0.0025    # ASSUMPTION: validity bound on the deflection; model held beyond it (10.2 Nm)
    geometry:                       # ASSUMPTION (Eq. 5.5 parameters)
      a_m: 0.1
      b_m: 0.35
      alpha_rad: 1.7453292519943295 # 100 deg
      beta_rad: 0.17453292519943295 # 10 deg
    friction:                       # static LuGre map, Eq. B.3 with Eq. B.9
      alpha0_n: 30.0
      alpha1_n: 29.0
      alpha2_n_s_m: 14.15
      stribeck_velocity_m_s: 0.54
    gait:
      mode: normative               # Winter Table A.4 profile; csv; locked (theta_e = 0); entraining
      stride_period_s: 1.0          # Sec. 5.2: a typical gait cycle lasts 1 s
      csv_path: ''
      phase_offset: 0.0
    sensors:                        # optional realism, off by default, seeded (deterministic)
      enabled: false
      seed: 0                       # 0 .. 2^53-1; the same seed gives the same noise
      loadcell_noise_std_nm: 0.05
      loadcell_offset_nm: 0.0
      motor_encoder_counts_per_rev: 0
      ankle_encoder_counts_per_rev: 0
      motor_velocity_filter_hz: 500.0
      ankle_velocity_filter_hz: 50.0
    wearer:                         # gait.mode entraining (docs/entrainment.md); all assumptions
      coupling_per_nm_s: 0.12       # phase advance [cycles] per N m s at the PRC's advance peak
      prc_advance_phase: 0.5        # advance lobe in push-off
      prc_delay_phase: 0.15         # delay lobe in early stance
      prc_delay_ratio: 0.5          # its depth relative to the advance peak
      prc_concentration: 4.0        # von Mises concentration of both lobes
      stride_noise_cv: 0.01         # stride-to-stride variability of the intrinsic period
      seed: 0                       # seed of that noise (counter-based per stride)
    # ---- the ROS node's own groups (jlo_sim.node_config.NodeParams / jlo_device.drive.DriveParams) ----
    # Loaded apart from PlantParams (jlo_sim.node_config.load_config splits them off).
    node:
      mode: lockstep                # lockstep (deterministic, default) | realtime (wall-clock cycle)
      publish_clock: true           # /clock = simulated time of each published cycle
      publish_gait: true            # /jlo/gait/phase every cycle, /jlo/gait/heel_strike per stride
      publish_internals: true       # /jlo/plant/internals every cycle
      lockstep_resend_timeout_s: 0.05   # re-send the unanswered /jlo/state after this [s, wall]
      lockstep_watchdog_timeout_s: 1.0  # silent controller -> drive watchdog fault, free-run [s, wall]
      realtime_max_command_age_cycles: 2  # realtime: still apply a command this many cycles old
      realtime_busy_wait_s: 0.0002  # realtime: poll the clock for the last 200 us of a cycle
      diagnostics_period_s: 1.0     # /diagnostics period [s, wall]
      max_cycles: 0                 # stop after this many cycles (0 = run until shut down)
    drive:
      auto_enable: true             # enable on the first valid command (a plain ros2 run just works)
      watchdog_cycles: 100          # no command for this many cycles while enabled -> fault
