# Feedback-linearizing controller with feedforward (thesis Sec. 5.1, Eqs. 5.3-5.11):
# `ros2 run jlo_controller feedback_linearizing --ros-args --params-file FILE`.
# Loaded into jlo_controller.core.feedback_linearizing.FeedbackLinearizingParams (validated; a test
# keeps this file equal to the dataclass defaults).
#
# The controller's MODEL is its own copy (model.spring.*, model.load.*, model.geometry.*). Its
# defaults are the plant's defaults, taken from jlo_sim's PlantParams (jlo_sim/config/plant.yaml),
# so the numbers live in one place. Override them here to study a model error, e.g.
#   model.spring.power_law_k: 45000.0       # k_s,m of Eq. 4.3 [N/m^p] (plant: 49039)
#   model.spring.power_law_p: 1.6           # p_m of Eq. 4.3 (plant: 1.6274)
#   model.spring.screw_lead_m: 0.005        # lambda = lead / 2 pi (Table 2.1)
#   model.load.model: none                  # polynomial (Eq. 4.8) | power_law (Eq. 4.4) | none
#   model.load.transmission_ratio: 0.19     # share of r*theta_e that deflects the spring (plant assumption)
#   model.load.deflection_limit_m: 0.0025   # validity bound of the load model (plant assumption)
#   model.geometry.a_m: 0.1                 # Eq. 5.5 (plant assumption)
/**/feedback_linearizing:
  ros__parameters:
    kp_per_s: 62.83                 # k_p of Eq. 5.8: 2 pi 10 Hz (Sec. 5.1); rise time 2.2/k_p = 35 ms (Eq. 5.13)
    feedforward: true               # Eq. 5.3: add the modelled wearer torque (off: Fig. 5.8's comparison)
    # Where f and g of Eq. 5.4 are evaluated (the inversion is singular for a slack cable):
    # desired = Eq. 5.6 as printed (theta_m,des from the analytic inverse), measured = theta+ from
    # the loadcell torque, larger = the larger of the two torques (default, see docs/controllers.md).
    linearization_point: larger
    torque_floor_nm: 0.05           # floor of the operating-point torque (g > 0), slack threshold
    slack_velocity_limit_rad_s: 400.0  # slack is taken up (paid out) at most this fast
    command_limit_rad_s: 628.0      # drive velocity limit (6000 rpm, Sec. 5.2)
    slack_margin_rad: 2.0           # known slack: motor this far below taut, ankle plantarflexed
    loadcell_offset_time_constant_s: 0.2  # online loadcell offset estimate (0 = off)
    wearer_fit_time_constant_s: 2.0  # online fit of the wearer model's transmission ratio (0 = trust the model)
    wearer_fit_range: 1.3           # the fitted ratio within [1/1.3, 1.3] x the model's (assumption)
    node:
      autostart: active             # active | inactive | unconfigured
      shadow: true
      reset_on_takeover: true
      control_rate_hz: 1000.0
      source: ''
      reference_buffer: 64
      realtime_priority: -1          # SCHED_FIFO of the process: -1 = as the plant (realtime: its priority; lock-step: none), 0 = none
