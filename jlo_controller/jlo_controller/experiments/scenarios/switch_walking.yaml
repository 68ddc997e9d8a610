# Live switching: start on PD*, switch to FL+FF mid-walk through the manager, at a
# cycle boundary announced in advance. One run; the plot shows torque and command around the
# switch (no missing or doubled command, no torque spike beyond what the reference asks).
name: switch_walking
title: switch from PD* to FL+FF while walking with pulses
figure: switching
description: >
  Pulses of Sec. 5.2 during walking; PD* drives until the switch, FL+FF (reset from the current
  state, bumpless) from the switch cycle on.
duration_s: 12.0
short_duration_s: 3.0
plant: {}
reference:
  shape: trapezoid_pulses
  pulses: {peak_nm: 10.0, duration_s: 0.1, period_s: 0.975, rise_time_s: 0.02, fall_time_s: 0.02,
           first_pulse_start_s: 0.5}
controllers:
  - {label: "PD*", kind: pd_star, params: {}}
  - {label: "FL+FF", kind: feedback_linearizing, params: {feedforward: true}}
switch:
  enabled: true
  at_s: 6.25             # mid-walk, between two pulses
  short_at_s: 1.25
  to: "FL+FF"
plots: [switch]
