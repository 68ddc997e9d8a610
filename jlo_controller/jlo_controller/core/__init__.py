"""Pure controller cores and torque references (never import rclpy).

The public API (used by the ROS nodes and by the experiment runner)::

    from jlo_controller.core import PDStar, FeedbackLinearizing, make_reference, simulate
    ctrl = FeedbackLinearizing()                       # defaults = thesis numbers + plant model
    ref = make_reference("trapezoid_pulses", rise_time_s=0.02)
    run = simulate(Plant(PlantParams()), ctrl, ref, n_cycles=5000)

See docs/controllers.md. ``simulate`` and the other offline runs exist where ``jlo_sim`` (the
simulator) is installed; the laws, references and the phase estimator need only ``jlo_model``.
"""

import importlib.util

from .base import ENTRY_POINT_GROUP, Controller, available, create, get, register
from .feedback_linearizing import FeedbackLinearizing, FeedbackLinearizingParams, ModelParams, SpringModelParams
from .ilc import ILCParams
from .ilc_controllers import FLILC, FLILCParams, PDStarILC, PDStarILCParams
from .pd_star import PDStar, PDStarParams
from .phase_estimator import PhaseEstimator, PhaseEstimatorParams, estimate_phases, phase_error
from .references import (
    SHAPES,
    ChirpParams,
    CsvParams,
    PulseParams,
    Reference,
    ReferenceParams,
    SineParams,
    StepParams,
    make_reference,
    plant_estimated_phases,
    plant_gait_phases,
    reference_params,
    reference_value,
)

# The offline runs need the simulator; a hardware install (no jlo_sim) has the laws without them.
if importlib.util.find_spec("jlo_sim") is not None:
    from .loops import LOOPS  # noqa: F401  registers the on-disk-cached closed loops
    from .offline import OfflineRun, SwitchedRun, references_for, simulate, simulate_switched


__all__ = [
    "ENTRY_POINT_GROUP", "Controller", "available", "create", "get", "register",
    "FeedbackLinearizing", "FeedbackLinearizingParams", "ModelParams", "SpringModelParams",
    "PDStar", "PDStarParams",
    "ILCParams", "FLILC", "FLILCParams", "PDStarILC", "PDStarILCParams",
    "OfflineRun", "SwitchedRun", "references_for", "simulate", "simulate_switched",
    "SHAPES", "ChirpParams", "CsvParams", "PulseParams", "Reference", "ReferenceParams", "SineParams", "StepParams",
    "make_reference", "plant_gait_phases", "reference_params", "reference_value",
    "PhaseEstimator", "PhaseEstimatorParams", "estimate_phases", "phase_error", "plant_estimated_phases",
]
