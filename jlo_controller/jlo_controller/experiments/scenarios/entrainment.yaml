# Entrainment (docs/entrainment.md): the entraining wearer (gait.mode entraining, the
# phase oscillator of jlo_sim/core/wearer.py, default wearer parameters) walks 300 preferred strides
# while the reference sends 10 Nm pulses on a fixed period T0 - d (time-triggered, Sec. 5.2's
# shape; Sec. 1.1: periods 25-50 ms shorter than the stride). Scored per run: stride periods, the
# gait phase of each pulse onset, whether and from which stride it entrained, the locked phase.
name: entrainment
title: gait entrainment to periodic 10 Nm pulses
figure: Sec. 1.1
description: >
  Offline core: every controller x detuning x initial gait phase; the ROS graph runs one short
  lock-step check (entrainment.ros_detuning_ms) that must agree bit for bit with the offline core.
duration_s: 300.0          # informative: the run length is entrainment.strides x T0
short_duration_s: 30.0
plant: {}                  # the default plant; gait.mode entraining is set by the runner
# Every run also on the realistic plant (`entrainment_realistic`, labels "... [realistic]"): the sensors of
# jlo_sim/config/sensors_realistic.yaml, and scored as hardware would be: the heel strikes from the
# phase estimator on the measured ankle angle, not the wearer's own (the true-phase verdict beside it).
sensing: [ideal, realistic]
reference:
  shape: trapezoid_pulses
  pulses:
    peak_nm: 10.0          # Sec. 5.2
    duration_s: 0.1        # Sec. 5.2
    period_s: 0.975        # replaced per run by T0 - d
    rise_time_s: 0.02      # assumption (as in the pulse experiment)
    fall_time_s: 0.02
    first_pulse_start_s: 0.5
    trigger: time
controllers:
  - {label: "PD*", kind: pd_star, params: {}}
  - {label: "FL", kind: feedback_linearizing, params: {feedforward: false}}
  - {label: "FL+FF", kind: feedback_linearizing, params: {feedforward: true}}
entrainment:
  detunings_ms: [0.0, 25.0, 50.0, 100.0, 200.0]
  strides: 300
  short_strides: 40
  initial_phases: [0.0, 0.25, 0.5, 0.75]
  window_strides: 20
  period_tolerance: 0.01
  drift_threshold: 0.05
  push_off_window: [0.4, 0.6]
  ros_detuning_ms: 25.0
  ros_strides: 3
