"""A loadcell calibration error of +-0.1 Nm (ordinary drift against the 0.05 Nm slack threshold):
the mechanism it triggers without the known-slack detection, and what the online offset estimate
leaves of it (feedback_linearizing.py, point 5)."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_controller.core import create, make_reference, simulate
from jlo_controller.core.feedback_linearizing import S_OFFSET
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant

PULSES = {"shape": "trapezoid_pulses", "pulses": {"peak_nm": 10.0, "duration_s": 0.1, "period_s": 0.975,
                                                    "rise_time_s": 0.02, "fall_time_s": 0.02,
                                                    "first_pulse_start_s": 0.5}}
N = 10000


def _run(offset_nm: float, robust: bool) -> tuple[float, float, float]:
    """(RMSE against the torque the wearer receives, estimated offset, deepest motor position)."""
    pp = load_plant_params({"sensors": {"enabled": True, "seed": 2, "loadcell_noise_std_nm": 0.0,
                                        "loadcell_offset_nm": offset_nm}})
    extra = {} if robust else {"slack_margin_rad": 1e6, "loadcell_offset_time_constant_s": 0.0}
    ctrl = create("feedback_linearizing", {"feedforward": True, **extra})
    run = simulate(Plant(pp), ctrl, make_reference(PULSES), N)
    y = run.outputs[:N]
    e = run.references[:N, 0] - y[:, K.Y_TAU_S_TRUE]
    return float(np.sqrt(np.mean(e**2))), float(ctrl.state[S_OFFSET]), float(y[:, K.Y_THETA_M_TRUE].min())


def test_a_positive_offset_hides_the_slack_cable_without_the_position_check() -> None:
    _, _, deep = _run(0.1, robust=False)
    _, _, nominal = _run(0.0, robust=False)
    assert deep < nominal - 10.0  # the motor unwinds far past where it goes without the offset


@pytest.mark.parametrize("offset_nm", [0.1, -0.1])
def test_the_offset_is_estimated_and_costs_little(offset_nm: float) -> None:
    nominal, est0, _ = _run(0.0, robust=True)
    assert est0 == 0.0  # an exact loadcell: the estimate stays exactly 0 (ideal runs bit for bit)
    rmse, est, _ = _run(offset_nm, robust=True)
    assert est == pytest.approx(offset_nm, abs=0.03)  # learned only on the known-slack cycles (~10 % of them)
    assert rmse <= 1.1 * nominal
