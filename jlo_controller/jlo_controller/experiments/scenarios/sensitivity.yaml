# Sensitivity of the thesis's five headline numbers (Fig. 5.7: PD*, FL, FL+FF pulse RMSE; Fig. 5.4:
# PD*, FL+FF stride-averaged step RMSE) to what the thesis does not give (see
# experiments/sensitivity.py and docs/experiments.md). Offline only. The runs here (the scenario's
# own controllers and reference) are the nominal pulse experiment; the study reruns the base
# scenarios `pulses` and `step_disturbance` for every set of the grid. NOTHING becomes a default
# because it matches: a matching set is a hypothesis about the thesis's set-up, not evidence.
name: sensitivity
title: the thesis's numbers against the unknowns (edge, baseline, r, load ratio, acceleration limit, FL point)
figure: Figs. 5.4, 5.7
description: >
  Offline. A tornado (one factor at a time from our defaults) and the grid sets closest to all five
  thesis numbers at once (RMS of the log ratios); the controllers' models follow the plant.
duration_s: 92.0
short_duration_s: 2.0
plant: {}
reference:
  shape: trapezoid_pulses
  pulses: {peak_nm: 10.0, duration_s: 0.1, period_s: 0.975, rise_time_s: 0.02, fall_time_s: 0.02,
           first_pulse_start_s: 0.5}
controllers:
  - {label: "PD*", kind: pd_star, params: {}}
  - {label: "FL", kind: feedback_linearizing, params: {feedforward: false}}
  - {label: "FL+FF", kind: feedback_linearizing, params: {feedforward: true}}
sensitivity:
  enabled: true
  pulse_scenario: pulses
  step_scenario: step_disturbance
  edge_s: [0.01, 0.02, 0.05]          # not given (we assume 20 ms)
  baseline_nm: [0.0, 3.0]             # not given (we assume 0)
  moment_arm_m: [0.06, 0.0962, 0.15]  # Eq. 5.5's geometry not given (ours: r = 0.0962 m at neutral)
  transmission_ratio: [0.1, 0.19, 0.3]  # our assumption 0.19
  acceleration_limit_mode: [motion, command_derivative]  # Eq. 3.11's reading (ours: motion)
  linearization_point: [desired, measured, larger]       # desired = Eq. 5.6 as printed (ours: larger)
  match_tolerance_rel: 0.1
ros: false
plots: [tornado]
