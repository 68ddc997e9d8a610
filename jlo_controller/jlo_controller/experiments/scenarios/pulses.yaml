# Pulse experiment of Sec. 5.2 / Fig. 5.7 (and the FF on/off numbers of Fig. 5.8): 92 s of walking
# on the normative gait, 10 Nm trapezoidal pulses of 0.1 s every 0.975 s (25 ms shorter than the
# 1 s stride, so the pulses drift through every phase of the gait cycle), tracked by PD*, FL
# without feedforward and FL with feedforward. The main job (scripts/main.sh) runs this one.
name: pulses
title: 10 Nm torque pulses during walking
figure: Fig. 5.7
description: >
  Trapezoidal 10 Nm pulses (0.1 s, period 0.975 s) under the gait disturbance; RMSE of the spring
  torque over the whole run (the thesis's number) and over the pulse windows.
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
  load: {transmission_ratio: 0.23}            # the default plant (jlo_sim/config/plant.yaml)
reference:
  shape: trapezoid_pulses
  pulses:
    peak_nm: 10.0          # Sec. 5.2
    duration_s: 0.1        # Sec. 5.2
    period_s: 0.975        # Sec. 5.2
    rise_time_s: 0.02      # not given in the thesis (reference default, an assumption)
    fall_time_s: 0.02
    first_pulse_start_s: 0.5
controllers:
  - {label: "PD*", kind: pd_star, params: {}}
  - {label: "FL", kind: feedback_linearizing, params: {feedforward: false}}
  - {label: "FL+FF", kind: feedback_linearizing, params: {feedforward: true}}
metrics:
  pulse_tail_s: 0.1
  phase_bins: 100
plots: [pulses, phase_average]
thesis:                  # Sec. 5.3, "Pulse responses"
  "PD*": {rmse_nm: 0.7368}
  "FL": {rmse_nm: 0.7295}
  "FL+FF": {rmse_nm: 0.6361}
