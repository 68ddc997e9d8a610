"""The plant's gait phase (true or as the controller side estimates it) over the next cycles, for
sampling gait-triggered torque references offline (pure, no rclpy)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def plant_gait_phases(plant: Any, n_cycles: int) -> tuple[np.ndarray, np.ndarray]:
    """Gait phase and stride period of the plant for its next ``n_cycles`` cycles (from the current one).

    The phase is the plant kernel's own output ``y[Y_PHASE]`` (it depends on time only), obtained
    by running a copy of the plant open loop, so it equals bit for bit what the plant node
    publishes on /jlo/gait/phase. The stride period is NaN when the ankle is locked.
    """
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    n = int(n_cycles)
    shadow = Plant(plant.params, getattr(plant, "profile", None))
    shadow.x[:] = plant.x
    shadow.y[:] = plant.y
    shadow.cycle = plant.cycle
    phases = np.empty(n)
    phases[0:1] = plant.y[K.Y_PHASE]
    if n > 1:
        res = run_open_loop(shadow, np.zeros(n - 1))
        phases[1:] = res.outputs[1:, K.Y_PHASE]
    locked = plant.params.gait.mode == "locked"
    stride = np.full(n, math.nan if locked else plant.params.gait.stride_period_s)
    return phases[:n], stride




def plant_estimated_phases(plant: Any, n_cycles: int, estimator: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`plant_gait_phases`, but the controller side's estimate: the phase
    estimator core (``core/phase_estimator.py``, fresh, as the node starts with the plant) run
    over the ankle angle and velocity of /jlo/state of those cycles, from a copy of the plant run
    open loop. Equals bit for bit what the ``phase_estimator`` node publishes on
    /jlo/gait/phase_estimate for them. ``estimator``: its parameters (default: the defaults)."""
    from jlo_sim.core import kernel as K
    from jlo_sim.core.closed_loop import run_open_loop
    from jlo_sim.core.plant import Plant

    from .phase_estimator import PhaseEstimator

    n = int(n_cycles)
    shadow = Plant(plant.params, getattr(plant, "profile", None))
    shadow.x[:] = plant.x
    shadow.y[:] = plant.y
    shadow.cycle = plant.cycle
    meas = np.empty((n, 2))
    meas[0:1, 0] = plant.y[K.Y_THETA_E]
    meas[0:1, 1] = plant.y[K.Y_DTHETA_E]
    if n > 1:
        res = run_open_loop(shadow, np.zeros(n - 1))
        meas[1:, 0] = res.outputs[1:, K.Y_THETA_E]
        meas[1:, 1] = res.outputs[1:, K.Y_DTHETA_E]
    period_ns = plant.params.control_period_ns
    t = np.array([float((plant.cycle + i) * period_ns) * 1e-9 for i in range(n)])
    est = PhaseEstimator(estimator).run(t, meas[:n, 0], meas[:n, 1])
    return est[:, 0].copy(), est[:, 2].copy()
