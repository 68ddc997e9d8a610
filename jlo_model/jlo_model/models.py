"""Scalar model equations of the JLO, compiled with numba and shared by plant and controllers.

One implementation each: the plant kernel, the controllers (which hold their own parameter copy)
and the identification code all call these functions. All arguments are SI: rad, m, N, Nm, s.
Equation numbers refer to the thesis (``shared/seeds/000_1c2bf3c714daa945.txt``); the model
choices are documented in ``docs/plant_model.md``.
"""

from __future__ import annotations

import math

from numba import njit

# ---- moment arm, Eq. 5.5 -------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def moment_arm_m(theta_e: float, a: float, b: float, alpha: float, beta: float) -> float:
    """r = a b sin(alpha - beta - theta_e) / l, l from the law of cosines (Eq. 5.5).

    ``l = sqrt(a^2 + b^2 - 2 a b cos(alpha - beta - theta_e))`` is the length of the cable run
    between the shank exit (distance ``b`` from the ankle axis) and the foot attachment (distance
    ``a``); ``a b sin(phi) / l`` is then the perpendicular distance of the axis from the cable.
    """
    phi = alpha - beta - theta_e
    length = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(phi))
    return a * b * math.sin(phi) / length


@njit(cache=True, error_model="numpy")
def moment_arm_derivative_m_rad(theta_e: float, a: float, b: float, alpha: float, beta: float) -> float:
    """dr/dtheta_e of Eq. 5.5 (the f(x) term of Eq. 5.4), analytic."""
    phi = alpha - beta - theta_e
    ab = a * b
    length = math.sqrt(a * a + b * b - 2.0 * ab * math.cos(phi))
    # dl/dphi = ab sin(phi) / l, so dr/dphi = ab cos(phi)/l - ab sin(phi) (ab sin(phi)) / l^3;
    # dphi/dtheta_e = -1.
    dr_dphi = ab * math.cos(phi) / length - (ab * math.sin(phi)) ** 2 / length**3
    return -dr_dphi


# ---- spring forces, Eqs. 4.1-4.4 -----------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def power_law_force_n(x_m: float, k: float, p: float) -> float:
    """F = k x^p for x > 0, else 0 (Eqs. 4.3 / 4.4); x is a cable deflection [m].

    Motor side: x = lambda theta_m (Eq. 4.3); load side: x = r theta_e (Eq. 4.4).
    """
    if x_m <= 0.0:
        return 0.0
    return k * x_m**p


@njit(cache=True, error_model="numpy")
def power_law_inverse_m(force_n: float, k: float, p: float) -> float:
    """Analytic inverse of Eq. 4.3: x = (F / k)^(1/p) for F > 0, else 0 (Sec. 4.3)."""
    if force_n <= 0.0:
        return 0.0
    return (force_n / k) ** (1.0 / p)


@njit(cache=True, error_model="numpy")
def polynomial_force_n(x_m: float, k1: float, k2: float, k3: float, k4: float, k5: float) -> float:
    """F = sum_n k_n x^n for x > 0, else 0 (Eqs. 4.1 / 4.2), Horner form."""
    if x_m <= 0.0:
        return 0.0
    return x_m * (k1 + x_m * (k2 + x_m * (k3 + x_m * (k4 + x_m * k5))))


@njit(cache=True, error_model="numpy")
def load_deflection_m(theta_e: float, r: float, transmission_ratio: float, deflection_limit_m: float) -> float:
    """Load-side spring deflection of Eqs. 4.2 / 4.4 [m], ``transmission_ratio * r * theta_e``, held at
    its validity bound.

    The Eq. 4.8 polynomial was fitted on the small deflections of the locked-motor walking
    experiment (Sec. 4.1, Fig. 4.3); at the full ~1 cm of a normal gait it returns hundreds of Nm.
    Only ``transmission_ratio`` of the attachment travel reaches the spring (the cuff and soft
    tissue take the rest), and beyond ``deflection_limit_m`` the model is held at its value at the
    bound (both assumptions, see ``docs/plant_model.md``). Controllers that feed the disturbance
    forward (Eq. 5.3) use this same function, so plant and model agree.
    """
    x = transmission_ratio * r * theta_e
    if x > deflection_limit_m:
        return deflection_limit_m
    return x


# ---- friction, Eq. B.3 ---------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def friction_force_n(cable_velocity_m_s: float, alpha0: float, alpha1: float, alpha2: float,
                     stribeck_velocity: float) -> float:
    """Steady-state LuGre map F = (alpha0 + alpha1 exp(-(v/v0)^2)) sgn(v) + alpha2 v (Eq. B.3).

    The thesis prints the exponent as ``-(q/v0)^2``; with q the position that would not be a
    Stribeck curve, so the velocity ``q'`` is used, as in the standard LuGre model (Eq. B.1).
    sgn(0) = 0: at rest the static map gives no force.
    """
    v = cable_velocity_m_s
    if v > 0.0:
        sgn = 1.0
    elif v < 0.0:
        sgn = -1.0
    else:
        sgn = 0.0
    ratio = v / stribeck_velocity
    return (alpha0 + alpha1 * math.exp(-ratio * ratio)) * sgn + alpha2 * v
