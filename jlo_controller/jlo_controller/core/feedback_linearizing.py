"""Feedback-linearizing spring-torque controller with disturbance feedforward (Sec. 5.1, Eqs. 5.3-5.11).

Model (the controller's own copy, defaults = the plant's defaults from ``PlantParams``):
motor side tau_s,m = r k (lambda theta_m)^p (Eq. 4.3 / 5.3), moment arm r(theta_e) (Eq. 5.5),
load side tau_s,e = r F_s,e(r theta_e) (Eq. 4.2 / 4.4, held at its validity bound like the plant).

Feedforward (Eq. 5.3): the modelled wearer torque is added to the desired torque,
tau+_des = tau_des + tau_s,e, and to the measured one, tau+_s = tau_s + tau_s,e (the loadcell
measures tau_s, Sec. 5.1). Differentiating tau+ = r k (lambda theta+_m)^p (Eq. 5.4):

    d tau+/dt = f(x) + g(x) u,   f = (dr/dtheta_e) dtheta_e k (lambda theta+)^p,
                                 g = p r k (lambda theta+)^(p-1) lambda,    u = dtheta_m

and the motor is a velocity source much faster than this loop (Sec. 5.1), so u = dtheta_m,des.
With v = d tau+_des/dt + k_p (tau+_des - tau+_s) (Eq. 5.8; tau+_des - tau+_s = tau_des - tau_s)
the inversion u = (v - f) / g (Eq. 5.6) gives d e/dt + k_p e = 0 (Eqs. 5.9-5.11), a first-order
error with rise time 2.2 / k_p = 35 ms for k_p = 62.83 (10 Hz, Eq. 5.13). With the feedforward on,
v contains the rate of the modelled wearer torque, d tau_s,e/dt = (dr/dtheta_e dtheta_e) F_s,e +
r F_s,e'(r theta_e) (dr/dtheta_e theta_e + r) dtheta_e, which is how the disturbance is anticipated.

The singular region (slack cable). g = 0 at theta+ = 0 and tau+ = 0 (p > 1), so Eq. 5.6 is
singular whenever the cable is slack or the desired torque is zero. We handle it explicitly:

1. The operating point of f and g is given as a motor-side *torque* tau_op and turned into a
   position with the power law's analytic inverse, lambda theta_op = (tau_op / (r k))^(1/p)
   (Sec. 4.3: the reason the power law was chosen). ``linearization_point`` picks tau_op:
   ``desired`` = tau+_des, exactly Eq. 5.6 (f and g at theta_m,des); ``measured`` = tau+_s, the
   exact linearization at the current state (theta+ of Eq. 5.3 from the loadcell, independent of
   the motor-position calibration Ch. 6 worries about); ``larger`` (default) = the larger of the
   two. ``larger`` uses the desired point while loading (a finite gain when starting from a slack
   cable, where the measured one is singular) and the measured point while unloading (where the
   desired point -> 0 would command a full-speed unwind past the taut point into slack).
2. tau_op is floored at ``torque_floor_nm``, so g >= g(tau_floor) > 0 and u stays finite.
3. While the measured motor-side torque tau+_s is below the floor the cable is (taken as) slack:
   there the torque says nothing about how deep in the slack the motor is, and Eq. 5.6 alone
   would leave a motor wherever it came to rest (with the feedforward on, the unwind at push-off
   parks it several rad deep in the slack and the next pulse starts late). So the command is the
   larger of Eq. 5.6 and a position loop on the encoder towards the position at which the model
   gives the desired torque, theta_des = (max(tau+_des, 0) / (r k))^(1/p) / lambda (0 = just
   taut, the zeroing convention of Sec. 4.1): u = max((v - f) / g, k_p (theta_des - theta_m)).
   The larger of the two, because a torque below the floor can also be an unmodelled wearer
   load (feedforward off) that Eq. 5.6 must keep pulling against. The result is bounded by
   ``slack_velocity_limit_rad_s`` so the motor does not race into the taut point.
4. The command is clipped to the drive's velocity limit (628 rad/s, Sec. 5.2); a NaN/inf
   measurement or reference, or a vanishing moment arm (r < 1 mm), gives the command 0.
5. The loadcell offset. Point 3 detects slack from the loadcell; a positive offset larger than the
   floor (+0.1 Nm against 0.05) hides it: the loadcell then reads the offset on a slack cable, the
   law asks for a torque 0.1 Nm lower, which a cable (tension only) cannot give, with g at the
   floor (the smallest gain, so the largest command), and the motor unwinds at speed deep into
   the slack (-27 rad against -6 without the offset, docs/experiments.md) and every pulse starts
   late. So the cable is also *known* slack when the motor encoder is more than
   ``slack_margin_rad`` below the taut point with the ankle plantarflexed (neither side then loads
   the spring: the true torque is 0 whatever the model's parameters), point 3's branch runs there
   whatever the loadcell reads, and the loadcell's reading there is the offset: a first-order
   estimate (``loadcell_offset_time_constant_s``) learned on those cycles is removed from the
   measured torque everywhere. With an exact loadcell the estimate stays exactly 0 (bit for bit).
   The encoder's zero is the cable's taut point only as well as the zeroing (Sec. 4.1, Ch. 6);
   the margin (2 rad = 1.6 mm of cable) covers that.
6. The wearer's share. The feedforward's tau_s,e is the controller's model of the wearer (Eqs. 4.2/5.2
   with ``model.load``), and its transmission ratio is an ASSUMPTION no identification separates from
   the Eq. 4.8 polynomial (docs/plant_model.md), so a real wearer differs from it. The law does not
   trust it blindly: the loadcell and the motor encoder observe the wearer's torque through the
   controller's own spring model (Eqs. 4.3/4.6: tau_s = r F_s,m(lambda theta_m) - tau_s,e), on every
   cycle with the cable loaded on the motor side (theta_m > 0) and the wearer model inside its
   range (0 < x < bound, where the torque depends on the ratio):

       y = r k (lambda theta_m)^p - tau_s                      (the observed wearer torque)
       J = d tau_s,e / d rho = r F_s,e'(x) r theta_e,  x = rho r theta_e

   and the ratio rho is fitted online by Gauss-Newton with exponential forgetting (an ASSUMPTION:
   the wearer's shape is the model's, only the ratio is unknown; ``wearer_fit_time_constant_s``):
   C <- C + gamma (J^2 - C), rho <- rho + gamma J (y - tau_s,e(rho)) / (C + C0), gamma = dt / time
   constant, C0 = 1 Nm^2 (keeps the first steps small while C is still building up), rho kept
   within [1/R, R] x the model's (``wearer_fit_range`` R). The fitted ratio replaces the model's
   everywhere in the law (and in the ``preview`` planner). With an exact model and exact sensors
   y - tau_s,e is rounding only, so the fit stays at the model's value to ~1e-15. The fit trusts the
   spring model instead (k, p, lambda of Eq. 4.3): a spring-model error shows up in y and drives the
   fit towards its bound, which R limits (the robustness sweep measures what that costs).

No input gives a NaN or inf command (tests check randomized states).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from jlo_model.models import (
    load_deflection_m,
    moment_arm_derivative_m_rad,
    moment_arm_m,
    polynomial_force_n,
    power_law_force_n,
    power_law_inverse_m,
)
from jlo_model.params import GeometryParams, LoadParams, PlantParams
from jlo_msgs_py.config import param
from jlo_msgs_py.flat_layout import FlatLayout
from numba import njit

from .base import N_S_BASE, S_LAST_COMMAND, S_LIMITED, S_NONFINITE_INPUTS, Controller

_PLANT = PlantParams()  # the one source of default model numbers

MIN_MOMENT_ARM_M = 1e-3  # below this the cable has no lever on the ankle: command 0

# ---- flat parameter vector ------------------------------------------------------------------
_F = FlatLayout("F_")
F_KP = _F.add("F_KP")
F_FEEDFORWARD = _F.add("F_FEEDFORWARD")
F_POINT = _F.add("F_POINT")  # 0 desired, 1 measured, 2 larger
F_TORQUE_FLOOR = _F.add("F_TORQUE_FLOOR")
F_SLACK_VELOCITY = _F.add("F_SLACK_VELOCITY")
F_COMMAND_LIMIT = _F.add("F_COMMAND_LIMIT")
F_SPRING_K = _F.add("F_SPRING_K")
F_SPRING_P = _F.add("F_SPRING_P")
F_LAMBDA = _F.add("F_LAMBDA")
F_GEO_A = _F.add("F_GEO_A")
F_GEO_B = _F.add("F_GEO_B")
F_GEO_ALPHA = _F.add("F_GEO_ALPHA")
F_GEO_BETA = _F.add("F_GEO_BETA")
F_LOAD_MODEL = _F.add("F_LOAD_MODEL")  # 0 polynomial, 1 power law, 2 none
F_LOAD_POLY = _F.add("F_LOAD_POLY", 5)
F_LOAD_K = _F.add("F_LOAD_K")
F_LOAD_P = _F.add("F_LOAD_P")
F_LOAD_XMAX = _F.add("F_LOAD_XMAX")
F_LOAD_RATIO = _F.add("F_LOAD_RATIO")
F_SLACK_MARGIN = _F.add("F_SLACK_MARGIN")  # motor below -this with the ankle plantarflexed: known slack [rad]
F_OFFSET_RATE = _F.add("F_OFFSET_RATE")  # 1 / time constant of the loadcell offset estimate [1/s] (0 = off)
F_FIT_RATE = _F.add("F_FIT_RATE")  # 1 / time constant of the wearer-ratio fit [1/s] (0 = trust the model)
F_FIT_RANGE = _F.add("F_FIT_RANGE")  # the fitted ratio stays within [1/this, this] x the model's
N_F = _F.end()
_F.check(globals())

# ---- state vector -------------------------------------------------------------------------------
_S = FlatLayout("S_", start=N_S_BASE)  # after the entries every built-in law keeps (base.S_*)
S_SLACK = _S.add("S_SLACK")  # cycles in which the cable was taken as slack
S_NO_LEVER = _S.add("S_NO_LEVER")  # cycles with a vanishing moment arm
S_OFFSET = _S.add("S_OFFSET")  # the loadcell offset estimate [Nm] (learned while the cable is known slack)
S_OFFSET_SAMPLES = _S.add("S_OFFSET_SAMPLES")  # cycles the estimate learned from
S_RATIO = _S.add("S_RATIO")  # fitted wearer transmission ratio minus the model's (0 after a reset: the model's)
S_FIT_CURVATURE = _S.add("S_FIT_CURVATURE")  # C of point 6: the forgotten mean of J^2 [Nm^2]
S_FIT_SAMPLES = _S.add("S_FIT_SAMPLES")  # cycles the fit learned from
N_S = _S.end()
_S.check(globals())
PLANTAR_MARGIN_RAD = 0.01  # theta_e below -this is plantarflexion whatever the ankle encoder's count

POINTS = ("desired", "measured", "larger")
FIT_CURVATURE_PRIOR = 1.0  # C0 of point 6 [Nm^2]: J^2 is ~25-3000 Nm^2 on a gait, so it matters only at the start


@dataclass(frozen=True)
class SpringModelParams:
    """Motor-side spring model of the controller (Eq. 4.3); defaults are the plant's."""

    power_law_k: float = param(_PLANT.spring.power_law_k, lo=0.0, lo_open=True,
                               doc="k_s,m of Eq. 4.3 [N/m^p] (Sec. 4.2)")
    power_law_p: float = param(_PLANT.spring.power_law_p, lo=1.0, hi=5.0, doc="p_m of Eq. 4.3 (Sec. 4.2)")
    screw_lead_m: float = param(_PLANT.motor.screw_lead_m, lo=0.0, lo_open=True,
                                doc="ball-screw lead [m]; lambda = lead / 2 pi (Table 2.1)")

    @property
    def screw_ratio_m_rad(self) -> float:
        return self.screw_lead_m / (2.0 * math.pi)


@dataclass(frozen=True)
class ModelParams:
    """The controller's model of the JLO: its own copy, so a model error can be studied."""

    spring: SpringModelParams = field(default_factory=SpringModelParams)
    load: LoadParams = field(default_factory=LoadParams)
    geometry: GeometryParams = field(default_factory=GeometryParams)

    @staticmethod
    def from_plant(plant: PlantParams) -> ModelParams:
        """The model that matches a plant exactly (no model error)."""
        return ModelParams(SpringModelParams(plant.spring.power_law_k, plant.spring.power_law_p,
                                             plant.motor.screw_lead_m), plant.load, plant.geometry)


@dataclass(frozen=True)
class FeedbackLinearizingParams:
    """Parameters of the feedback-linearizing controller (ROS parameters of ``feedback_linearizing``)."""

    kp_per_s: float = param(62.83, lo=0.0, lo_open=True,
                            doc="k_p of Eq. 5.8 [1/s]; 62.83 = 2 pi 10 Hz bandwidth (Sec. 5.1)")
    feedforward: bool = param(True, doc="add the modelled load-side torque (Eq. 5.3) to the desired torque")
    linearization_point: str = param(
        "larger", choices=POINTS,
        doc="where f and g of Eq. 5.4 are evaluated: 'desired' (Eq. 5.6 as printed), 'measured' (theta+ "
            "from the loadcell) or 'larger' of the two torques (default; see docs/controllers.md)")
    torque_floor_nm: float = param(0.05, lo=0.0, lo_open=True,
                                   doc="lower bound of the operating-point torque, and slack threshold [Nm]")
    slack_velocity_limit_rad_s: float = param(400.0, lo=0.0, lo_open=True,
                                              doc="velocity bound while the cable is slack [rad/s]")
    command_limit_rad_s: float = param(_PLANT.motor.velocity_limit_rad_s, lo=0.0, lo_open=True,
                                       doc="command clipped to +- this [rad/s] (drive limit, Sec. 5.2)")
    slack_margin_rad: float = param(
        2.0, lo=0.0, lo_open=True,
        doc="the cable is known slack when the motor encoder is more than this below the taut point (0, "
            "Sec. 4.1) with the ankle plantarflexed: the slack branch then runs whatever the loadcell "
            "reads, and the loadcell offset is learned there (assumption: covers the zeroing error) [rad]")
    loadcell_offset_time_constant_s: float = param(
        0.2, lo=0.0,
        doc="time constant of the online loadcell offset estimate, learned while the cable is known slack "
            "(the true torque is 0 there) and removed from the measured torque; 0 = off [s]")
    wearer_fit_time_constant_s: float = param(
        2.0, lo=0.0,
        doc="time constant of the online fit of the wearer model's transmission ratio from the loadcell and the "
            "motor encoder (docs/controllers.md); 0 = trust model.load as given [s]")
    wearer_fit_range: float = param(
        1.3, lo=1.0,
        doc="the fitted ratio stays within [1/this, this] x model.load.transmission_ratio (assumption: the "
            "wearer model is right within 30 %, wider than the robustness sweep's 20 %; a spring-model error "
            "otherwise drives the fit to the bound, docs/controllers.md)")
    model: ModelParams = field(default_factory=ModelParams)


@njit(cache=True, inline="always")
def load_force_slope(x: float, p: np.ndarray) -> float:
    """dF_s,e/dx of the wearer model at deflection x > 0 [N/m] (Eq. 4.8 polynomial or Eq. 4.4 power law)."""
    if p[F_LOAD_MODEL] < 0.5:
        k1 = p[F_LOAD_POLY]
        k2 = p[F_LOAD_POLY + 1]
        k3 = p[F_LOAD_POLY + 2]
        k4 = p[F_LOAD_POLY + 3]
        k5 = p[F_LOAD_POLY + 4]
        return k1 + x * (2.0 * k2 + x * (3.0 * k3 + x * (4.0 * k4 + x * 5.0 * k5)))
    return p[F_LOAD_P] * p[F_LOAD_K] * x ** (p[F_LOAD_P] - 1.0)


@njit(cache=True)
def load_torque_and_rate(theta_e: float, dtheta_e: float, r: float, dr: float, p: np.ndarray, ratio: float
                         ) -> tuple[float, float]:
    """Modelled wearer torque tau_s,e = r F_s,e(ratio r theta_e) (Eqs. 4.2/4.4, Eq. 5.2) and its rate [Nm/s]
    (``ratio``: the model's transmission ratio, or the fitted one)."""
    model = p[F_LOAD_MODEL]
    if model > 1.5:
        return 0.0, 0.0
    xmax = p[F_LOAD_XMAX]
    x = load_deflection_m(theta_e, r, ratio, xmax)
    if x <= 0.0:
        return 0.0, 0.0
    if model < 0.5:
        force = polynomial_force_n(x, p[F_LOAD_POLY], p[F_LOAD_POLY + 1], p[F_LOAD_POLY + 2], p[F_LOAD_POLY + 3],
                                   p[F_LOAD_POLY + 4])
    else:
        force = power_law_force_n(x, p[F_LOAD_K], p[F_LOAD_P])
    dforce_dx = load_force_slope(x, p)
    # Held at the validity bound, the deflection no longer moves with theta_e.
    dx_dt = ratio * (dr * theta_e + r) * dtheta_e if ratio * r * theta_e < xmax else 0.0
    return r * force, dr * dtheta_e * force + r * dforce_dx * dx_dt


@njit(cache=True, inline="always")
def wearer_fit(theta_m: float, theta_e: float, tau_s: float, r: float, tau_se: float, ratio: float, dt: float,
               p: np.ndarray, state: np.ndarray) -> None:
    """One step of the online fit of the wearer's transmission ratio (point 6 of the module docstring)."""
    if p[F_LOAD_MODEL] > 1.5 or not (theta_m > 0.0 and theta_e > 0.0):
        return
    x = ratio * r * theta_e
    if not (x < p[F_LOAD_XMAX]):
        return  # held at the bound: the torque does not depend on the ratio there
    jac = r * load_force_slope(x, p) * r * theta_e  # d tau_s,e / d ratio [Nm]
    if not (jac > 0.0):
        return
    observed = r * power_law_force_n(p[F_LAMBDA] * theta_m, p[F_SPRING_K], p[F_SPRING_P]) - tau_s
    gain = p[F_FIT_RATE] * dt
    if gain > 1.0:
        gain = 1.0
    state[S_FIT_CURVATURE] += gain * (jac * jac - state[S_FIT_CURVATURE])
    delta = state[S_RATIO] + gain * jac * (observed - tau_se) / (state[S_FIT_CURVATURE] + FIT_CURVATURE_PRIOR)
    model_ratio = p[F_LOAD_RATIO]
    lo = model_ratio * (1.0 / p[F_FIT_RANGE] - 1.0)
    hi = model_ratio * (p[F_FIT_RANGE] - 1.0)
    if delta < lo:
        delta = lo
    elif delta > hi:
        delta = hi
    if math.isfinite(delta):
        state[S_RATIO] = delta
        state[S_FIT_SAMPLES] += 1.0


@njit(cache=True, inline="always")
def feedback_linearizing_step(t: float, dt: float, meas: np.ndarray, ref: np.ndarray, params: np.ndarray,
                              state: np.ndarray) -> float:
    """The body of :func:`feedback_linearizing_law`, inlined where it is called: the per-law offline loops
    (``core/loops.py``) call it directly, the law (ROS node, any other caller) wraps it."""
    theta_e = meas[1]
    dtheta_e = meas[3]
    tau_s = meas[5]
    # Known slack (point 5 of the module docstring): the motor well below the taut point and the
    # ankle plantarflexed, so neither side loads the spring and the true torque is 0.
    known_slack = meas[0] < -params[F_SLACK_MARGIN] and theta_e < -PLANTAR_MARGIN_RAD
    gain = params[F_OFFSET_RATE] * dt
    if gain > 0.0 and math.isfinite(tau_s):
        if gain > 1.0:
            gain = 1.0
        if known_slack:
            state[S_OFFSET] += gain * (tau_s - state[S_OFFSET])
            state[S_OFFSET_SAMPLES] += 1.0
        tau_s = tau_s - state[S_OFFSET]
    tau_des = ref[0]
    dtau_des = ref[1]
    if not (math.isfinite(theta_e) and math.isfinite(dtheta_e) and math.isfinite(tau_s)
            and math.isfinite(tau_des) and math.isfinite(dtau_des)):
        state[S_NONFINITE_INPUTS] += 1.0
        state[S_LAST_COMMAND] = 0.0
        return 0.0
    a = params[F_GEO_A]
    b = params[F_GEO_B]
    alpha = params[F_GEO_ALPHA]
    beta = params[F_GEO_BETA]
    r = moment_arm_m(theta_e, a, b, alpha, beta)  # Eq. 5.5
    if not (r >= MIN_MOMENT_ARM_M):
        state[S_NO_LEVER] += 1.0
        state[S_LAST_COMMAND] = 0.0
        return 0.0
    dr = moment_arm_derivative_m_rad(theta_e, a, b, alpha, beta)
    tau_se = 0.0
    dtau_se = 0.0
    if params[F_FEEDFORWARD] > 0.5:
        ratio = params[F_LOAD_RATIO] + state[S_RATIO]  # the model's, or the fitted one (point 6)
        tau_se, dtau_se = load_torque_and_rate(theta_e, dtheta_e, r, dr, params, ratio)
        if params[F_FIT_RATE] > 0.0:
            wearer_fit(meas[0], theta_e, tau_s, r, tau_se, ratio, dt, params, state)
    tau_des_plus = tau_des + tau_se  # Eq. 5.3
    tau_plus = tau_s + tau_se  # Eq. 5.3 with the loadcell torque
    v = dtau_des + dtau_se + params[F_KP] * (tau_des - tau_s)  # Eq. 5.8 on tau+
    point = params[F_POINT]
    if point < 0.5:
        tau_op = tau_des_plus
    elif point < 1.5:
        tau_op = tau_plus
    else:
        tau_op = tau_des_plus if tau_des_plus > tau_plus else tau_plus
    floor = params[F_TORQUE_FLOOR]
    if not (tau_op > floor):
        tau_op = floor
    k = params[F_SPRING_K]
    pm = params[F_SPRING_P]
    lam = params[F_LAMBDA]
    force_op = tau_op / r
    x_op = power_law_inverse_m(force_op, k, pm)  # lambda theta_op, analytic inverse (Sec. 4.3)
    g = pm * r * force_op / x_op * lam  # Eq. 5.4: p r k (lambda theta)^(p-1) lambda
    f = dr * dtheta_e * force_op  # Eq. 5.4
    u = (v - f) / g  # Eq. 5.6
    if tau_plus < floor or known_slack:
        # Slack cable (point 3 of the module docstring): position loop to where the model gives
        # the desired torque, at a bounded velocity.
        state[S_SLACK] += 1.0
        theta_des = 0.0
        if tau_des_plus > 0.0:
            theta_des = power_law_inverse_m(tau_des_plus / r, k, pm) / lam
        u_position = params[F_KP] * (theta_des - meas[0])
        if u_position > u:
            u = u_position
        vs = params[F_SLACK_VELOCITY]
        if u > vs:
            u = vs
        elif u < -vs:
            u = -vs
    limit = params[F_COMMAND_LIMIT]
    if not math.isfinite(u):  # cannot happen with valid parameters; belt and braces
        u = 0.0
    if u > limit:
        u = limit
        state[S_LIMITED] += 1.0
    elif u < -limit:
        u = -limit
        state[S_LIMITED] += 1.0
    state[S_LAST_COMMAND] = u
    return u


@njit(cache=True)
def feedback_linearizing_law(t: float, dt: float, meas: np.ndarray, ref: np.ndarray, params: np.ndarray,
                             state: np.ndarray) -> float:
    """Eqs. 5.3-5.11 with the singular region handled (module docstring)."""
    return feedback_linearizing_step(t, dt, meas, ref, params, state)


class FeedbackLinearizing(Controller):
    """Feedback linearization + feedforward (Eqs. 5.3-5.11); see the module docstring."""

    name = "feedback_linearizing"
    Params = FeedbackLinearizingParams
    law = staticmethod(feedback_linearizing_law)
    n_state = N_S

    @staticmethod
    def pack(params: FeedbackLinearizingParams) -> np.ndarray:
        m = params.model
        p = np.zeros(N_F)
        p[F_KP] = params.kp_per_s
        p[F_FEEDFORWARD] = 1.0 if params.feedforward else 0.0
        p[F_POINT] = float(POINTS.index(params.linearization_point))
        p[F_TORQUE_FLOOR] = params.torque_floor_nm
        p[F_SLACK_VELOCITY] = params.slack_velocity_limit_rad_s
        p[F_COMMAND_LIMIT] = params.command_limit_rad_s
        p[F_SPRING_K] = m.spring.power_law_k
        p[F_SPRING_P] = m.spring.power_law_p
        p[F_LAMBDA] = m.spring.screw_ratio_m_rad
        p[F_GEO_A] = m.geometry.a_m
        p[F_GEO_B] = m.geometry.b_m
        p[F_GEO_ALPHA] = m.geometry.alpha_rad
        p[F_GEO_BETA] = m.geometry.beta_rad
        p[F_LOAD_MODEL] = {"polynomial": 0.0, "power_law": 1.0, "none": 2.0}[m.load.model]
        p[F_LOAD_POLY:F_LOAD_POLY + 5] = m.load.polynomial_k
        p[F_LOAD_K] = m.load.power_law_k
        p[F_LOAD_P] = m.load.power_law_p
        p[F_LOAD_XMAX] = m.load.deflection_limit_m
        p[F_LOAD_RATIO] = m.load.transmission_ratio
        p[F_SLACK_MARGIN] = params.slack_margin_rad
        tc = params.loadcell_offset_time_constant_s
        p[F_OFFSET_RATE] = 0.0 if tc <= 0.0 else 1.0 / tc
        fc = params.wearer_fit_time_constant_s
        p[F_FIT_RATE] = 0.0 if fc <= 0.0 else 1.0 / fc
        p[F_FIT_RANGE] = params.wearer_fit_range
        return p

    @property
    def wearer_ratio(self) -> float:
        """The wearer transmission ratio the law uses: the model's plus the online fit's correction."""
        return float(self.params_array[F_LOAD_RATIO] + self.state[S_RATIO])
