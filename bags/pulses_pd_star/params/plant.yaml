plant:
  ros__parameters:
    configuration: connected
    physics_rate_hz: 4000.0
    control_rate_hz: 1000.0
    initial_motor_position_rad: 0.0
    motor:
      model: second_order
      tf_a1_per_s: 666.9
      tf_a0_per_s2: 399300.0
      third_order_pole_rad_s: 2000.0
      acceleration_limit_rad_s2: 24678.0
      velocity_limit_rad_s: 628.0
      position_min_rad: -40.0
      position_max_rad: 90.0
      rotor_inertia_kg_m2: 0.00014
      damping_nm_s_rad: 0.0
      torque_constant_nm_a: 0.4
      torque_limit_nm: 2.85
      screw_lead_m: 0.005
      cable_mass_kg: 0.0
      gravity_m_s2: 9.81
      position_limit_mode: decelerate
      acceleration_limit_mode: motion
    spring:
      motor_side_model: power_law
      power_law_k: 49039.0
      power_law_p: 1.6274
      polynomial_k:
      - 1171.3
      - 116220.0
      - 4222200.0
      - 148240000.0
      - 1346000000.0
    load:
      model: polynomial
      polynomial_k:
      - 18620.0
      - 5769500.0
      - 1186000000.0
      - 54640000000.0
      - 1670400000.0
      power_law_k: 492560.0
      power_law_p: 1.6668
      transmission_ratio: 0.19
      deflection_limit_m: 0.0025
    geometry:
      a_m: 0.1
      b_m: 0.35
      alpha_rad: 1.7453292519943295
      beta_rad: 0.17453292519943295
    friction:
      alpha0_n: 30.0
      alpha1_n: 29.0
      alpha2_n_s_m: 14.15
      stribeck_velocity_m_s: 0.54
    gait:
      mode: normative
      stride_period_s: 1.0
      csv_path: ''
      phase_offset: 0.0
    sensors:
      enabled: false
      seed: 0
      loadcell_noise_std_nm: 0.05
      loadcell_offset_nm: 0.0
      motor_encoder_counts_per_rev: 0
      ankle_encoder_counts_per_rev: 0
    wearer:
      coupling_per_nm_s: 0.12
      prc_advance_phase: 0.5
      prc_delay_phase: 0.15
      prc_delay_ratio: 0.5
      prc_concentration: 4.0
      stride_noise_cv: 0.01
      seed: 0
    node:
      mode: lockstep
      max_cycles: 3250
      publish_clock: false
      lockstep_watchdog_timeout_s: 30.0
      lockstep_resend_timeout_s: 0.05
