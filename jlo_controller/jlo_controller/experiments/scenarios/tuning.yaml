# Out-of-sample tuning (experiments/tuning.py, docs/experiments.md): this scenario is the TRAINING
# run on which every tuned gain is chosen -- another pulse schedule (1.05 s period, 0.12 s pulses,
# first at 0.3 s), another stride period (1.1 s, starting at 30 % of the cycle) and another sensor-noise
# seed (7) than the scored default (`pulse_limit`: 0.975 s, 0.1 s, 1.0 s stride, seed 1) -- and the
# choices are then scored on `pulse_limit` (92 s), next to the best candidate chosen on `pulse_limit`
# itself (in-sample). The candidates: each controller's defaults plus its grid. Offline only.
name: tuning
title: gains chosen on a training run, scored on the default pulse experiment
figure: "-"
description: >
  Offline. Preview's plan space, limit margin, plan iterations and forecast smoothing, and the learning layer's gain, lead and
  window of PD*+ILC and FL+FF+ILC, chosen on this training run (ideal and realistic sensing, mean
  RMSE over the run), scored on pulse_limit, against the in-sample choice.
duration_s: 30.0
short_duration_s: 2.0
plant:
  gait: {stride_period_s: 1.1, phase_offset: 0.3}
sensing: [ideal, realistic]
realistic_plant:
  load: {transmission_ratio: 0.23}   # the realistic wearer of pulse_limit (model: 0.19)
  sensors: {seed: 7}                 # pulse_limit's realistic run: seed 1
reference:
  shape: trapezoid_pulses
  pulses: {peak_nm: 10.0, duration_s: 0.12, period_s: 1.05, rise_time_s: 0.02, fall_time_s: 0.02,
           first_pulse_start_s: 0.3}
horizon_cycles: 250
controllers:
  - {label: "PD*+ILC", kind: pd_star_ilc, params: {}}
  - {label: "FL+FF+ILC", kind: fl_ilc, params: {}}
  - {label: "Preview", kind: preview, params: {}}
tuning:
  enabled: true
  score_scenario: pulse_limit
  score_duration_s: 0.0
  samples: 96           # candidates drawn (seeded) from each grid of more than 96 (the ILC's 1152); preview: all 200
  seed: 20261223
  groups:
    - label: "Preview"
      samples: 0        # the whole grid
      grid:
        plan_space: [position, command]
        limit_margin: [0.75, 0.8, 0.85, 0.875, 0.9]
        plan_iterations: [2, 3]
        forecast_smoothing_s: [0.0, 0.011, 0.025, 0.041, 0.081]
        forecast_prior: [none, template]
    - label: "FL+FF+ILC"
      grid:
        ilc.learning_gain: [0.2, 0.3, 0.5, 0.7]
        ilc.lead_s: [0.01, 0.015, 0.02, 0.03]
        ilc.window_after_start_fraction: [0.2, 0.3, 0.4]
        ilc.window_before_start_fraction: [0.05, 0.1, 0.15, 0.2]
        ilc.q_cutoff_hz: [7.0, 10.0, 15.0]
        ilc.forgetting: [0.98, 0.99]
    - label: "PD*+ILC"
      grid:
        ilc.learning_gain: [0.2, 0.3, 0.5, 0.7]
        ilc.lead_s: [0.01, 0.015, 0.02, 0.03]
        ilc.window_after_start_fraction: [0.2, 0.3, 0.4]
        ilc.window_before_start_fraction: [0.05, 0.1, 0.15, 0.2]
        ilc.q_cutoff_hz: [7.0, 10.0, 15.0]
        ilc.forgetting: [0.98, 0.99]
metrics:
  pulse_tail_s: 0.1
  phase_bins: 100
ros: false
