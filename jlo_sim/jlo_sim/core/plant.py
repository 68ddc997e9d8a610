"""The plant as an object: parameters in, one control cycle per ``step``.

``Plant`` wraps the compiled kernel (``kernel.step_cycle``) with typed parameters. The ROS node
and the offline runners both hold a ``Plant`` and call ``step``; nothing else advances physics.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from jlo_model.gait import GaitProfile, profile_for
from jlo_model.params import PlantParams

from . import kernel as K
from .errors import CommandError

CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"
DEFAULT_PARAMS_FILE = CONFIG_DIR / "plant.yaml"  # the plant node's checked-in defaults (= PlantParams())


def transfer_function(params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of the drive's closed-loop velocity TF, highest power first.

    Eq. 3.4: (s + omega_n^2) / (s^2 + 2 zeta omega_n s + omega_n^2), with the identified
    a1 = 666.9 1/s and a0 = 3.993e5 1/s^2 (Sec. 3.2).
    Eq. 3.5 as printed has DC gain 1/p; we implement its unit-DC-gain reading
    (s^2 + p s + p omega_n^2) / ((s + p)(s^2 + 2 zeta omega_n s + omega_n^2)), which keeps relative
    degree 1 (Sec. 3.3) and tends to Eq. 3.4 as p -> inf.
    """
    m = params.motor
    a1, a0 = m.tf_a1_per_s, m.tf_a0_per_s2
    if m.model == "second_order":
        return np.array([1.0, a0]), np.array([1.0, a1, a0])
    pole = m.third_order_pole_rad_s
    num = np.array([1.0, pole, pole * a0])
    den = np.polymul([1.0, pole], [1.0, a1, a0])
    return num, den


def state_space(params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) over x = [theta_m, x1, x2, x3] (observer canonical form of the TF)."""
    num, den = transfer_function(params)
    n = len(den) - 1  # 2 or 3
    den = den / den[0]
    b = np.zeros(n)
    b[n - len(num):] = num
    a = np.zeros((4, 4))
    bvec = np.zeros(4)
    a[0, 1] = 1.0  # theta_m' = x1
    for i in range(n):
        a[1 + i, 1] = -den[1 + i]
        if i + 1 < n:
            a[1 + i, 2 + i] = 1.0
        bvec[1 + i] = b[i]
    return a, bvec


def discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: the matrix exponential of [[A, B], [0, 0]] dt, what
    scipy.signal.cont2discrete's ``zoh`` computes, bit for bit (tests/test_scipy_equivalence.py).
    scipy.linalg's ``expm`` is imported on the first call: importing scipy.signal cost every
    process that imports the plant (every controller too) about a second of CPU.

    Memoised on the exact bytes of (A, B, dt) (a population builds thousands of plants
    with the same motor; the matrix exponential was ~30 % of a plant's construction). Returns
    fresh copies, so callers may keep or modify them."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    ad, bd = _discretize_cached(a.tobytes(), a.shape, b.tobytes(), float(dt))
    return ad.copy(), bd.copy()


@functools.lru_cache(maxsize=64)
def _discretize_cached(a_bytes: bytes, a_shape: tuple[int, ...], b_bytes: bytes, dt: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    from scipy.linalg import expm

    a = np.frombuffer(a_bytes, dtype=np.float64).reshape(a_shape)
    b = np.frombuffer(b_bytes, dtype=np.float64)
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a
    m[:n, n] = b
    e = expm(dt * m)
    return np.ascontiguousarray(e[:n, :n]), np.ascontiguousarray(e[:n, n])


@dataclass(frozen=True)
class KernelData:
    """Everything ``kernel.step_cycle`` needs besides the state: built once from parameters."""

    p: np.ndarray
    ad: np.ndarray
    bd: np.ndarray
    breaks: np.ndarray
    coefs: np.ndarray


def _max_abs_force_n(coefficients: tuple[float, ...] | None, k: float, p: float, x_max: float) -> float:
    """max |F(x)| over 0 <= x <= x_max for a power law (coefficients None) or an Eq. 4.1 polynomial."""
    if x_max <= 0.0:
        return 0.0
    if coefficients is None:
        return abs(k) * x_max**p
    poly = np.polynomial.Polynomial((0.0, *coefficients))
    # Extrema lie at the ends or at real roots of the derivative; a dense grid guards against
    # roots that rounding made slightly complex.
    candidates = list(np.linspace(0.0, x_max, 1001))
    for root in map(complex, poly.deriv().roots()):
        if abs(root.imag) <= 1e-6 * max(1.0, abs(root)) and 0.0 < root.real < x_max:
            candidates.append(float(root.real))
    return float(np.max(np.abs(poly(np.array(candidates)))))


def torque_margin_nm(params: PlantParams, profile: GaitProfile) -> float:
    """Upper bound of |tau_m - I_c theta_m''| (Eq. 2.4) over every state the plant can reach.

    The kernel evaluates Eq. 2.4 at the intermediate sub-steps only when
    ``I_c |theta_m''| + margin`` exceeds the torque limit, so the bound must hold everywhere:
    theta_m in the endstops, |theta_m'| <= velocity limit, |theta_m''| <= acceleration limit,
    r <= min(a, b) (distance of the axis from a line through points at distances a and b),
    |F_s| <= max|F_s,m| + max|F_s,e| on their ranges (exact: polynomial maxima via the roots of
    the derivative), |F_f| <= alpha0 + alpha1 + alpha2 lambda v_max (Eq. B.3).
    """
    m, s, ld, g, fr = params.motor, params.spring, params.load, params.geometry, params.friction
    v_max, a_max = m.velocity_limit_rad_s, m.acceleration_limit_rad_s2
    if m.acceleration_limit_mode != "motion" and m.cable_mass_kg > 0.0:
        return math.inf  # the motion's acceleration is not bounded; evaluate Eq. 2.4 always
    margin = m.damping_nm_s_rad * v_max
    if params.configuration == "connected":
        lam = m.screw_ratio_m_rad
        x_motor = lam * max(m.position_max_rad, 0.0)
        f_motor = _max_abs_force_n(None if s.motor_side_model == "power_law" else s.polynomial_k,
                                   s.power_law_k, s.power_law_p, x_motor)
        f_load = 0.0
        if ld.model != "none":
            f_load = _max_abs_force_n(None if ld.model == "power_law" else ld.polynomial_k,
                                      ld.power_law_k, ld.power_law_p, ld.deflection_limit_m)
        f_friction = fr.alpha0_n + fr.alpha1_n + fr.alpha2_n_s_m * lam * v_max
        c = profile.coefficients
        period = params.gait.stride_period_s
        if params.gait.mode == "entraining":
            # The oscillator's phase rate is bounded by the fastest stride the noise can
            # draw (|g| <= 8.7 for the counter-based Box-Muller) plus the coupling's share at the
            # largest spring torque; the profile's acceleration scales with the rate squared.
            w = params.wearer
            rate_max = (math.exp(8.7 * w.stride_noise_cv) / period
                        + w.coupling_per_nm_s * (1.0 + w.prc_delay_ratio) * min(g.a_m, g.b_m) * (f_motor + f_load))
            period = 1.0 / rate_max
        h = np.diff(profile.breaks)
        ddtheta_max = float(np.max(np.abs(np.r_[2.0 * c[:, 1], 6.0 * c[:, 0] * h + 2.0 * c[:, 1]]))) / period**2
        r_max = min(g.a_m, g.b_m)
        f_mass = m.cable_mass_kg * (lam * a_max + r_max * ddtheta_max + m.gravity_m_s2)
        margin += lam * (f_motor + f_load + f_friction + f_mass)
    # Safety for rounding in the kernel's evaluation of the same terms.
    return margin * (1.0 + 1e-9) + 1e-12


def kernel_data(params: PlantParams, profile: GaitProfile | None = None) -> KernelData:
    m, s, ld, g, fr, gt, se = (params.motor, params.spring, params.load, params.geometry,
                                params.friction, params.gait, params.sensors)
    if profile is None:
        profile = profile_for(gt.mode, gt.csv_path)
    dt = 1.0 / params.physics_rate_hz
    p = np.zeros(K.N_PARAMS)
    p[K.P_DT] = dt
    p[K.P_SUBSTEPS] = params.substeps
    p[K.P_CONTROL_PERIOD] = 1.0 / params.control_rate_hz
    p[K.P_CONTROL_PERIOD_NS] = float(params.control_period_ns)
    p[K.P_CONNECTED] = 1.0 if params.configuration == "connected" else 0.0
    p[K.P_ACC_MAX] = m.acceleration_limit_rad_s2
    p[K.P_VEL_MAX] = m.velocity_limit_rad_s
    p[K.P_POS_MIN] = m.position_min_rad
    p[K.P_POS_MAX] = m.position_max_rad
    num, den = transfer_function(params)
    p[K.P_TF_ORDER] = len(den) - 1
    # Observer-canonical coefficients (see state_space): x1' = -a_top x1 + x2 + b_top u and, for
    # Eq. 3.5, x2' = -a_mid x1 + x3 + b_mid u; used by the kernel's tracking anti-windup.
    order = len(den) - 1
    num_padded = np.zeros(order)
    num_padded[order - len(num):] = num / den[0]
    den = den / den[0]
    p[K.P_TF_A_TOP] = den[1]
    p[K.P_TF_B_TOP] = num_padded[0]
    p[K.P_TF_A_MID] = den[2] if order == 3 else 0.0
    p[K.P_TF_B_MID] = num_padded[1] if order == 3 else 0.0
    p[K.P_INERTIA] = m.rotor_inertia_kg_m2
    p[K.P_DAMPING] = m.damping_nm_s_rad
    p[K.P_LAMBDA] = m.screw_ratio_m_rad
    p[K.P_CABLE_MASS] = m.cable_mass_kg
    p[K.P_GRAVITY] = m.gravity_m_s2
    p[K.P_KT] = m.torque_constant_nm_a
    p[K.P_TAU_MAX] = m.torque_limit_nm
    p[K.P_SPRING_MODEL] = 0.0 if s.motor_side_model == "power_law" else 1.0
    p[K.P_SPRING_K] = s.power_law_k
    p[K.P_SPRING_P] = s.power_law_p
    p[K.P_SPRING_POLY:K.P_SPRING_POLY + 5] = s.polynomial_k
    p[K.P_LOAD_MODEL] = {"polynomial": 0.0, "power_law": 1.0, "none": 2.0}[ld.model]
    p[K.P_LOAD_POLY:K.P_LOAD_POLY + 5] = ld.polynomial_k
    p[K.P_LOAD_K] = ld.power_law_k
    p[K.P_LOAD_P] = ld.power_law_p
    p[K.P_LOAD_XMAX] = ld.deflection_limit_m
    p[K.P_LOAD_RATIO] = ld.transmission_ratio
    p[K.P_POS_LIMIT_DECEL] = 1.0 if m.position_limit_mode == "decelerate" else 0.0
    p[K.P_GEO_A] = g.a_m
    p[K.P_GEO_B] = g.b_m
    p[K.P_GEO_ALPHA] = g.alpha_rad
    p[K.P_GEO_BETA] = g.beta_rad
    p[K.P_FR_A0] = fr.alpha0_n
    p[K.P_FR_A1] = fr.alpha1_n
    p[K.P_FR_A2] = fr.alpha2_n_s_m
    p[K.P_FR_V0] = fr.stribeck_velocity_m_s
    p[K.P_STRIDE] = gt.stride_period_s
    p[K.P_PHASE_OFFSET] = gt.phase_offset
    p[K.P_GAIT_LOCKED] = 1.0 if profile.locked else 0.0
    p[K.P_NOISE_ON] = 1.0 if se.enabled else 0.0
    p[K.P_NOISE_STD] = se.loadcell_noise_std_nm
    p[K.P_NOISE_OFFSET] = se.loadcell_offset_nm
    p[K.P_ENC_MOTOR] = se.motor_encoder_counts_per_rev
    p[K.P_ENC_ANKLE] = se.ankle_encoder_counts_per_rev
    p[K.P_SEED] = float(se.seed % (2**53))
    period = 1.0 / params.control_rate_hz
    p[K.P_VFILT_MOTOR] = 1.0 - math.exp(-2.0 * math.pi * se.motor_velocity_filter_hz * period) \
        if se.motor_velocity_filter_hz > 0.0 else 1.0
    p[K.P_VFILT_ANKLE] = 1.0 - math.exp(-2.0 * math.pi * se.ankle_velocity_filter_hz * period) \
        if se.ankle_velocity_filter_hz > 0.0 else 1.0
    p[K.P_TORQUE_MARGIN] = torque_margin_nm(params, profile)
    w = params.wearer  # the entraining wearer
    p[K.P_W_ON] = 1.0 if gt.mode == "entraining" else 0.0
    p[K.P_W_COUPLING] = w.coupling_per_nm_s
    p[K.P_W_ADVANCE] = w.prc_advance_phase
    p[K.P_W_DELAY] = w.prc_delay_phase
    p[K.P_W_RATIO] = w.prc_delay_ratio
    p[K.P_W_KAPPA] = w.prc_concentration
    p[K.P_W_NOISE] = w.stride_noise_cv
    p[K.P_W_SEED] = float(w.seed % (2**53))
    a, b = state_space(params)
    ad, bd = discretize(a, b, dt)
    # acceleration_limit_mode: the state shift of a unit constant input on x2' (kernel's
    # command_derivative_shift): Ad^-1 Gamma e2 with Gamma e2 the ZOH response to that input.
    p[K.P_ACC_MODE] = 0.0 if m.acceleration_limit_mode == "motion" else 1.0
    e2 = np.zeros(4)
    e2[2] = 1.0
    p[K.P_ACC_SHIFT:K.P_ACC_SHIFT + 4] = np.linalg.solve(ad, discretize(a, e2, dt)[1])
    return KernelData(p, ad, bd, profile.breaks, profile.coefficients)


class PlantOutput:
    """Named view on one output vector (see ``kernel.Y_*``); the vector itself is ``.y``."""

    __slots__ = ("y", "cycle")

    def __init__(self, y: np.ndarray, cycle: int) -> None:
        self.y = y
        self.cycle = cycle

    theta_m = property(lambda s: float(s.y[K.Y_THETA_M]), doc="measured motor position [rad]")
    theta_e = property(lambda s: float(s.y[K.Y_THETA_E]), doc="measured ankle angle [rad]")
    dtheta_m = property(lambda s: float(s.y[K.Y_DTHETA_M]), doc="motor velocity [rad/s]")
    dtheta_e = property(lambda s: float(s.y[K.Y_DTHETA_E]), doc="ankle velocity [rad/s]")
    tau_m = property(lambda s: float(s.y[K.Y_TAU_M]), doc="motor torque [Nm]")
    tau_s = property(lambda s: float(s.y[K.Y_TAU_S]), doc="loadcell spring torque [Nm]")
    gait_phase = property(lambda s: float(s.y[K.Y_PHASE]), doc="gait phase [0, 1)")
    stride = property(lambda s: int(s.y[K.Y_STRIDE]), doc="stride index")
    limit_flags = property(lambda s: int(s.y[K.Y_FLAGS]), doc="limit bits of the last cycle")

    @property
    def measurement(self) -> np.ndarray:
        """What a controller sees on /jlo/state: [theta_m, theta_e, dtheta_m, dtheta_e, tau_m, tau_s]."""
        return self.y[: K.N_MEAS]


class Plant:
    """The JLO plant: ``reset()`` then ``step(command)`` once per control cycle.

    >>> plant = Plant(PlantParams())
    >>> out0 = plant.reset()          # state at cycle 0
    >>> out1 = plant.step(0.0)        # command for cycle 0 -> state at cycle 1
    """

    def __init__(self, params: PlantParams, profile: GaitProfile | None = None) -> None:
        self.params = params
        self.data = kernel_data(params, profile)
        self.x = np.zeros(K.N_STATE)
        self.y = np.zeros(K.N_OUT)
        self.cycle = 0
        self.reset()

    @property
    def time_s(self) -> float:
        """Time of the current cycle, ``stamp_ns * 1e-9`` (as the controllers see it)."""
        return self.stamp_ns * 1e-9

    @property
    def stamp_ns(self) -> int:
        return self.cycle * self.params.control_period_ns

    def reset(self, motor_position_rad: float | None = None) -> PlantOutput:
        """Back to cycle 0 with the motor at rest (at ``initial_motor_position_rad`` by default)."""
        position = self.params.initial_motor_position_rad if motor_position_rad is None else float(motor_position_rad)
        m = self.params.motor
        if not math.isfinite(position) or (self.params.configuration == "connected" and not (
                m.position_min_rad <= position <= m.position_max_rad)):
            raise ValueError(f"reset motor position {position!r} rad is outside the endstops "
                             f"[{m.position_min_rad}, {m.position_max_rad}] rad")
        self.x[:] = 0.0
        self.x[0] = position
        self.cycle = 0
        d = self.data
        K.init_wearer(self.x, d.p)
        K.outputs(self.x, 0.0, 0.0, 0.0, 0, 0, d.p, d.breaks, d.coefs, self.y)
        return PlantOutput(self.y.copy(), 0)

    def step(self, command_rad_s: float) -> PlantOutput:
        """Apply the motor velocity command for the current cycle; return the next cycle's output.

        A NaN/inf command raises ``CommandError`` and leaves the plant untouched (the drive layer
        decides what a faulted drive does instead).
        """
        u = float(command_rad_s)
        if not math.isfinite(u):
            raise CommandError(f"motor velocity command {u!r} rad/s is not finite (cycle {self.cycle})")
        d = self.data
        K.step_cycle(self.x, u, self.cycle, d.p, d.ad, d.bd, d.breaks, d.coefs, self.y)
        self.cycle += 1
        return PlantOutput(self.y.copy(), self.cycle)

    def output(self) -> PlantOutput:
        """The outputs of the current cycle (a copy)."""
        return PlantOutput(self.y.copy(), self.cycle)
