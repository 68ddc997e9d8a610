"""PD*: the JLO's current torque controller (Sec. 5.2, Eq. 5.12; Zhang et al. [13]).

The proportional term acts on the spring-torque error e = tau_s,des - tau_s (Eq. 5.11); the
"derivative" term acts on the measured motor velocity instead of the error's derivative:

    dtheta_m,des = k_p e + s k_d dtheta_m        (Eq. 5.12 with a sign s)

Sign convention. Eq. 5.12 is printed with s = +1, and that is what we implement by default
(``derivative_sign: as_printed``): it is the controller the thesis simulated and compared against
(Sec. 5.4 calls it "an aggressive controller" with "a much larger overshoot" than FL, which is
what s = +1 gives), so the Chapter 5 comparison is reproduced with it. It is *positive* feedback of
the motor velocity: since the drive tracks its setpoint with unit DC gain (Eq. 3.4), the velocity
loop settles at dtheta_m = k_p e / (1 - k_d), i.e. k_p times 5 for k_d = 0.8, and it is unstable
for k_d >= 1 (the closed velocity loop s^2 + (a1 - k_d) s + (1 - k_d) a0 loses its stability), so
k_d >= 1 is refused with this sign. The physically consistent reading of a PD* with the
derivative on the motor velocity is s = -1: with e = tau_des - tau_s, d e/dt = d tau_des/dt -
(d tau_s/d theta_m) dtheta_m - ..., whose motor-velocity part enters with a minus sign
("proportional control with damping injection" in Zhang et al.'s comparison of exoskeleton torque
controllers). It is selectable (``derivative_sign: damping``) and much slower with these gains;
docs/experiments.md reports both.

Numbers: k_p = 100 (rad/s)/Nm, k_d = 0.8 (Sec. 5.2, as in [11]). The command is clipped to the
drive's velocity limit (628 rad/s, Sec. 5.2); a NaN/inf measurement or reference gives 0 (stop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from jlo_model.params import PlantParams
from jlo_msgs_py.config import ParameterError, param
from jlo_msgs_py.flat_layout import FlatLayout
from numba import njit

from .base import N_S_BASE, S_LAST_COMMAND, S_LIMITED, S_NONFINITE_INPUTS, Controller

_PLANT = PlantParams()  # the one source of default model numbers

_P = FlatLayout("P_")
P_KP = _P.add("P_KP")
P_KD = _P.add("P_KD")
P_SIGN = _P.add("P_SIGN")
P_LIMIT = _P.add("P_LIMIT")
N_P = _P.end()
_P.check(globals())


@dataclass(frozen=True)
class PDStarParams:
    """Parameters of PD* (ROS parameters of the ``pd_star`` node)."""

    kp_rad_s_per_nm: float = param(100.0, lo=0.0, doc="k_p,pd of Eq. 5.12 [(rad/s)/Nm] (Sec. 5.2, as in [11])")
    kd: float = param(0.8, lo=0.0, doc="k_d,pd of Eq. 5.12 [(rad/s)/(rad/s)] (Sec. 5.2, as in [11])")
    derivative_sign: str = param(
        "as_printed", choices=("as_printed", "damping"),
        doc="'as_printed': dtheta_des = k_p e + k_d dtheta_m exactly as Eq. 5.12 is printed (the thesis's "
            "controller; positive velocity feedback); 'damping': - k_d dtheta_m (damping injection)")
    command_limit_rad_s: float = param(_PLANT.motor.velocity_limit_rad_s, lo=0.0, lo_open=True,
                                       doc="command clipped to +- this [rad/s] (drive limit, Sec. 5.2)")

    def validate(self) -> None:
        if self.derivative_sign == "as_printed" and self.kd >= 1.0:
            raise ParameterError(
                f"parameter 'kd' = {self.kd} must be below 1 with derivative_sign 'as_printed': positive motor "
                "velocity feedback with k_d >= 1 makes the velocity loop unstable")


@njit(cache=True, inline="always")
def pd_star_step(t: float, dt: float, meas: np.ndarray, ref: np.ndarray, params: np.ndarray,
                 state: np.ndarray) -> float:
    """The body of :func:`pd_star_law`, inlined where it is called: the per-law offline loops
    (``core/loops.py``) call it directly, the law (ROS node, any other caller) wraps it."""
    tau_s = meas[5]
    dtheta_m = meas[2]
    tau_des = ref[0]
    if not (math.isfinite(tau_s) and math.isfinite(dtheta_m) and math.isfinite(tau_des)):
        state[S_NONFINITE_INPUTS] += 1.0
        state[S_LAST_COMMAND] = 0.0
        return 0.0
    e = tau_des - tau_s  # Eq. 5.11
    u = params[P_KP] * e + params[P_SIGN] * params[P_KD] * dtheta_m  # Eq. 5.12
    limit = params[P_LIMIT]
    if u > limit:
        u = limit
        state[S_LIMITED] += 1.0
    elif u < -limit:
        u = -limit
        state[S_LIMITED] += 1.0
    state[S_LAST_COMMAND] = u
    return u


@njit(cache=True)
def pd_star_law(t: float, dt: float, meas: np.ndarray, ref: np.ndarray, params: np.ndarray,
                state: np.ndarray) -> float:
    """Eq. 5.12: dtheta_m,des = k_p (tau_des - tau_s) + s k_d dtheta_m, clipped; 0 on NaN/inf input."""
    return pd_star_step(t, dt, meas, ref, params, state)


class PDStar(Controller):
    """PD* (Eq. 5.12); see the module docstring for the sign of the motor-velocity term."""

    name = "pd_star"
    Params = PDStarParams
    law = staticmethod(pd_star_law)
    n_state = N_S_BASE

    @staticmethod
    def pack(params: PDStarParams) -> np.ndarray:
        p = np.zeros(N_P)
        p[P_KP] = params.kp_rad_s_per_nm
        p[P_KD] = params.kd
        p[P_SIGN] = -1.0 if params.derivative_sign == "damping" else 1.0
        p[P_LIMIT] = params.command_limit_rad_s
        return p
