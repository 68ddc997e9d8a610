"""Score a :class:`~.trace.RunTrace` the way Sec. 5.3 does: pure, from arrays only."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import metrics as M
from .scenario import Scenario
from .trace import RunTrace


@dataclass
class Score:
    label: str
    scalars: dict[str, float]  # rmse_nm, rmse_pulses_nm, rmse_phase_averaged_nm, rise_time_s, ...
    profile: M.PhaseProfile
    step: M.StepMetrics | None
    limits: M.LimitCounts
    switch: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"label": self.label, **{k: _num(v) for k, v in self.scalars.items()}}
        out["limits"] = self.limits.as_dict()
        out["rmse_per_phase_bin_nm"] = [_num(v) for v in self.profile.rmse_per_bin]
        out["strides_averaged"] = self.profile.strides
        if self.switch:
            out["switch"] = {k: _num(v) for k, v in self.switch.items()}
        return out


def _num(v: float) -> float | None:
    """JSON has no NaN: missing values are null."""
    v = float(v)
    return None if math.isnan(v) else v


def scored_torque(trace: RunTrace, scenario: Scenario) -> np.ndarray:
    """The torque a run is scored on: the loadcell's with ideal sensors (where it is exact), the
    torque the wearer receives (``tau_delivered``, from the plant's internals) with the sensor model
    on, since the loadcell's noise and offset are not the wearer's."""
    if scenario.plant_params().sensors.enabled:
        if not np.all(np.isfinite(trace.tau_delivered)):
            raise ValueError(f"{trace.label}: the run has no delivered torque (no plant internals) to score "
                             "realistic sensing on")
        return trace.tau_delivered
    return trace.tau_s


def score(trace: RunTrace, scenario: Scenario) -> Score:
    ms = scenario.metrics
    t = trace.t_s
    period_s = trace.control_period_ns * 1e-9
    tau = scored_torque(trace, scenario)
    scalars: dict[str, float] = {"rmse_nm": M.rmse(tau, trace.tau_des),
                                 "rmse_loadcell_nm": M.rmse(trace.tau_s, trace.tau_des)}
    tail = int(round(ms.pulse_tail_s / period_s))
    windows = M.active_windows(trace.tau_des)
    if str(scenario.reference.get("shape", "")).endswith("_pulses") and windows:
        in_pulse = M.pulse_mask(trace.tau_des, tail)
        scalars["rmse_pulses_nm"] = M.rmse(tau, trace.tau_des, in_pulse)
        # Between pulses the wearer is the only source of error: what the Eq. 5.3 feedforward is for.
        scalars["rmse_between_pulses_nm"] = M.rmse(tau, trace.tau_des, ~in_pulse)
        scalars["pulses"] = float(len(windows))
    else:
        scalars["rmse_pulses_nm"] = math.nan
        scalars["rmse_between_pulses_nm"] = math.nan
    phase, stride = M.stride_phase(t, trace.heel_strikes_s())
    profile = M.phase_profile(phase, tau, trace.tau_des, ms.phase_bins, stride=stride)
    scalars["rmse_phase_averaged_nm"] = profile.rmse_of_mean
    scalars["max_abs_error_nm"] = float(np.max(np.abs(trace.tau_des - tau))) if trace.n else math.nan
    # (nanmax: on a plant's wall clock a cycle may have gone without a command)
    scalars["max_abs_command_rad_s"] = float(np.nanmax(np.abs(trace.command))) if trace.n else math.nan
    step = None
    if ms.step_final_nm != ms.step_initial_nm:
        win = (t >= ms.step_time_s) & (t <= ms.step_time_s + ms.step_window_s)
        step = M.step_metrics(t[win], tau[win], ms.step_time_s, ms.step_final_nm, ms.step_initial_nm)
        scalars.update(rise_time_s=step.rise_time_s, overshoot_percent=step.overshoot_percent,
                       settling_time_s=step.settling_time_s)
    limits = M.limit_counts(trace.flags)
    sw: dict[str, float] = {}
    if trace.switch_cycles:
        sw = switch_transient(trace, trace.switch_cycles[0])
    return Score(trace.label, scalars, profile, step, limits, sw)


def switch_transient(trace: RunTrace, cycle: int, window_s: float = 0.2) -> dict[str, float]:
    """How the handover looks: command jump at the switch against the run's typical cycle-to-cycle
    change, and the tracking error just after the switch against just before it."""
    i = int(np.searchsorted(trace.stamp_ns, cycle * trace.control_period_ns))
    if i <= 0 or i >= trace.n:
        return {}
    w = max(1, int(round(window_s / (trace.control_period_ns * 1e-9))))
    du = np.abs(np.diff(trace.command))
    du = du[np.isfinite(du)]
    before = trace.error[max(0, i - w):i]
    after = trace.error[i:i + w]
    return {
        "switch_cycle": float(cycle),
        "switch_time_s": float(trace.t_s[i]),
        "command_jump_rad_s": float(abs(trace.command[i] - trace.command[i - 1])),
        "command_step_p99_rad_s": float(np.percentile(du, 99)) if du.size else math.nan,
        "command_step_max_rad_s": float(du.max()) if du.size else math.nan,
        "max_abs_error_before_nm": float(np.max(np.abs(before))),
        "max_abs_error_after_nm": float(np.max(np.abs(after))),
        "max_tau_s_nm": float(np.max(trace.tau_s)),
        "max_tau_des_nm": float(np.max(trace.tau_des)),
    }
