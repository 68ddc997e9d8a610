"""The compiled plant kernel: one control cycle of the JLO, as a pure function.

``step_cycle(x, u, k, p, ad, bd, breaks, coefs, y)`` advances the plant state ``x`` from cycle k
(time k T) to cycle k+1 with the motor velocity command ``u`` held over the cycle (zero-order
hold: the EtherCAT drive sees one setpoint per cycle) in ``n = physics_rate / control_rate``
physics sub-steps, and writes the outputs at time (k+1) T into ``y``. The ROS plant node calls this
function and the offline closed loops its body ``step_cycle_with`` (the coefficient bundles built
once per run; inlined or called, see ``step_cycle_called``, which this function calls too), so in
lock-step they produce the same numbers bit for bit. It allocates nothing: all intermediate values
are scalar locals, and the parameters reach the hot-path helpers as value namedtuples
(``MotorCoefficients``, ``LoadCoefficients``): helpers that take arrays make numba emit atomic
reference counting in the sub-step loop, which cost more than the physics.

Motor (Chapter 3): ``motor.py``. Spring and load (Chapters 4, 5), motor torque (Eq. 2.4, B.3), current
(Eq. 2.7): ``spring_load.py``, evaluated from the motor position and the ankle angle at every
sub-step for the torque-limit flag and at the end of the cycle for the outputs. Vector layouts:
``layout.py``; noise: ``noise.py``. This module re-exports all of them (``kernel.P_DT``,
``kernel.motor_substep``, ``kernel.gaussian``, ...).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from jlo_model.gait import eval_profile_all, gait_phase, stride_index
from numba import njit

from .layout import *  # noqa: F403  (re-exported: kernel.P_*, X_*, Y_*, N_*, LIMIT_*)
from .layout import (
    LIMIT_TORQUE,
    P_ACC_MODE,
    P_CONTROL_PERIOD,
    P_CONTROL_PERIOD_NS,
    P_DT,
    P_ENC_ANKLE,
    P_ENC_MOTOR,
    P_KT,
    P_NOISE_OFFSET,
    P_NOISE_ON,
    P_NOISE_STD,
    P_PHASE_OFFSET,
    P_SEED,
    P_STRIDE,
    P_SUBSTEPS,
    P_TORQUE_MARGIN,
    P_VFILT_ANKLE,
    P_VFILT_MOTOR,
    P_W_ADVANCE,
    P_W_COUPLING,
    P_W_DELAY,
    P_W_KAPPA,
    P_W_NOISE,
    P_W_ON,
    P_W_RATIO,
    P_W_SEED,
    X_ENC_E,
    X_ENC_M,
    X_HEEL_STRIKE,
    X_OMEGA,
    X_PHASE,
    X_RATE,
    X_STRIDE,
    X_STRIDE_PERIOD,
    X_UR,
    X_VEL_E,
    X_VEL_M,
    Y_ACCEL,
    Y_CURRENT,
    Y_DDTHETA_E,
    Y_DTHETA_E,
    Y_DTHETA_M,
    Y_FLAGS,
    Y_FRICTION,
    Y_HEEL_STRIKE,
    Y_PHASE,
    Y_R,
    Y_STRIDE,
    Y_STRIDE_PERIOD,
    Y_TAU_M,
    Y_TAU_S,
    Y_TAU_S_TRUE,
    Y_TAU_SE,
    Y_TAU_SM,
    Y_THETA_E,
    Y_THETA_E_TRUE,
    Y_THETA_M,
    Y_THETA_M_TRUE,
    Y_U_APPLIED,
)
from .motor import (  # noqa: F401  (re-exported)
    MotorCoefficients,
    _braking_velocity,
    command_derivative_shift,
    motor_coefficients,
    motor_substep,
)
from .noise import _splitmix64, _uniform, gaussian  # noqa: F401  (re-exported)
from .spring_load import (  # noqa: F401  (re-exported)
    LoadCoefficients,
    _load_state,
    ankle_kinematics,
    load_coefficients,
    load_forces,
    motor_torque_nm,
    spring_forces,
    spring_torques_nm,
)
from .wearer import WearerCoefficients, oscillator_substep, phase_rate, stride_frequency_hz


@njit(cache=True, error_model="numpy", inline="always")
def wearer_coefficients(p: np.ndarray) -> WearerCoefficients:
    """Bundle the entraining wearer's parameters (``wearer.py``) from ``p``."""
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
    f_m, f_e, r, flags = load_forces(theta_m, th, lc)
    rate = phase_rate(phase, omega, r * (f_m - f_e), wc)
    return th, d1 * rate, d2 * rate * rate, f_m, f_e, r, flags, rate


@njit(cache=True, error_model="numpy")
def init_wearer(x: np.ndarray, p: np.ndarray) -> None:
    """The oscillator's state at t = 0: phase ``gait.phase_offset``, stride 0 with its
    seeded intrinsic frequency, a virtual heel strike at -offset T0, no torque yet."""
    wc = wearer_coefficients(p)
    x[X_PHASE] = p[P_PHASE_OFFSET]
    x[X_STRIDE] = 0.0
    x[X_OMEGA] = stride_frequency_hz(wc, gaussian(wc.seed, 0, 1)) if wc.on else 1.0 / p[P_STRIDE]
    x[X_HEEL_STRIKE] = -p[P_PHASE_OFFSET] * p[P_STRIDE]
    x[X_STRIDE_PERIOD] = p[P_STRIDE]
    x[X_RATE] = x[X_OMEGA]  # no torque before the first cycle's outputs (outputs() sets it)


@njit(cache=True, error_model="numpy", inline="always")
def _encoder(value: float, exact_velocity: float, counts: float, gain: float, period_s: float, x: np.ndarray,
             i_mem: int, i_vel: int, advance: bool, lagged: bool) -> tuple[float, float]:
    """An encoder of ``counts`` per revolution read once per control cycle: the position floored to
    a whole count, and the velocity reported from it, through a first-order low-pass (per-cycle
    gain ``gain`` = 1 - exp(-2 pi f_c T), 1 = unfiltered):

    * ``lagged`` (the ankle: the controller differentiates the angle): the filtered count
      difference per cycle, with the half-cycle delay of the difference and the filter's lag;
    * not ``lagged`` (the motor: the drive's own velocity estimate, whose dynamics are already in
      the velocity loop that Eq. 3.4 was identified from, command to *reported* velocity): the exact
      velocity plus the filtered rate of change of the quantization error, i.e. the count noise
      without a lag of its own.

    ``advance`` False (the reset): the filter starts at the exact velocity and the current count,
    as for a drive that was already running."""
    q = 2.0 * math.pi / counts
    pos = math.floor(value / q) * q
    mem = pos if lagged else pos - value  # the previous count, or the previous quantization error
    if advance:
        filtered = x[i_vel] + gain * ((mem - x[i_mem]) / period_s - x[i_vel])
    else:
        filtered = exact_velocity if lagged else 0.0
    x[i_mem] = mem
    x[i_vel] = filtered
    return pos, filtered if lagged else exact_velocity + filtered


@njit(cache=True, error_model="numpy", inline="always")
def _write_outputs(theta_m: float, vel: float, u: float, accel: float, t: float, cycle: int, flags: int,
                   lc: LoadCoefficients, p: np.ndarray, breaks: np.ndarray, coefs: np.ndarray,
                   y: np.ndarray, wc: WearerCoefficients, x: np.ndarray, advance: bool) -> None:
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
    vel_meas = vel
    dth_meas = dth
    tau_s_meas = tau_s
    if p[P_NOISE_ON] > 0.5:
        tau_s_meas = tau_s + p[P_NOISE_OFFSET] + p[P_NOISE_STD] * gaussian(p[P_SEED], cycle, 0)
        period_s = p[P_CONTROL_PERIOD]
        if p[P_ENC_MOTOR] > 0.5:
            theta_m_meas, vel_meas = _encoder(theta_m, vel, p[P_ENC_MOTOR], p[P_VFILT_MOTOR], period_s, x, X_ENC_M,
                                              X_VEL_M, advance, False)
        if p[P_ENC_ANKLE] > 0.5:
            theta_e_meas, dth_meas = _encoder(th, dth, p[P_ENC_ANKLE], p[P_VFILT_ANKLE], period_s, x, X_ENC_E,
                                              X_VEL_E, advance, True)
    y[Y_THETA_M] = theta_m_meas
    y[Y_THETA_E] = theta_e_meas
    y[Y_DTHETA_M] = vel_meas
    y[Y_DTHETA_E] = dth_meas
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
    encoder's count); with a quantised encoder its velocity is what the drive (motor) or the
    controller (ankle) estimates from the counts (:func:`_encoder`), which this call (the
    reset's) starts at the exact velocity.
    ``step_cycle`` writes its outputs through the same code, advancing that filter.
    """
    _write_outputs(x[0], x[1], u, accel, t, cycle, flags, load_coefficients(p), p, breaks, coefs, y,
                   wearer_coefficients(p), x, False)


KernelCoefficients = namedtuple("KernelCoefficients", ("mc", "lc", "wc"))
KernelCoefficients.__doc__ = "The coefficient bundles of one plant (``kernel_coefficients``), built once per run."


@njit(cache=True, error_model="numpy", inline="always")
def kernel_coefficients(p: np.ndarray, ad: np.ndarray, bd: np.ndarray) -> KernelCoefficients:
    """The motor, load and wearer bundles of ``p``, ``ad``, ``bd`` (what ``step_cycle`` builds every
    call; a closed loop builds them once before its cycles and calls :func:`step_cycle_with`)."""
    return KernelCoefficients(motor_coefficients(p, ad, bd), load_coefficients(p), wearer_coefficients(p))


@njit(cache=True, error_model="numpy")
def step_cycle(x: np.ndarray, u: float, k: int, p: np.ndarray, ad: np.ndarray, bd: np.ndarray,
               breaks: np.ndarray, coefs: np.ndarray, y: np.ndarray) -> None:
    """Advance from cycle k to k+1 with command u held (ZOH); outputs at (k+1) T into y.

    x: state (``X_*``, length ``N_STATE``: [theta_m, x1, x2, x3] and the wearer's oscillator) (in
    place); p: flat parameters (``P_*``, built by
    ``plant.kernel_data``); ad, bd: ZOH sub-step matrices; breaks, coefs: the gait profile;
    y: output vector (``Y_*``, length ``N_OUT``), overwritten.

    The kernel itself is :func:`step_cycle_called` (compiled once and shared with the offline
    loops that record every cycle), called here with the bundles built: a fresh cache compiles
    it once, not once here and once for those loops.
    """
    step_cycle_called(x, u, k, p, kernel_coefficients(p, ad, bd), breaks, coefs, y)


@njit(cache=True, error_model="numpy", inline="always")
def step_cycle_with(x: np.ndarray, u: float, k: int, p: np.ndarray, kc: KernelCoefficients, breaks: np.ndarray,
                    coefs: np.ndarray, y: np.ndarray) -> None:
    """:func:`step_cycle` with the coefficient bundles of ``kernel_coefficients(p, ad, bd)`` given:
    the same function (``step_cycle`` is this with the bundles built in the call), inlined into the
    compiled closed loops, which build the bundles once per run instead of once per cycle."""
    mc = kc.mc
    lc = kc.lc
    wc = kc.wc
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
        x2 += mc.b_top * (ur - u)  # to the coordinates of command_derivative_shift
    # The entraining wearer's oscillator, stepped with the delivered torque (wearer.py)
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
    _write_outputs(x0, x1, u, accel, t_end, k + 1, flags, lc, p, breaks, coefs, y, wc, x, True)


@njit(cache=True, error_model="numpy")
def step_cycle_called(x: np.ndarray, u: float, k: int, p: np.ndarray, kc: KernelCoefficients, breaks: np.ndarray,
                      coefs: np.ndarray, y: np.ndarray) -> None:
    """:func:`step_cycle_with` as a called function, compiled (and cached) once. :func:`step_cycle`
    (the plant's step) and the loops that record every cycle call it, so each of them compiles in a
    few seconds instead of ~20 s with the kernel inlined (the 8 per-law loops of a fresh clone:
    156 s). A call costs 15-30 % of a cycle (the bundles go by value), which only the population
    would feel: its heel-strike loops inline :func:`step_cycle_with`. The same operations either
    way, so the same numbers."""
    step_cycle_with(x, u, k, p, kc, breaks, coefs, y)
