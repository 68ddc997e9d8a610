"""Closing the loop: simulate the plant with the identified parameters and compare with the bag.

For each experiment the plant core (``jlo_sim.core``) is run with the identified parameter set on
the commands recorded in the bag, from the recorded initial motor position, and the signal the
experiment is about is compared with the recording (NRMSE normalized by the recorded range):

* motor: the motor velocity, plant ``configuration: disconnected`` (Ch. 3);
* stiffness: the spring torque, ankle locked (Sec. 4.1 exp. 1);
* friction: the motor torque on the constant-velocity samples (Sec. B.1);
* load: the spring torque of the plant's spring model (Eq. 4.6 with the load-side deflection
  x = transmission_ratio * r * theta_e held at the load bound, ``models.load_deflection_m``)
  evaluated on the recorded motor and ankle angles: the wearer, not the plant, moves the ankle
  (exp. 2).

Each comparison is also made with the parameters the simulation started from (the defaults or
``--base-params``), so that the report shows what the identification changed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from jlo_model.params import PlantParams
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant, kernel_data

from .core.friction import steady_samples
from .core.signals import nrmse
from .rundata import RunData


@dataclass
class Validation:
    experiment: str
    signal: str
    unit: str
    nrmse_identified: float
    nrmse_base: float
    t_s: np.ndarray
    measured: np.ndarray
    simulated: np.ndarray
    simulated_base: np.ndarray

    def summary(self) -> dict[str, Any]:
        return {"experiment": self.experiment, "signal": self.signal, "nrmse_identified": float(self.nrmse_identified),
                "nrmse_base": float(self.nrmse_base)}


def _sim_params(params: PlantParams, run: RunData, configuration: str, locked: bool) -> PlantParams:
    rate = run.sample_rate_hz
    physics = params.physics_rate_hz
    if abs(physics / rate - round(physics / rate)) > 1e-9:
        physics = rate * max(1, int(params.physics_rate_hz // rate))
    gait = replace(params.gait, mode="locked") if locked else params.gait
    return replace(params, configuration=configuration, control_rate_hz=rate, physics_rate_hz=physics, gait=gait)


def _simulate(params: PlantParams, run: RunData) -> np.ndarray:
    plant = Plant(params)
    plant.reset(motor_position_rad=float(run.theta_m[0]))
    res = run_open_loop(plant, run.command)
    return res.outputs[:-1]


def spring_torque_nm(theta_m: np.ndarray, theta_e: np.ndarray, params: PlantParams) -> np.ndarray:
    """The plant's spring torque tau_s = r (F_s,m - F_s,e) (Eq. 4.6) for recorded angles, noise-free:
    the kernel's own ``spring_forces`` (motor side Eq. 4.3 / 4.1, load side Eq. 4.2 / 4.4 of the
    scaled and bounded deflection, r of Eq. 5.5), so this check uses exactly the plant's model."""
    connected = dataclasses.replace(params, configuration="connected")
    return K.spring_torques_nm(np.ascontiguousarray(theta_m, dtype=float),
                               np.ascontiguousarray(theta_e, dtype=float), kernel_data(connected).p)


def validate(experiment: str, run: RunData, identified: PlantParams, base: PlantParams) -> Validation:
    """Compare the recording with the plant simulated with ``identified`` (and with ``base``)."""
    t = (run.stamp_ns - run.stamp_ns[0]) * 1e-9
    if experiment == "load":
        sims = [spring_torque_nm(run.theta_m, run.theta_e, prm) for prm in (identified, base)]
        meas = run.tau_s
        return Validation(experiment, "spring torque tau_s", "Nm", nrmse(meas, sims[0]), nrmse(meas, sims[1]), t,
                          meas, sims[0], sims[1])
    if experiment == "motor":
        cfg, locked, col, signal, unit = "disconnected", False, K.Y_DTHETA_M, "motor velocity", "rad/s"
        meas = run.dtheta_m
    elif experiment == "stiffness":
        cfg, locked, col, signal, unit = "connected", True, K.Y_TAU_S, "spring torque tau_s", "Nm"
        meas = run.tau_s
    elif experiment == "friction":
        cfg, locked, col, signal, unit = "connected", True, K.Y_TAU_M, "motor torque tau_m (constant velocity)", "Nm"
        meas = run.tau_m
    else:
        raise ValueError(f"unknown experiment {experiment!r}")
    sims = [_simulate(_sim_params(prm, run, cfg, locked), run)[:, col] for prm in (identified, base)]
    if experiment == "friction":
        mask, _ = steady_samples(run.command, run.sample_rate_hz)
        if mask.any():
            t, meas, sims = t[mask], meas[mask], [s[mask] for s in sims]
    return Validation(experiment, signal, unit, nrmse(meas, sims[0]), nrmse(meas, sims[1]), t, meas, sims[0], sims[1])
