"""The compiled plant kernel: one control cycle of the JLO, as a pure function.

``step_cycle(x, u, k, p, ad, bd, breaks, coefs, y)`` advances the plant state ``x`` from cycle k
(time k T) to cycle k+1 with the motor velocity command ``u`` held over the cycle (zero-order
hold: the EtherCAT drive sees one setpoint per cycle) in ``n = physics_rate / control_rate``
physics sub-steps, and writes the outputs at time (k+1) T into ``y``. Both the offline closed
loop and the ROS plant node call exactly this function, so in lock-step they produce the same
numbers bit for bit. It allocates nothing: all intermediate values are scalar locals, and the
parameters reach the hot-path helpers as value namedtuples (``MotorCoefficients``,
``LoadCoefficients``): helpers that take arrays make numba emit atomic reference counting in
the sub-step loop, which cost more than the physics.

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

Spring and load (Chapters 4, 5), motor torque (Eq. 2.4, B.3), current (Eq. 2.7): evaluated
from the motor position and the played-back ankle angle at every sub-step for the torque-limit
flag and at the end of the cycle for the outputs.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from jlo_msgs_py import topics as _topics

from .gait import eval_profile_all, gait_phase, stride_index
from .models import (
    friction_force_n,
    load_deflection_m,
    moment_arm_m,
    polynomial_force_n,
    power_law_force_n,
)
from .wearer import WearerCoefficients, oscillator_substep, phase_rate, stride_frequency_hz

# ---- flat parameter vector layout --------------------------------------------------------
P_DT = 0  # physics sub-step [s]
P_SUBSTEPS = 1
P_CONTROL_PERIOD = 2  # [s]
P_CONNECTED = 3  # 1 connected, 0 disconnected (Ch. 3)
P_ACC_MAX = 4
P_VEL_MAX = 5
P_POS_MIN = 6
P_POS_MAX = 7
P_TF_ORDER = 8  # 2 or 3
P_TF_A_TOP = 9  # coefficient of x1 in x1' (a1 for Eq. 3.4, a2 for Eq. 3.5)
P_TF_B_TOP = 10  # coefficient of u in x1'
P_INERTIA = 11
P_DAMPING = 12
P_LAMBDA = 13
P_CABLE_MASS = 14
P_GRAVITY = 15
P_KT = 16
P_TAU_MAX = 17
P_SPRING_MODEL = 18  # 0 power law (Eq. 4.3), 1 polynomial (Eq. 4.1)
P_SPRING_K = 19
P_SPRING_P = 20
P_SPRING_POLY = 21  # 5 entries
P_LOAD_MODEL = 26  # 0 polynomial (Eq. 4.2), 1 power law (Eq. 4.4), 2 none
P_LOAD_POLY = 27  # 5 entries
P_LOAD_K = 32
P_LOAD_P = 33
P_LOAD_XMAX = 34
P_GEO_A = 35
P_GEO_B = 36
P_GEO_ALPHA = 37
P_GEO_BETA = 38
P_FR_A0 = 39
P_FR_A1 = 40
P_FR_A2 = 41
P_FR_V0 = 42
P_STRIDE = 43
P_PHASE_OFFSET = 44
P_GAIT_LOCKED = 45
P_NOISE_ON = 46
P_NOISE_STD = 47
P_NOISE_OFFSET = 48
P_ENC_MOTOR = 49
P_ENC_ANKLE = 50
P_SEED = 51  # seed as float (< 2^53, exactly representable); see noise below
P_TF_A_MID = 52  # coefficient of x1 in x2' (a1 of the expanded Eq. 3.5 denominator; 0 for Eq. 3.4)
P_TF_B_MID = 53  # coefficient of u in x2' (b1 of the Eq. 3.5 numerator; 0 for Eq. 3.4)
P_TORQUE_MARGIN = 54  # bound of |tau_m - I_c theta_m''| over all reachable states [Nm] (plant.py)
P_CONTROL_PERIOD_NS = 55  # control period [ns] (an integer, exact as a float)
P_LOAD_RATIO = 56  # load.transmission_ratio: share of r*theta_e that deflects the spring
# issue 12: the entraining wearer (wearer.py; the preferred stride period is P_STRIDE)
P_W_ON = 57  # 1 gait.mode entraining, else 0
P_W_COUPLING = 58  # wearer.coupling_per_nm_s [cycles / (N m s)]
P_W_ADVANCE = 59  # wearer.prc_advance_phase
P_W_DELAY = 60  # wearer.prc_delay_phase
P_W_RATIO = 61  # wearer.prc_delay_ratio
P_W_KAPPA = 62  # wearer.prc_concentration
P_W_NOISE = 63  # wearer.stride_noise_cv
P_W_SEED = 64  # wearer.seed as float (< 2^53)
# Issue 9: software endstops brake at the acceleration limit (1) or clamp in one sub-step (0, thesis).
P_POS_LIMIT_DECEL = 65
# issue 11: motor.acceleration_limit_mode (0 motion, 1 command_derivative) and, for the latter, the
# state shift Ad^-1 Gamma e2 of a unit constant input on x2' (4 entries; see step_cycle).
P_ACC_MODE = 66
P_ACC_SHIFT = 67
N_PARAMS = 71

# ---- state vector layout ----------------------------------------------------------------------
X_THETA_M = 0  # motor position [rad]; x[1..3]: the drive's states (x1 = motor velocity)
# issue 12: the entraining wearer's oscillator (unused, 0, in the other gait modes)
X_PHASE = 4  # gait phase [0, 1)
X_STRIDE = 5  # stride index (heel strikes since t = 0)
X_OMEGA = 6  # intrinsic stride frequency of the current stride [1/s]
X_HEEL_STRIKE = 7  # time of the latest heel strike [s] (virtual, <= 0, before the first)
X_STRIDE_PERIOD = 8  # duration of the latest completed stride [s] (T0 before the first)
X_RATE = 9  # phase rate at the end of the previous cycle [1/s] (with the torque delivered then)
# issue 11: the rate-limited copy of the command that the numerator's derivative path sees in
# acceleration_limit_mode 'command_derivative' (0 otherwise)
X_UR = 10
N_STATE = 11

# ---- output vector layout (end of a cycle) ----------------------------------------------------
# The first six entries are what the controller sees on /jlo/state, in that order.
Y_THETA_M = 0  # measured motor position [rad]
Y_THETA_E = 1  # measured ankle angle [rad]
Y_DTHETA_M = 2  # motor velocity [rad/s]
Y_DTHETA_E = 3  # ankle velocity [rad/s]
Y_TAU_M = 4  # motor torque, Eq. 2.4 [Nm]
Y_TAU_S = 5  # loadcell spring torque, Eq. 4.6 (+ sensor model) [Nm]
Y_U_APPLIED = 6  # velocity setpoint the drive applied over the cycle [rad/s]
Y_ACCEL = 7  # motor acceleration [rad/s^2]
Y_CURRENT = 8  # motor current, Eq. 2.7 [A]
Y_TAU_SM = 9  # motor-side spring torque r F_s,m [Nm]
Y_TAU_SE = 10  # load-side (wearer) torque r F_s,e [Nm]
Y_R = 11  # moment arm, Eq. 5.5 [m]
Y_FRICTION = 12  # Bowden cable friction, Eq. B.3 [N]
Y_PHASE = 13  # gait phase [0, 1)
Y_FLAGS = 14  # limit bits active during the cycle (jlo_msgs_py.topics.LIMIT_*)
Y_STRIDE = 15  # stride index
Y_TAU_S_TRUE = 16  # spring torque without sensor model [Nm]
Y_THETA_M_TRUE = 17
Y_THETA_E_TRUE = 18
Y_DDTHETA_E = 19  # ankle acceleration [rad/s^2]
Y_STRIDE_PERIOD = 20  # issue 12: duration of the latest completed stride [s] (nan: ankle locked)
Y_HEEL_STRIKE = 21  # issue 12: time of the latest heel strike [s]
N_OUT = 22
N_MEAS = 6

# Limit bits of Y_FLAGS: the topic contract's values (one source of truth).
LIMIT_ACCELERATION = _topics.LIMIT_ACCELERATION
LIMIT_VELOCITY = _topics.LIMIT_VELOCITY
LIMIT_POSITION = _topics.LIMIT_POSITION
LIMIT_TORQUE = _topics.LIMIT_TORQUE
LIMIT_LOAD_MODEL_RANGE = _topics.LIMIT_LOAD_MODEL_RANGE



# ---- counter-based noise: the same (seed, cycle, stream) always gives the same sample -------
# A counter-based generator (no hidden state): the sample of cycle k depends on (seed, k) only,
# so a run restarted at any cycle, or stepped from ROS or offline, sees the same noise.
@njit(cache=True, error_model="numpy")
def _splitmix64(z: np.uint64) -> np.uint64:
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, error_model="numpy")
def _uniform(seed: float, cycle: int, stream: int) -> float:
    """Uniform sample in (0, 1) for (seed, cycle, stream), stream in 0..7."""
    key = _splitmix64(np.uint64(seed))
    z = _splitmix64(key + np.uint64(cycle) * np.uint64(8) + np.uint64(stream))
    return (float(z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True, error_model="numpy")
def gaussian(seed: float, cycle: int, stream: int) -> float:
    """Standard normal sample, Box-Muller on two counter-based uniforms (stream in 0..3)."""
    u1 = _uniform(seed, cycle, 2 * stream)
    u2 = _uniform(seed, cycle, 2 * stream + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


# ---- coefficient bundles (value types: no reference counting in the hot path) ---------------
MotorCoefficients = namedtuple("MotorCoefficients", (
    "ad00", "ad01", "ad02", "ad03", "ad10", "ad11", "ad12", "ad13",
    "ad20", "ad21", "ad22", "ad23", "ad30", "ad31", "ad32", "ad33",
    "bd0", "bd1", "bd2", "bd3",
    "dt", "a_max", "v_max", "connected", "pos_min", "pos_max",
    "a_top", "b_top", "a_mid", "b_mid", "third_order",
    "pos_decel",  # issue 9: braking envelope before the software endstops
))
MotorCoefficients.__doc__ = "ZOH sub-step matrices and limits of the motor (see ``motor_substep``)."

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
def motor_coefficients(p: np.ndarray, ad: np.ndarray, bd: np.ndarray) -> MotorCoefficients:
    """Bundle the motor's ZOH matrices (``plant.discretize``) and limits from ``p``."""
    # issue 11: in 'command_derivative' mode the motion itself is not acceleration-limited.
    a_max = p[P_ACC_MAX] if p[P_ACC_MODE] < 0.5 else math.inf
    # issue 11: without an acceleration limit on the motion there is no braking envelope (clamp)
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


# ---- pieces ---------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", inline="always")
def _braking_velocity(x: float, v: float, stop: float, a_max: float, dt: float) -> float:
    """Largest velocity w at the end of a sub-step of constant acceleration from (x, v) such that
    the position then, x + (v + w) dt / 2, plus the braking distance w^2 / (2 a_max) is at most
    ``stop`` (issue 9's braking envelope; moving towards +, mirror the arguments for -). Braking at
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
       (a hard stop within one sub-step), acceleration 0. ``decelerate`` (default; issue 9, an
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
    """Eq. 3.11 read literally (``acceleration_limit_mode: command_derivative``, issue 11).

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
    if lc.connected:
        f_m, f_e, r, flags = spring_forces(theta_m, th, lc)
    else:
        # Disconnected (Ch. 3): no cable, no spring; r is still reported for the record.
        f_m = 0.0
        f_e = 0.0
        r = moment_arm_m(th, lc.geo_a, lc.geo_b, lc.geo_alpha, lc.geo_beta)
        flags = 0
    return th, dth, ddth, f_m, f_e, r, flags


@njit(cache=True, error_model="numpy", inline="always")
def wearer_coefficients(p: np.ndarray) -> WearerCoefficients:
    """Bundle the entraining wearer's parameters (issue 12, ``wearer.py``) from ``p``."""
    return WearerCoefficients(p[P_W_ON] > 0.5, p[P_STRIDE], p[P_W_COUPLING], p[P_W_ADVANCE], p[P_W_DELAY],
                              p[P_W_RATIO], p[P_W_KAPPA], p[P_W_NOISE], p[P_W_SEED])


@njit(cache=True, error_model="numpy", inline="always")
def _load_state_wearer(phase: float, omega: float, theta_m: float, lc: LoadCoefficients, wc: WearerCoefficients,
                       breaks: np.ndarray, coefs: np.ndarray
                       ) -> tuple[float, float, float, float, float, float, int, float]:
    """``_load_state`` of the entraining wearer, and the phase rate: the profile at the oscillator's
    phase; the ankle velocity and acceleration from the phase rate with the torque delivered at
    this instant (d2theta/dt2 = theta'' rate^2; the rate's own change is neglected, an assumption)."""
    th, d1, d2 = eval_profile_all(breaks, coefs, phase)
    if lc.connected:
        f_m, f_e, r, flags = spring_forces(theta_m, th, lc)
    else:
        f_m = 0.0
        f_e = 0.0
        r = moment_arm_m(th, lc.geo_a, lc.geo_b, lc.geo_alpha, lc.geo_beta)
        flags = 0
    rate = phase_rate(phase, omega, r * (f_m - f_e), wc)
    return th, d1 * rate, d2 * rate * rate, f_m, f_e, r, flags, rate


@njit(cache=True, error_model="numpy")
def init_wearer(x: np.ndarray, p: np.ndarray) -> None:
    """The oscillator's state at t = 0 (issue 12): phase ``gait.phase_offset``, stride 0 with its
    seeded intrinsic frequency, a virtual heel strike at -offset T0, no torque yet."""
    wc = wearer_coefficients(p)
    x[X_PHASE] = p[P_PHASE_OFFSET]
    x[X_STRIDE] = 0.0
    x[X_OMEGA] = stride_frequency_hz(wc, gaussian(wc.seed, 0, 1)) if wc.on else 1.0 / p[P_STRIDE]
    x[X_HEEL_STRIKE] = -p[P_PHASE_OFFSET] * p[P_STRIDE]
    x[X_STRIDE_PERIOD] = p[P_STRIDE]
    x[X_RATE] = x[X_OMEGA]  # no torque before the first cycle's outputs (outputs() sets it)


@njit(cache=True, error_model="numpy", inline="always")
def _write_outputs(theta_m: float, vel: float, u: float, accel: float, t: float, cycle: int, flags: int,
                   lc: LoadCoefficients, p: np.ndarray, breaks: np.ndarray, coefs: np.ndarray,
                   y: np.ndarray, wc: WearerCoefficients, x: np.ndarray) -> None:
    if wc.on:
        th, dth, ddth, f_m, f_e, r, f, rate = _load_state_wearer(x[X_PHASE], x[X_OMEGA], theta_m, lc, wc, breaks,
                                                                coefs)
        x[X_RATE] = rate  # the next cycle's first Euler step
    else:
        th, dth, ddth, f_m, f_e, r, f = _load_state(t, theta_m, lc, breaks, coefs)
    flags |= f
    tau_m, f_f = motor_torque_nm(accel, vel, f_m - f_e, r, ddth, lc)
    if abs(tau_m) > lc.tau_max:
        flags |= LIMIT_TORQUE
    tau_s = r * (f_m - f_e)  # Eq. 4.6 / 5.2
    theta_m_meas = theta_m
    theta_e_meas = th
    tau_s_meas = tau_s
    if p[P_NOISE_ON] > 0.5:
        tau_s_meas = tau_s + p[P_NOISE_OFFSET] + p[P_NOISE_STD] * gaussian(p[P_SEED], cycle, 0)
        if p[P_ENC_MOTOR] > 0.5:
            q = 2.0 * math.pi / p[P_ENC_MOTOR]
            theta_m_meas = math.floor(theta_m / q) * q
        if p[P_ENC_ANKLE] > 0.5:
            q = 2.0 * math.pi / p[P_ENC_ANKLE]
            theta_e_meas = math.floor(th / q) * q
    y[Y_THETA_M] = theta_m_meas
    y[Y_THETA_E] = theta_e_meas
    y[Y_DTHETA_M] = vel
    y[Y_DTHETA_E] = dth
    y[Y_TAU_M] = tau_m
    y[Y_TAU_S] = tau_s_meas
    y[Y_U_APPLIED] = u
    y[Y_ACCEL] = accel
    y[Y_CURRENT] = tau_m / p[P_KT]  # Eq. 2.7
    y[Y_TAU_SM] = r * f_m
    y[Y_TAU_SE] = r * f_e
    y[Y_R] = r
    y[Y_FRICTION] = f_f
    y[Y_FLAGS] = flags
    y[Y_TAU_S_TRUE] = tau_s
    y[Y_THETA_M_TRUE] = theta_m
    y[Y_THETA_E_TRUE] = th
    y[Y_DDTHETA_E] = ddth
    if wc.on:
        y[Y_PHASE] = x[X_PHASE]
        y[Y_STRIDE] = x[X_STRIDE]
        y[Y_STRIDE_PERIOD] = x[X_STRIDE_PERIOD]
        y[Y_HEEL_STRIKE] = x[X_HEEL_STRIKE]
    else:
        y[Y_PHASE] = gait_phase(t, lc.stride, lc.phase_offset)
        n_stride = stride_index(t, lc.stride, lc.phase_offset)
        y[Y_STRIDE] = n_stride
        y[Y_STRIDE_PERIOD] = math.nan if lc.locked else lc.stride
        y[Y_HEEL_STRIKE] = (n_stride - lc.phase_offset) * lc.stride


@njit(cache=True, error_model="numpy")
def outputs(x: np.ndarray, u: float, accel: float, t: float, cycle: int, flags: int, p: np.ndarray,
            breaks: np.ndarray, coefs: np.ndarray, y: np.ndarray) -> None:
    """Fill ``y`` (layout ``Y_*``) with the plant outputs at time t for state x.

    ``flags`` are the limit bits collected over the cycle's sub-steps; the torque-limit and
    load-model bits of this instant are added. With ``sensors.enabled`` the measured loadcell
    torque gets the offset and seeded white noise (the sample of (seed, cycle)), and the
    measured positions are quantised to the encoder resolutions (floor to a whole count, as an
    encoder's count); velocities are the drive's and the playback's exact values.
    ``step_cycle`` writes its outputs through the same code.
    """
    _write_outputs(x[0], x[1], u, accel, t, cycle, flags, load_coefficients(p), p, breaks, coefs, y,
                   wearer_coefficients(p), x)


@njit(cache=True, error_model="numpy")
def step_cycle(x: np.ndarray, u: float, k: int, p: np.ndarray, ad: np.ndarray, bd: np.ndarray,
               breaks: np.ndarray, coefs: np.ndarray, y: np.ndarray) -> None:
    """Advance from cycle k to k+1 with command u held (ZOH); outputs at (k+1) T into y.

    x: state (``X_*``, length ``N_STATE``: [theta_m, x1, x2, x3] and the wearer's oscillator) (in
    place); p: flat parameters (``P_*``, built by
    ``plant.kernel_data``); ad, bd: ZOH sub-step matrices; breaks, coefs: the gait profile;
    y: output vector (``Y_*``, length ``N_OUT``), overwritten.
    """
    mc = motor_coefficients(p, ad, bd)
    lc = load_coefficients(p)
    n_sub = int(p[P_SUBSTEPS])
    # Times from integer nanoseconds (stamp = k * period_ns, as on the topics), correctly rounded
    # to seconds, so heel strikes fall exactly on the cycles whose stamp is a stride multiple.
    period_ns = p[P_CONTROL_PERIOD_NS]
    t0_ns = float(k * int(period_ns))
    sub_ns = period_ns / n_sub
    margin = p[P_TORQUE_MARGIN]
    x0 = x[0]
    x1 = x[1]
    x2 = x[2]
    x3 = x[3]
    flags = 0
    accel = 0.0
    literal = p[P_ACC_MODE] > 0.5
    ur = x[X_UR]
    if literal:
        x2 += mc.b_top * (ur - u)  # issue 11: to the coordinates of command_derivative_shift
    # issue 12: the entraining wearer's oscillator, stepped with the delivered torque (wearer.py)
    wc = wearer_coefficients(p)
    phase = x[X_PHASE]
    omega = x[X_OMEGA]
    rate = x[X_RATE]
    dt_sub = p[P_DT]
    for j in range(n_sub):
        if literal:
            x0, x1, x2, x3, ur, f = command_derivative_shift(x0, x1, x2, x3, ur, u, mc, p)
            flags |= f
        x0, x1, x2, x3, accel, f = motor_substep(x0, x1, x2, x3, u, mc)
        flags |= f
        if wc.on:
            # Euler step over the sub-step with the phase rate of the torque delivered at its
            # start, then the torque and rate at its end (the next sub-step's; the last sub-step's
            # come with the cycle's outputs).
            phase, hs, t_hs = oscillator_substep(phase, rate, (t0_ns + j * sub_ns) / 1e9, dt_sub)
            if hs:
                stride = x[X_STRIDE] + 1.0
                x[X_STRIDE] = stride
                x[X_STRIDE_PERIOD] = t_hs - x[X_HEEL_STRIKE]
                x[X_HEEL_STRIKE] = t_hs
                # The new stride's intrinsic frequency, and the part of the sub-step after the
                # heel strike re-run at it (exact without input).
                omega_new = stride_frequency_hz(wc, gaussian(wc.seed, int(stride), 1))
                phase *= omega_new / omega
                omega = omega_new
            if j < n_sub - 1:
                th, dth, ddth, f_m, f_e, r, f, rate = _load_state_wearer(phase, omega, x0, lc, wc, breaks, coefs)
                if lc.inertia * abs(accel) + margin > lc.tau_max:
                    tau_m, f_f = motor_torque_nm(accel, x1, f_m - f_e, r, ddth, lc)
                    if abs(tau_m) > lc.tau_max:
                        flags |= LIMIT_TORQUE
            continue
        if j < n_sub - 1 and lc.inertia * abs(accel) + margin > lc.tau_max:
            # The torque limit (Ch. 7) is checked at every sub-step, not only at the cycle's end
            # (the last sub-step's check is part of the outputs). Eq. 2.4 is evaluated only when
            # it can exceed the limit: P_TORQUE_MARGIN bounds every term but I_c theta_m'' over
            # all reachable states, so skipping it never loses a flag. (The load-model bit is
            # an end-of-cycle one.)
            t_sub = (t0_ns + (j + 1) * sub_ns) / 1e9
            th, dth, ddth, f_m, f_e, r, f = _load_state(t_sub, x0, lc, breaks, coefs)
            tau_m, f_f = motor_torque_nm(accel, x1, f_m - f_e, r, ddth, lc)
            if abs(tau_m) > lc.tau_max:
                flags |= LIMIT_TORQUE
    if literal:
        x2 -= mc.b_top * (ur - u)
    x[0] = x0
    x[1] = x1
    x[2] = x2
    x[3] = x3
    x[X_UR] = ur
    x[X_PHASE] = phase
    x[X_OMEGA] = omega
    t_end = float((k + 1) * int(period_ns)) / 1e9
    _write_outputs(x0, x1, u, accel, t_end, k + 1, flags, lc, p, breaks, coefs, y, wc, x)
