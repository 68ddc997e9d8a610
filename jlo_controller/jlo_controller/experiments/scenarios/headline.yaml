# The main job (scripts/main.sh): the pulse experiment of Sec. 5.2 / Fig. 5.7 (92 s of walking,
# 10 Nm trapezoidal pulses of 0.1 s every 0.975 s, 20 ms edges, every default) tracked by the
# thesis's three controllers and by the preview controller, next to both floors: the lowest RMSE
# any motor trajectory within the drive's limits reaches without preview (causal: nothing moves
# before a pulse is seen) and with it. Each RMSE also as a ratio to the preview floor. The
# reference node publishes the horizon (jlo/reference/horizon) that `preview` plans with; the
# other controllers ignore it. The learning controllers and the sweep are pulse_limit's.
name: headline
title: 10 Nm pulses, the thesis's controllers and preview next to the floors
figure: Fig. 5.7
description: >
  PD*, FL, FL+FF (Sec. 5.1) and preview on the pulses through the ROS graph; RMSE over the run
  divided by the preview floor (ratio_to_floor) and by the causal floor.
duration_s: 92.0
short_duration_s: 3.0
plant: {}
# The best controller (preview) also runs on the realistic plant (result `headline_realistic`, label
# "Preview [realistic]"): the sensors of jlo_sim/config/sensors_realistic.yaml and a wearer the
# controllers' model does not match (load transmission ratio 0.23 on the plant against the model's
# 0.19), scored against the torque the wearer receives, the loadcell beside it, next to the floors of
# that plant. In the main job that run is offline (realistic_ros: false): its ROS path is the ideal
# runs' with other parameters, which the tests check bit for bit; `experiment headline --set
# realistic_ros=true` runs it through the ROS graph too (92 s more). pulse_limit has every
# controller's realistic row.
sensing: [ideal, realistic]
realistic_plant:
  load: {transmission_ratio: 0.23}
realistic_controllers: [Preview]
realistic_ros: false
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
  - {label: "Preview", kind: preview, params: {}}
metrics:
  pulse_tail_s: 0.1
  phase_bins: 100
plots: [pulse_floor, pulses]
thesis:                  # Sec. 5.3, "Pulse responses"
  "PD*": {rmse_nm: 0.7368}
  "FL": {rmse_nm: 0.7295}
  "FL+FF": {rmse_nm: 0.6361}
