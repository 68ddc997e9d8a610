"""Parameters of the ``preview`` controller (:mod:`.preview`): the FL+FF tracker's and the planner's.

Pure, no rclpy. Each default says where it comes from: the thesis (Sec. 3.1, 3.2, 5.2, Eq. 3.4), the
plant's identified model, or the training scenario ``tuning`` (experiments/tuning.py), never the
scored run.
"""

from __future__ import annotations

from dataclasses import dataclass

from jlo_model.params import PlantParams
from jlo_msgs_py.config import param

from .feedback_linearizing import FeedbackLinearizingParams

_PLANT = PlantParams()


@dataclass(frozen=True)
class PreviewParams(FeedbackLinearizingParams):
    """Parameters of ``preview``: the FL+FF tracker's (``kp_per_s``, ``model``, ...) and the planner's."""

    plan_lead_cycles: int = param(110, lo=1, hi=100000,
                                  doc="plan when the horizon shows the reference departing within this many cycles "
                                      "(the plan drives plan_delay_cycles later: 80 cycles ahead of the departure)")
    departure_threshold_nm: float = param(1e-6, lo=0.0, lo_open=True,
                                          doc="a horizon sample this far from the current reference departs [Nm]")
    velocity_limit_rad_s: float = param(_PLANT.motor.velocity_limit_rad_s, lo=0.0, lo_open=True,
                                        doc="motor velocity limit the plan respects [rad/s] (Sec. 5.2)")
    acceleration_limit_rad_s2: float = param(_PLANT.motor.acceleration_limit_rad_s2, lo=0.0, lo_open=True,
                                             doc="motor acceleration limit the plan respects [rad/s^2] (Sec. 3.2)")
    limit_margin: float = param(0.875, lo=0.1, hi=1.0,
                                doc="the plan uses this share of both limits (room for the drive's lag, Eq. 3.4, "
                                    "and the feedback); 0.875: chosen on the training scenario 'tuning' (with "
                                    "plan_space 'command'), not on the scored run (experiments/tuning.py, "
                                    "docs/experiments.md)")
    drive_lag_compensation: bool = param(True, doc="add the planned acceleration and jerk through the drive's "
                                                   "velocity loop (Eq. 3.4) inverted to the command")
    drive_a1_per_s: float = param(_PLANT.motor.tf_a1_per_s, lo=0.0, lo_open=True,
                                  doc="2 zeta omega_n of the velocity loop the compensation inverts (Eq. 3.4) [1/s]")
    drive_a0_per_s2: float = param(_PLANT.motor.tf_a0_per_s2, lo=0.0, lo_open=True,
                                   doc="omega_n^2 of the velocity loop the compensation inverts (Eq. 3.4) [1/s^2]")
    plan_space: str = param(
        "command", choices=("position", "command"),
        doc="what the plan optimizes: 'command' = the drive's velocity commands through its loop (Eq. 3.4) and "
            "the command's zero-order hold, the limits at every drive sub-step (core/preview_drive.py): a plan the "
            "drive can follow at its limits; 'position' = the motor positions at the cycles within the limits "
            "(core/bounds.py), tracked by FL+FF with the drive compensation, ~1/3 of the planning time. "
            "'command': chosen on the training scenario 'tuning' (docs/experiments.md)")
    drive_substeps: int = param(4, lo=1, hi=64,
                                doc="plan_space 'command': sub-steps per cycle at which the plan keeps the "
                                    "limits (assumption: the drive's internal rate, the 4 kHz of Sec. 3.1)")
    plan_iterations: int = param(2, lo=1, hi=1000, doc="Gauss-Newton iterations of a plan at most (2: chosen on "
                                                       "the training scenario 'tuning', experiments/tuning.py)")
    plan_delay_cycles: int = param(30, lo=1, hi=1000,
                                   doc="a plan made at cycle k drives from cycle k + D on, computed meanwhile in a "
                                       "worker thread (1: made and applied in the cycle's own thread)")
    wearer_forecast: str = param("periodic", choices=("periodic", "hold"),
                                 doc="the wearer over a plan: 'periodic' = the ankle angle of one stride ago "
                                     "(stride estimated from the measured angle, core/gait_forecast.py), "
                                     "'hold' = held at its value when the plan is made")
    forecast_period_min_s: float = param(0.5, lo=0.01, doc="shortest stride the forecast looks for [s]")
    forecast_period_max_s: float = param(1.6, lo=0.01, doc="longest stride the forecast looks for [s]")
    forecast_window_s: float = param(0.3, lo=0.01, doc="history the stride estimate matches [s]")
    forecast_blend_s: float = param(0.05, lo=1e-4,
                                    doc="time constant over which the forecast's offset to one stride ago fades [s]")
    forecast_prior: str = param(
        "template", choices=("none", "template"),
        doc="the wearer forecast before a stride of history exists (the first 1.9 s with the defaults): 'none' "
            "holds the ankle angle; 'template' continues a gait template (forecast_prior_csv) fitted to the "
            "history so far in stride period, phase and offset (core/gait_prior.py; an assumption: the lab "
            "has a calibration walk of the wearer); 'template': chosen on the training scenario 'tuning'")
    forecast_prior_csv: str = param(
        "", doc="forecast_prior 'template': the template, 'phase_percent,angle_deg' rows ('' = the stride average "
                "learned on the training walk 'tuning', jlo_controller/config/gait_prior_tuning.csv)")
    forecast_prior_min_s: float = param(0.15, lo=0.001, doc="forecast_prior 'template': history the fit needs [s]")
    forecast_prior_max_rms_deg: float = param(
        2.0, lo=0.0, lo_open=True,
        doc="forecast_prior 'template': a fit with a larger RMS residual is not used (the forecast holds) [deg]")
    forecast_smoothing_s: float = param(
        0.041, lo=0.0, hi=0.5,
        doc="the forecast ankle angle is averaged over this centred window before the plan uses it (the encoder's "
            "counts and the stride's small irregularities out, the gait's content below 1/window kept; "
            "core/gait_forecast.py); 0.041: chosen on the training scenario 'tuning'; 0 = off [s]")
    wearer_plan_threshold_nm: float = param(
        0.5, lo=0.0,
        doc="with no pulse in the horizon, also plan when the wearer-torque forecast changes by more than this "
            "within plan_lead_cycles (the wearer's own fast changes at the drive's limits); 0 = plan for the "
            "pulses only [Nm]")
    ankle_encoder_counts_per_rev: int = param(
        4096, lo=0, hi=1 << 24,
        doc="the ankle encoder's counts per revolution (datasheet; assumption: it floors to a count, as the plant's "
            "sensor model): the ankle angle the tracker and the forecast use is then estimated within the reading's "
            "count, moved on by the measured ankle velocity (core/ankle_estimate.py; a reading off the count grid, "
            "e.g. an exact one, passes unchanged); 4096: the realistic plant's encoder, on: chosen on the training "
            "scenario 'tuning'; 0 = the reading as it is")
    late_plan: str = param("wait", choices=("wait", "fall_back"),
                           doc="a plan not done by the cycle it drives from: 'wait' for it (lock-step, offline: the "
                               "same plan at the same cycle, bit for bit) or 'fall_back' to FL+FF for the cycles it "
                               "covers, counted in late_plans (realtime: a cycle never waits for the planner)")
