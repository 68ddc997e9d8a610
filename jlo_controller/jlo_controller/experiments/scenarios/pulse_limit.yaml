# The default pulse experiment (92 s of walking, 10 Nm trapezoids of 0.1 s every 0.975 s,
# 20 ms edges, every default) next to the floors: the RMSE of the best motor trajectory found within the
# drive's limits, without preview (causal: nothing moves before a pulse is seen) and with
# it. The reference node also publishes the horizon (/jlo/reference/horizon) that `preview` plans
# with; the other controllers ignore it. The controller list is open: add a registered kind here.
# The sweep repeats the runs with the controllers' models perturbed as in the robustness scenario
# (Sec. 5.4: same distributions and seed, fewer runs); the plant, and so the floors, stay as they are.
name: pulse_limit
title: 10 Nm pulses at the limits, next to the floors
figure: Fig. 5.7
description: >
  The pulses scenario through the ROS graph with PD*, FL, FL+FF, the ILC controllers and the
  preview controller, each
  RMSE over the run divided by the preview floor (ratio_to_floor) and by the causal floor.
duration_s: 92.0
short_duration_s: 3.0
plant: {}
# Every controller also runs on the realistic plant (results `<name>_realistic`, labels "... [realistic]"):
# the sensors of jlo_sim/config/sensors_realistic.yaml (loadcell noise, quantized encoders, velocities as
# reported) and a wearer the controllers' model does not match: the load-side transmission ratio, an
# assumption that no identification separates from the polynomial (docs/plant_model.md), is 0.23 on the
# plant against the model's 0.19. Scored against the torque the wearer receives, the loadcell beside it.
sensing: [ideal, realistic]
realistic_plant:
  load: {transmission_ratio: 0.23}
reference:
  shape: trapezoid_pulses
  pulses: {peak_nm: 10.0, duration_s: 0.1, period_s: 0.975, rise_time_s: 0.02, fall_time_s: 0.02,
           first_pulse_start_s: 0.5}
horizon_cycles: 250      # 0.25 s ahead: a pulse (0.1 s) and its lead and settling fit in
floor: true
controllers:
  - {label: "PD*", kind: pd_star, params: {}}
  - {label: "FL", kind: feedback_linearizing, params: {feedforward: false}}
  - {label: "FL+FF", kind: feedback_linearizing, params: {feedforward: true}}
  - {label: "PD*+ILC", kind: pd_star_ilc, params: {}}
  - {label: "FL+FF+ILC", kind: fl_ilc, params: {}}
  - {label: "Preview", kind: preview, params: {}}
metrics:
  pulse_tail_s: 0.1
  phase_bins: 100
sweep:
  runs: 16
  short_runs: 2
  seed: 20240
  spring_k_rel: 0.2
  spring_p_rel: 0.2
  moment_arm_rel: 0.1
plots: [pulse_floor, pulses, sweep]
thesis:
  "PD*": {rmse_nm: 0.7368}
  "FL": {rmse_nm: 0.7295}
  "FL+FF": {rmse_nm: 0.6361}
