"""Spring, load and motor torque of the plant kernel (Chapters 2, 4, 5, App. B; moved out of
``kernel.py``, which re-exports every name): the spring forces of Eqs. 4.1-4.4 with the moment arm
of Eq. 5.5, the motor torque of Eq. 2.4 with the cable friction of Eq. B.3, and the played-back
ankle kinematics."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from jlo_model.gait import eval_profile_all, gait_phase
from jlo_model.models import (
    friction_force_n,
    load_deflection_m,
    moment_arm_m,
    polynomial_force_n,
    power_law_force_n,
)
from numba import njit

from .layout import (
    LIMIT_LOAD_MODEL_RANGE,
    P_CABLE_MASS,
    P_CONNECTED,
    P_DAMPING,
    P_FR_A0,
    P_FR_A1,
    P_FR_A2,
    P_FR_V0,
    P_GAIT_LOCKED,
    P_GEO_A,
    P_GEO_ALPHA,
    P_GEO_B,
    P_GEO_BETA,
    P_GRAVITY,
    P_INERTIA,
    P_LAMBDA,
    P_LOAD_K,
    P_LOAD_MODEL,
    P_LOAD_P,
    P_LOAD_POLY,
    P_LOAD_RATIO,
    P_LOAD_XMAX,
    P_PHASE_OFFSET,
    P_SPRING_K,
    P_SPRING_MODEL,
    P_SPRING_P,
    P_SPRING_POLY,
    P_STRIDE,
    P_TAU_MAX,
)

LoadCoefficients = namedtuple("LoadCoefficients", (
    "connected", "lam", "inertia", "damping", "cable_mass", "gravity", "tau_max",
    "spring_model", "spring_k", "spring_p", "sk1", "sk2", "sk3", "sk4", "sk5",
    "load_model", "lk1", "lk2", "lk3", "lk4", "lk5", "load_k", "load_p", "load_xmax", "load_ratio",
    "geo_a", "geo_b", "geo_alpha", "geo_beta",
    "fr_a0", "fr_a1", "fr_a2", "fr_v0",
    "stride", "phase_offset", "locked",
))
LoadCoefficients.__doc__ = "Spring, load, geometry, friction, gait and torque parameters (Chs. 2, 4, 5, B)."


@njit(cache=True, error_model="numpy", inline="always")
def load_coefficients(p: np.ndarray) -> LoadCoefficients:
    """Bundle the spring/load/geometry/friction/gait/torque parameters from ``p``."""
    return LoadCoefficients(
        p[P_CONNECTED] > 0.5, p[P_LAMBDA], p[P_INERTIA], p[P_DAMPING], p[P_CABLE_MASS], p[P_GRAVITY],
        p[P_TAU_MAX],
        p[P_SPRING_MODEL], p[P_SPRING_K], p[P_SPRING_P], p[P_SPRING_POLY], p[P_SPRING_POLY + 1],
        p[P_SPRING_POLY + 2], p[P_SPRING_POLY + 3], p[P_SPRING_POLY + 4],
        p[P_LOAD_MODEL], p[P_LOAD_POLY], p[P_LOAD_POLY + 1], p[P_LOAD_POLY + 2], p[P_LOAD_POLY + 3],
        p[P_LOAD_POLY + 4], p[P_LOAD_K], p[P_LOAD_P], p[P_LOAD_XMAX], p[P_LOAD_RATIO],
        p[P_GEO_A], p[P_GEO_B], p[P_GEO_ALPHA], p[P_GEO_BETA],
        p[P_FR_A0], p[P_FR_A1], p[P_FR_A2], p[P_FR_V0],
        p[P_STRIDE], p[P_PHASE_OFFSET], p[P_GAIT_LOCKED] > 0.5,
    )



@njit(cache=True, error_model="numpy", inline="always")
def ankle_kinematics(t: float, lc: LoadCoefficients, breaks: np.ndarray, coefs: np.ndarray
                     ) -> tuple[float, float, float]:
    """(theta_e [rad], dtheta_e/dt [rad/s], d2theta_e/dt2 [rad/s^2]) of the gait playback at t."""
    if lc.locked:
        return 0.0, 0.0, 0.0
    period = lc.stride
    th, d1, d2 = eval_profile_all(breaks, coefs, gait_phase(t, period, lc.phase_offset))
    return th, d1 / period, d2 / (period * period)


@njit(cache=True, error_model="numpy", inline="always")
def spring_forces(theta_m: float, theta_e: float, lc: LoadCoefficients) -> tuple[float, float, float, int]:
    """(F_s,m [N], F_s,e [N], r [m], limit bits) for the connected configuration.

    F_s,m: Eq. 4.3 (power law) or Eq. 4.1 with Eq. 4.7 (polynomial) of x = lambda theta_m.
    F_s,e: Eq. 4.2 with Eq. 4.8 (polynomial) or Eq. 4.4 (power law) of x = ratio * r theta_e
    (``load.transmission_ratio``), held at the validity bound ``load.deflection_limit_m`` (bit
    LIMIT_LOAD_MODEL_RANGE when it is), or 0.
    r: Eq. 5.5. The spring torque is then tau_s = r (F_s,m - F_s,e), Eq. 4.6 / 5.2.
    """
    flags = 0
    r = moment_arm_m(theta_e, lc.geo_a, lc.geo_b, lc.geo_alpha, lc.geo_beta)
    x_m = lc.lam * theta_m
    if lc.spring_model < 0.5:
        f_m = power_law_force_n(x_m, lc.spring_k, lc.spring_p)
    else:
        f_m = polynomial_force_n(x_m, lc.sk1, lc.sk2, lc.sk3, lc.sk4, lc.sk5)
    f_e = 0.0
    if lc.load_model < 1.5:
        x_e = load_deflection_m(theta_e, r, lc.load_ratio, lc.load_xmax)
        if x_e < lc.load_ratio * r * theta_e:
            flags |= LIMIT_LOAD_MODEL_RANGE
        if lc.load_model < 0.5:
            f_e = polynomial_force_n(x_e, lc.lk1, lc.lk2, lc.lk3, lc.lk4, lc.lk5)
        else:
            f_e = power_law_force_n(x_e, lc.load_k, lc.load_p)
    return f_m, f_e, r, flags


@njit(cache=True, error_model="numpy", inline="always")
def motor_torque_nm(accel: float, vel: float, f_spring: float, r: float, ddtheta_e: float,
                    lc: LoadCoefficients) -> tuple[float, float]:
    """(tau_m [Nm], F_f [N]): motor torque of Eq. 2.4 and the cable friction of Eq. B.3.

    tau_m = I_c theta_m'' + B_c theta_m' + lambda (m_c (lambda theta_m'' - r theta_e'') + F_s
    + m_c g + F_f), with F_s = F_s,m - F_s,e the cable force (tau_s / r, Eq. 4.6) and F_f the
    static friction map at the cable velocity lambda theta_m' (the cable slides in its sheath
    with the ball-screw nut). Disconnected (Ch. 3): the screw is off, only I_c and B_c remain.
    """
    tau = lc.inertia * accel + lc.damping * vel
    if not lc.connected:
        return tau, 0.0
    lam = lc.lam
    f_f = friction_force_n(lam * vel, lc.fr_a0, lc.fr_a1, lc.fr_a2, lc.fr_v0)
    mc = lc.cable_mass
    tau += lam * (mc * (lam * accel - r * ddtheta_e) + f_spring + mc * lc.gravity + f_f)
    return tau, f_f


@njit(cache=True, error_model="numpy")
def spring_torques_nm(theta_m: np.ndarray, theta_e: np.ndarray, p: np.ndarray) -> np.ndarray:
    """tau_s = r (F_s,m - F_s,e) (Eq. 4.6) of the connected configuration for given angles [Nm],
    without sensor noise: :func:`spring_forces` itself, for replaying recorded angles (the
    identification's closed-loop check), so that check and the plant share one model."""
    lc = load_coefficients(p)
    out = np.empty(theta_m.size)
    for i in range(theta_m.size):
        f_m, f_e, r, _flags = spring_forces(theta_m[i], theta_e[i], lc)
        out[i] = r * (f_m - f_e)
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _load_state(t: float, theta_m: float, lc: LoadCoefficients, breaks: np.ndarray, coefs: np.ndarray
                ) -> tuple[float, float, float, float, float, float, int]:
    """(theta_e, dtheta_e, ddtheta_e, F_s,m, F_s,e, r, bits) at time t and motor position theta_m."""
    th, dth, ddth = ankle_kinematics(t, lc, breaks, coefs)
    f_m, f_e, r, flags = load_forces(theta_m, th, lc)
    return th, dth, ddth, f_m, f_e, r, flags


@njit(cache=True, error_model="numpy", inline="always")
def load_forces(theta_m: float, theta_e: float, lc: LoadCoefficients) -> tuple[float, float, float, int]:
    """(F_s,m, F_s,e, r, bits) at motor position theta_m and ankle angle theta_e: the spring's
    forces when the cable is connected, none when it is not (Ch. 3: no cable, no spring; r is still
    reported for the record)."""
    if lc.connected:
        return spring_forces(theta_m, theta_e, lc)
    return 0.0, 0.0, moment_arm_m(theta_e, lc.geo_a, lc.geo_b, lc.geo_alpha, lc.geo_beta), 0
