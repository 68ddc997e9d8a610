"""The motor of the plant kernel: one physics sub-step of the drive (moved out of ``kernel.py``,
which re-exports every name).

Motor (Chapter 3). State ``x = [theta_m, x1, x2, x3]``: the motor position [rad] and the
observer-canonical states of the drive's closed-loop velocity transfer function, ``x1`` being
the motor velocity [rad/s]. For Eq. 3.4, H(s) = (b1 s + b0) / (s^2 + a1 s + a0):

    x1' = -a1 x1 + x2 + b1 u      (x1' is the motor acceleration, Eq. 3.11)
    x2' = -a0 x1 + b0 u           (x2 acts as the drive's velocity-error integrator)

and likewise with three states for Eq. 3.5 (``plant.state_space``). Between limits a sub-step
is the exact zero-order-hold discretisation ``x+ = Ad x + Bd u`` of this linear system
(``plant.discretize``), so it matches ``scipy.signal.lsim`` to rounding. Limits (Sec. 5.2:
acceleration 24678 rad/s^2, velocity 628 rad/s, software endstops -40/90 rad; Ch. 3/7) act on
the motor state after the linear step. While a limit is active, the drive's internal states are
set to the values consistent with the limited motion (tracking anti-windup, as a velocity drive
with a current limit does): x1' equals the limited acceleration and x1'' = 0, so nothing winds
up and the response leaves the limit smoothly. See ``motor_substep`` and docs/plant_model.md.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .layout import (
    LIMIT_ACCELERATION,
    LIMIT_POSITION,
    LIMIT_VELOCITY,
    P_ACC_MAX,
    P_ACC_MODE,
    P_ACC_SHIFT,
    P_CONNECTED,
    P_DT,
    P_POS_LIMIT_DECEL,
    P_POS_MAX,
    P_POS_MIN,
    P_TF_A_MID,
    P_TF_A_TOP,
    P_TF_B_MID,
    P_TF_B_TOP,
    P_TF_ORDER,
    P_VEL_MAX,
)

MotorCoefficients = namedtuple("MotorCoefficients", (
    "ad00", "ad01", "ad02", "ad03", "ad10", "ad11", "ad12", "ad13",
    "ad20", "ad21", "ad22", "ad23", "ad30", "ad31", "ad32", "ad33",
    "bd0", "bd1", "bd2", "bd3",
    "dt", "a_max", "v_max", "connected", "pos_min", "pos_max",
    "a_top", "b_top", "a_mid", "b_mid", "third_order",
    "pos_decel",  # braking envelope before the software endstops
))
MotorCoefficients.__doc__ = "ZOH sub-step matrices and limits of the motor (see ``motor_substep``)."


@njit(cache=True, error_model="numpy", inline="always")
def motor_coefficients(p: np.ndarray, ad: np.ndarray, bd: np.ndarray) -> MotorCoefficients:
    """Bundle the motor's ZOH matrices (``plant.discretize``) and limits from ``p``."""
    # In 'command_derivative' mode the motion itself is not acceleration-limited.
    a_max = p[P_ACC_MAX] if p[P_ACC_MODE] < 0.5 else math.inf
    # Without an acceleration limit on the motion there is no braking envelope (clamp)
    pos_decel = p[P_POS_LIMIT_DECEL] > 0.5 and p[P_ACC_MODE] < 0.5
    return MotorCoefficients(
        ad[0, 0], ad[0, 1], ad[0, 2], ad[0, 3], ad[1, 0], ad[1, 1], ad[1, 2], ad[1, 3],
        ad[2, 0], ad[2, 1], ad[2, 2], ad[2, 3], ad[3, 0], ad[3, 1], ad[3, 2], ad[3, 3],
        bd[0], bd[1], bd[2], bd[3],
        p[P_DT], a_max, p[P_VEL_MAX], p[P_CONNECTED] > 0.5, p[P_POS_MIN], p[P_POS_MAX],
        p[P_TF_A_TOP], p[P_TF_B_TOP], p[P_TF_A_MID], p[P_TF_B_MID], p[P_TF_ORDER] > 2.5,
        pos_decel,
    )



@njit(cache=True, error_model="numpy", inline="always")
def _braking_velocity(x: float, v: float, stop: float, a_max: float, dt: float) -> float:
    """Largest velocity w at the end of a sub-step of constant acceleration from (x, v) such that
    the position then, x + (v + w) dt / 2, plus the braking distance w^2 / (2 a_max) is at most
    ``stop`` (the braking envelope; moving towards +, mirror the arguments for -). Braking at
    a_max keeps x + v^2 / (2 a_max) constant exactly, so once inside, the envelope is kept.
    Returns -inf when no w >= -inf satisfies it (already past the envelope)."""
    c = x + 0.5 * v * dt - stop
    disc = a_max * a_max * dt * dt - 8.0 * a_max * c
    if disc < 0.0:
        return -math.inf
    return 0.5 * (-a_max * dt + math.sqrt(disc))


@njit(cache=True, error_model="numpy", inline="always")
def motor_substep(x0: float, x1: float, x2: float, x3: float, u: float, mc: MotorCoefficients
                  ) -> tuple[float, float, float, float, float, int]:
    """One physics sub-step of the motor. Returns (x0, x1, x2, x3, acceleration, limit bits).

    1. Exact ZOH step of the linear drive model (Eq. 3.4 / 3.5): x+ = Ad x + Bd u.
    2. Acceleration limit (Sec. 3.2, 24678 rad/s^2): if the sub-step's mean acceleration
       (x1+ - x1) / dt exceeds it, the sub-step is redone at the constant limit acceleration;
       if only the end-of-step acceleration exceeds it, that is clipped.
    3. Velocity limit (6000 rpm = 628 rad/s safety limit, Ch. 3): velocity clipped, the
       position corrected for the clipped part (trapezoid), acceleration 0.
    4. Software endstops (connected only, -40/90 rad, Ch. 3). ``motor.position_limit_mode``
       ``clamp`` (the thesis's behaviour): position clamped, a velocity into the stop is zeroed
       (a hard stop within one sub-step), acceleration 0. ``decelerate`` (default; an
       assumption beyond the thesis, as a drive's software position limit does): a braking
       envelope first -- the velocity towards a stop is capped so that the position after the
       sub-step plus the braking distance v^2 / (2 a_max) stays inside the stop
       (:func:`_braking_velocity`), never reduced by more than a_max dt per sub-step, so the
       motor decelerates at the acceleration limit and comes to rest at the stop; the clamp
       then only catches what the envelope could not (a start beyond it).

    Tracking anti-windup whenever a limit acted: x2 is set so that x1' = -a_top x1 + x2 + b_top u
    equals the limited acceleration, and for Eq. 3.5 x3 so that x2' = a_top x1'', i.e. x1'' = 0
    (u is held): the limited motion is an equilibrium of the drive's internal dynamics instead of
    a wind-up, and the response leaves the limit smoothly. For Eq. 3.4 there is no x3 (0).
    """
    dt = mc.dt
    a_max = mc.a_max
    n0 = mc.ad00 * x0 + mc.ad01 * x1 + mc.ad02 * x2 + mc.ad03 * x3 + mc.bd0 * u
    n1 = mc.ad10 * x0 + mc.ad11 * x1 + mc.ad12 * x2 + mc.ad13 * x3 + mc.bd1 * u
    n2 = mc.ad20 * x0 + mc.ad21 * x1 + mc.ad22 * x2 + mc.ad23 * x3 + mc.bd2 * u
    n3 = mc.ad30 * x0 + mc.ad31 * x1 + mc.ad32 * x2 + mc.ad33 * x3 + mc.bd3 * u
    flags = 0
    dv = n1 - x1
    if abs(dv) > a_max * dt * (1.0 + 1e-12):
        accel = a_max if dv > 0.0 else -a_max
        n0 = x0 + x1 * dt + 0.5 * accel * dt * dt
        n1 = x1 + accel * dt
        flags |= LIMIT_ACCELERATION
    else:
        accel = -mc.a_top * n1 + n2 + mc.b_top * u
        if abs(accel) > a_max:
            accel = a_max if accel > 0.0 else -a_max
            flags |= LIMIT_ACCELERATION
    if abs(n1) > mc.v_max:
        v_lim = mc.v_max if n1 > 0.0 else -mc.v_max
        n0 -= 0.5 * (n1 - v_lim) * dt
        n1 = v_lim
        accel = 0.0
        flags |= LIMIT_VELOCITY
    if mc.connected:
        if mc.pos_decel:
            if n1 > 0.0:
                v_cap = _braking_velocity(x0, x1, mc.pos_max, a_max, dt)
                if n1 > v_cap:
                    n1 = max(v_cap, x1 - a_max * dt, 0.0)
                    accel = (n1 - x1) / dt
                    n0 = x0 + 0.5 * (x1 + n1) * dt
                    flags |= LIMIT_POSITION
            elif n1 < 0.0:
                v_cap = _braking_velocity(-x0, -x1, -mc.pos_min, a_max, dt)
                if -n1 > v_cap:
                    n1 = -max(v_cap, -x1 - a_max * dt, 0.0)
                    accel = (n1 - x1) / dt
                    n0 = x0 + 0.5 * (x1 + n1) * dt
                    flags |= LIMIT_POSITION
        if n0 > mc.pos_max:
            n0 = mc.pos_max
            if n1 > 0.0:
                n1 = 0.0
            accel = 0.0
            flags |= LIMIT_POSITION
        elif n0 < mc.pos_min:
            n0 = mc.pos_min
            if n1 < 0.0:
                n1 = 0.0
            accel = 0.0
            flags |= LIMIT_POSITION
    if flags != 0:
        n2 = accel + mc.a_top * n1 - mc.b_top * u
        n3 = (mc.a_top * accel + mc.a_mid * n1 - mc.b_mid * u) if mc.third_order else 0.0
    return n0, n1, n2, n3, accel, flags


@njit(cache=True, error_model="numpy", inline="always")
def command_derivative_shift(x0: float, x1: float, x2: float, x3: float, ur: float, u: float,
                             mc: MotorCoefficients, p: np.ndarray
                             ) -> tuple[float, float, float, float, float, int]:
    """Eq. 3.11 read literally (``acceleration_limit_mode: command_derivative``).

    Eq. 3.11, theta''' = sat(d/dt theta'_des) + a0 theta'_des - a1 theta'' - a0 theta', saturates the
    derivative of the command in the numerator's s-term only. A zero-order-held command has an
    impulsive derivative, so sat() is read as: that term sees u_r, a copy of the command whose rate
    is limited to the acceleration limit, x1' = -a_top x1 + x2 + b_top u_r (u elsewhere). With
    x2~ = x2 + b_top (u_r - u) (the caller's coordinates within a cycle, u held) the motor is the
    unchanged linear model driven by u plus a constant input b_top rho on x2~' over a sub-step, rho
    = clip((u - u_r)/dt, +-a_max); its exact ZOH response Gamma e2 b_top rho equals Ad times the
    pre-step shift (Ad^-1 Gamma e2) b_top rho applied here, so ``motor_substep`` (velocity limit,
    endstops, anti-windup in these coordinates) then makes the exact step. Returns the shifted
    state, the new u_r and LIMIT_ACCELERATION while the rate limit acts.
    """
    dt = mc.dt
    a_max = p[P_ACC_MAX]
    du = u - ur
    flags = 0
    if abs(du) > a_max * dt:
        rho = a_max if du > 0.0 else -a_max
        flags = LIMIT_ACCELERATION
    else:
        rho = du / dt
    beta = mc.b_top * rho
    return (x0 + p[P_ACC_SHIFT] * beta, x1 + p[P_ACC_SHIFT + 1] * beta, x2 + p[P_ACC_SHIFT + 2] * beta,
            x3 + p[P_ACC_SHIFT + 3] * beta, ur + rho * dt, flags)
