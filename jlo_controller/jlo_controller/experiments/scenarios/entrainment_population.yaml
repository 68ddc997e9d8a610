# Entrainment over a virtual population (docs/entrainment.md): N subjects, each with its
# own preferred stride period, coupling, stride noise and initial phase (seeded per subject), x the
# detunings x the controllers, 300 strides each, on the offline core. Reports the fraction of
# subjects entrained vs detuning (the basin of entrainment) per controller and the time to entrain.
# Physics at 1 kHz (one sub-step per control cycle) instead of the plant's 4 kHz: 4x fewer
# sub-steps for the 4.5e9 control cycles of the full population (bench/bench_population.py shows
# the throughput; docs/entrainment.md compares the two rates on a sample).
name: entrainment_population
title: basin of entrainment over a virtual population
figure: Sec. 1.1
description: >
  Offline only. Fraction entrained per (controller, detuning), strides to entrain, locked phase;
  one CSV row per run.
duration_s: 300.0
short_duration_s: 30.0
plant:
  physics_rate_hz: 1000.0
reference:
  shape: trapezoid_pulses
  pulses: {peak_nm: 10.0, duration_s: 0.1, period_s: 0.975, rise_time_s: 0.02, fall_time_s: 0.02,
           first_pulse_start_s: 0.5, trigger: time}
controllers:
  - {label: "PD*", kind: pd_star, params: {}}
  - {label: "FL", kind: feedback_linearizing, params: {feedforward: false}}
  - {label: "FL+FF", kind: feedback_linearizing, params: {feedforward: true}}
entrainment:
  detunings_ms: [0.0, 25.0, 50.0, 100.0, 200.0]
  strides: 300
  short_strides: 40
  window_strides: 20
  period_tolerance: 0.01
  drift_threshold: 0.05
  push_off_window: [0.4, 0.6]
  population:
    subjects: 1000
    short_subjects: 4
    seed: 12
    preferred_period_mean_s: 1.0
    preferred_period_sd_s: 0.05
    coupling_cv: 0.3
    noise_cv_min: 0.005
    noise_cv_max: 0.02
ros: false
