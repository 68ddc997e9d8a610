"""Plant parameters: typed, SI, validated on load. Every default cites the thesis.

Thesis: "Modeling and model-based torque control of the JLO ankle exoskeleton" (University of
Twente), ``shared/seeds/000_1c2bf3c714daa945.txt``. These defaults are the nominal model: the
simulated plant's defaults (its checked-in file ``jlo_sim/config/plant.yaml`` holds exactly these
values; a test keeps the two equal) and the controllers' model until an identified file replaces it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jlo_msgs_py.config import ParameterError, load, param

# Range of motion of the exoskeleton in the sagittal plane [rad] (Sec. 5.4).
ANKLE_RANGE_OF_MOTION_RAD = (-0.70, 0.52)


@dataclass(frozen=True)
class MotorParams:
    """Closed-loop velocity dynamics of the Moog SMB82 drive (Chapter 3) and its limits."""

    model: str = param("second_order", choices=("second_order", "third_order"),
                       doc="Eq. 3.4 (2nd order, identified) or Eq. 3.5 (3rd order)")
    # Eq. 3.11 / the identified TF (s + 3.993e5)/(s^2 + 666.9 s + 3.993e5): a1 = 2 zeta omega_n,
    # a0 = omega_n^2, and the numerator constant equals a0 as in Eq. 3.4 (unit DC gain).
    tf_a1_per_s: float = param(666.9, lo=0.0, lo_open=True, doc="2 zeta omega_n of Eq. 3.4 [1/s]")
    tf_a0_per_s2: float = param(3.993e5, lo=0.0, lo_open=True, doc="omega_n^2 of Eq. 3.4 [1/s^2]")
    third_order_pole_rad_s: float = param(
        2000.0, lo=0.0, lo_open=True,
        doc="p of Eq. 3.5 [rad/s]; not given in the thesis (assumption: fast pole, the 3rd order "
            "model then overlaps the 2nd order one as in Fig. 3.6)")
    acceleration_limit_rad_s2: float = param(24678.0, lo=0.0, lo_open=True,
                                             doc="Sec. 3.2, mean 10-50 % slope of 2000-7000 rpm steps")
    velocity_limit_rad_s: float = param(628.0, lo=0.0, lo_open=True,
                                        doc="6000 rpm software safety limit (Ch. 3, Sec. 5.2)")
    position_min_rad: float = param(-40.0, doc="software endstop (Ch. 3, Sec. 5.2) [rad]")
    position_max_rad: float = param(90.0, doc="software endstop (Ch. 3, Sec. 5.2) [rad]")
    rotor_inertia_kg_m2: float = param(1.4e-4, lo=0.0, doc="I_c of Eq. 2.4; rotor inertia (Sec. 3.3)")
    damping_nm_s_rad: float = param(0.0, lo=0.0,
                                    doc="B_c of Eq. 2.4; lumped into alpha2 of Eq. B.3 (Sec. B.1)")
    torque_constant_nm_a: float = param(0.40, lo=0.0, lo_open=True, doc="K_t, Eq. 2.7 / Table 2.1")
    torque_limit_nm: float = param(2.85, lo=0.0, lo_open=True, doc="drive torque limit (Ch. 7); flagged")
    screw_lead_m: float = param(0.005, lo=0.0, lo_open=True,
                                doc="ball screw lead; lambda = lead / 2 pi (Table 2.1)")
    cable_mass_kg: float = param(0.0, lo=0.0, doc="m_c of Eq. 2.4; negligible (Sec. B.1)")
    gravity_m_s2: float = param(9.81, lo=0.0, doc="g of Eq. 2.4 (Table 2.1)")
    # Assumption beyond the thesis: how the software endstops stop the motor.
    position_limit_mode: str = param("decelerate", choices=("decelerate", "clamp"),
                                     doc="decelerate: brake at the acceleration limit so the motor comes to "
                                         "rest at the endstop; clamp: the thesis's hard stop within one "
                                         "physics sub-step")
    # Which reading of the acceleration limit of Eq. 3.11 (docs/plant_model.md).
    acceleration_limit_mode: str = param(
        "motion", choices=("motion", "command_derivative"),
        doc="'motion': the motor's acceleration is limited (the measured slew-rate plateau of Sec. 3.2, "
            "Figs. 3.3/3.4; default); 'command_derivative': Eq. 3.11 read literally, sat() acts on the "
            "derivative of the command in the numerator path only")

    @property
    def screw_ratio_m_rad(self) -> float:
        """lambda of Table 2.1 [m/rad]."""
        return self.screw_lead_m / (2.0 * math.pi)

    @property
    def natural_frequency_rad_s(self) -> float:
        return math.sqrt(self.tf_a0_per_s2)

    @property
    def damping_ratio(self) -> float:
        return self.tf_a1_per_s / (2.0 * math.sqrt(self.tf_a0_per_s2))

    def validate(self) -> None:
        if self.position_min_rad >= self.position_max_rad:
            raise ParameterError(
                f"parameter 'motor.position_min_rad' = {self.position_min_rad} must be below "
                f"'motor.position_max_rad' = {self.position_max_rad}")


@dataclass(frozen=True)
class SpringParams:
    """Motor-side force of the Bowden cable + spring (Chapter 4)."""

    motor_side_model: str = param("power_law", choices=("power_law", "polynomial"),
                                  doc="Eq. 4.3 (power law) or Eq. 4.1 with Eq. 4.7 (polynomial)")
    power_law_k: float = param(4.9039e4, lo=0.0, doc="k_s,m of Eq. 4.3 [N/m^p] (Sec. 4.2)")
    power_law_p: float = param(1.6274, lo=1.0, hi=5.0, doc="p_m of Eq. 4.3 (Sec. 4.2)")
    polynomial_k: tuple[float, ...] = param(
        (1.1713e3, 1.1622e5, 4.2222e6, 1.4824e8, 1.3460e9),
        doc="k_m,1..5 of Eq. 4.1 [N/m^n] (Eq. 4.7)")

    def validate(self) -> None:
        if len(self.polynomial_k) != 5:
            raise ParameterError(f"parameter 'spring.polynomial_k' = {list(self.polynomial_k)} must have 5 "
                                 "coefficients (Eq. 4.1)")


@dataclass(frozen=True)
class LoadParams:
    """Load-side disturbance of the wearer (Eqs. 4.2, 4.4, 4.8) and its validity bound."""

    model: str = param("polynomial", choices=("polynomial", "power_law", "none"),
                       doc="Eq. 4.2 with Eq. 4.8 (thesis choice, Sec. 4.3), Eq. 4.4, or no wearer")
    polynomial_k: tuple[float, ...] = param(
        (1.8620e4, 5.7695e6, 1.1860e9, 5.4640e10, 1.6704e9),
        doc="k_e,1..5 of Eq. 4.2 [N/m^n] (Eq. 4.8)")
    power_law_k: float = param(4.9256e5, lo=0.0, doc="k_s,e of Eq. 4.4 [N/m^p] (Sec. 4.2)")
    power_law_p: float = param(1.6668, lo=1.0, hi=5.0, doc="p_e of Eq. 4.4 (Sec. 4.2)")
    # ASSUMPTION. The Eq. 4.8 polynomial was fitted on the small deflections of the locked-motor
    # walking experiment (Fig. 4.3); at the full r * theta_e of the default gait (up to 12.9 mm
    # at 7.5 deg dorsiflexion) it returns 514 Nm, far above a wearer's share of ~10 % of the ankle
    # torque (Sec. 5.2: 10 Nm). Two parameters bring it back (models.load_deflection_m):
    # - transmission_ratio: only this fraction of the attachment-point travel r * theta_e
    #   deflects the spring; the cuff, straps and soft tissue between the JLO and the bones take
    #   the rest. 0.19 puts the default gait's peak at 2.44 mm, i.e. 9.8 Nm, with a disturbance
    #   that follows the gait's dorsiflexion smoothly (no plateau, no steps);
    # - deflection_limit_m: the model's validity bound. Beyond it the model is held at its value
    #   there (10.2 Nm at 2.5 mm) and the kernel flags the hold (LIMIT_LOAD_MODEL_RANGE), so a
    #   user's own gait (CSV) or ratio can never produce the polynomial's hundreds of Nm.
    # With ratio 1 the default gait holds the bound from theta_e = 1.5 deg on: a near-square
    # 10 Nm wave over 40 % of the gait cycle. With the Eq. 4.4 power law, ratio 0.19 gives 2.1 Nm.
    transmission_ratio: float = param(0.19, lo=0.0, hi=1.0, lo_open=True,
                                      doc="fraction of the ankle attachment travel r*theta_e that deflects "
                                          "the spring (assumption, see docs/plant_model.md) [-]")
    deflection_limit_m: float = param(0.0025, lo=0.0, lo_open=True,
                                      doc="validity bound of the load-side model on r*theta_e [m]: "
                                          "the model is held at its value there (assumption, see "
                                          "docs/plant_model.md)")

    def validate(self) -> None:
        if len(self.polynomial_k) != 5:
            raise ParameterError(f"parameter 'load.polynomial_k' = {list(self.polynomial_k)} must have 5 "
                                 "coefficients (Eq. 4.2)")


@dataclass(frozen=True)
class GeometryParams:
    """Moment arm of Eq. 5.5, r = a b sin(alpha - beta - theta_e) / l.

    ASSUMPTION: the thesis refers to the JLO design document for a, b, alpha, beta and does not
    list them. These defaults put the cable perpendicular to the ankle-to-attachment line at
    neutral (alpha - beta = 90 deg), giving r = 0.0962 m at theta_e = 0.
    """

    a_m: float = param(0.10, lo=0.0, lo_open=True, doc="ankle axis to cable attachment on the foot [m]")
    b_m: float = param(0.35, lo=0.0, lo_open=True, doc="ankle axis to Bowden cable exit on the shank [m]")
    alpha_rad: float = param(math.radians(100.0), doc="angle alpha of Eq. 5.5 [rad]")
    beta_rad: float = param(math.radians(10.0), doc="angle beta of Eq. 5.5 [rad]")

    def validate(self) -> None:
        # The cable must keep a positive moment arm (pull into plantarflexion) over the
        # exoskeleton's range of motion, -0.70..0.52 rad (Sec. 5.4): 0 < alpha - beta - theta_e < pi.
        lo, hi = ANKLE_RANGE_OF_MOTION_RAD
        phi = self.alpha_rad - self.beta_rad
        if not (phi - hi > 0.0 and phi - lo < math.pi):
            raise ParameterError(
                f"parameters 'geometry.alpha_rad' - 'geometry.beta_rad' = {phi!r} must lie in "
                f"({hi}, {math.pi - abs(lo):.4f}) so that the moment arm of Eq. 5.5 stays positive over the "
                f"ankle range of motion {lo}..{hi} rad (Sec. 5.4)")


@dataclass(frozen=True)
class FrictionParams:
    """Static LuGre / Stribeck map of the Bowden cable, Eq. B.3 with the values of Eq. B.9."""

    alpha0_n: float = param(30.0, lo=0.0, doc="Coulomb friction alpha0 [N]")
    alpha1_n: float = param(29.0, lo=0.0, doc="static friction parameter alpha1 [N]")
    alpha2_n_s_m: float = param(14.15, lo=0.0, doc="viscous friction alpha2 [N s/m]")
    stribeck_velocity_m_s: float = param(0.54, lo=0.0, lo_open=True, doc="Stribeck velocity v0 [m/s]")


@dataclass(frozen=True)
class GaitParams:
    """Playback of the ankle angle theta_e (the wearer drives the ankle)."""

    mode: str = param("normative", choices=("normative", "csv", "locked", "entraining"),
                      doc="Winter Table A.4 profile, a user CSV profile, a locked ankle (theta_e = 0), or "
                          "Winter's profile at the phase of the entraining wearer's oscillator (group 'wearer', "
                          "docs/entrainment.md)")
    stride_period_s: float = param(1.0, lo=0.2, hi=5.0, doc="duration of one gait cycle [s]; with mode "
                                                            "'entraining' the wearer's preferred stride period T0")
    csv_path: str = param("", doc="CSV of 'phase_percent,angle_deg' rows (mode csv)")
    phase_offset: float = param(0.0, lo=0.0, hi=1.0, hi_open=True, doc="gait phase at t = 0 [0, 1)")


@dataclass(frozen=True)
class SensorParams:
    """Optional sensor realism, off by default; seeded and counter-based, so deterministic. The
    realistic set the experiments use is ``jlo_sim/config/sensors_realistic.yaml`` (each value's
    source there)."""

    enabled: bool = param(False, doc="add loadcell noise/offset and encoder quantization")
    seed: int = param(0, lo=0, hi=2**53 - 1, doc="seed of the sensor noise (exact in the float "
                                                 "parameter vector up to 2^53 - 1)")
    loadcell_noise_std_nm: float = param(0.05, lo=0.0, doc="white noise on tau_s [Nm]")
    loadcell_offset_nm: float = param(0.0, doc="constant loadcell offset [Nm]")
    motor_encoder_counts_per_rev: int = param(0, lo=0, doc="motor encoder resolution; 0 = ideal (exact position "
                                                           "and velocity)")
    ankle_encoder_counts_per_rev: int = param(0, lo=0, doc="ankle absolute encoder resolution; 0 = ideal (exact "
                                                           "angle and velocity)")
    motor_velocity_filter_hz: float = param(
        500.0, lo=0.0, hi=100000.0,
        doc="cut-off of the first-order low-pass on the motor encoder's count noise in the velocity the drive "
            "reports (the drive's own lag is part of Eq. 3.4; assumption; 0 = unfiltered) [Hz]")
    ankle_velocity_filter_hz: float = param(
        50.0, lo=0.0, hi=100000.0,
        doc="cut-off of the first-order low-pass on the ankle encoder's count difference per cycle "
            "(assumption; 0 = unfiltered difference) [Hz]")


@dataclass(frozen=True)
class WearerParams:
    """The entraining wearer of ``gait.mode: entraining`` (``core/wearer.py``).

    dphi/dt = 1/T_i + c Z(phi) tau_s, Z = v(phi - phi_a) - rho v(phi - phi_d),
    v(x) = exp(kappa (cos 2 pi x - 1)); T_i = T0 exp(sigma g_i), T0 = ``gait.stride_period_s``.
    Every default is an ASSUMPTION chosen so that 10 Nm pulses show the behaviours Ahn & Hogan
    (PLoS ONE 2012, e31767) report: entrainment only near the preferred period, locking with the
    pulse in push-off from any initial phase, tens of strides to lock (docs/entrainment.md).
    """

    coupling_per_nm_s: float = param(
        0.12, lo=0.0, hi=1.0,
        doc="c: phase advance [fraction of a cycle] per N m s of delivered torque impulse at the PRC's "
            "advance peak (assumption; 0 = a wearer who ignores the exoskeleton)")
    prc_advance_phase: float = param(0.5, lo=0.0, hi=1.0, hi_open=True,
                                     doc="phi_a: gait phase of the PRC's advance peak (push-off, assumption) [0, 1)")
    prc_delay_phase: float = param(0.15, lo=0.0, hi=1.0, hi_open=True,
                                   doc="phi_d: gait phase of the PRC's delay lobe (early stance, assumption) [0, 1)")
    prc_delay_ratio: float = param(0.5, lo=0.0, hi=2.0,
                                   doc="rho: depth of the delay lobe relative to the advance peak (assumption)")
    prc_concentration: float = param(4.0, lo=0.1, hi=100.0,
                                     doc="kappa: concentration of both lobes, larger = narrower (assumption)")
    stride_noise_cv: float = param(0.01, lo=0.0, hi=0.2,
                                   doc="sigma: stride-to-stride variability of the intrinsic stride period "
                                       "(lognormal, ~CV; healthy walking 1-3 %) [-]")
    seed: int = param(0, lo=0, hi=2**53 - 1, doc="seed of the stride-to-stride noise (counter-based: stride i "
                                                 "of seed s is always the same draw)")


@dataclass(frozen=True)
class PlantParams:
    """Everything the plant core needs. Units are SI and in each name."""

    configuration: str = param("connected", choices=("connected", "disconnected"),
                               doc="'disconnected': motor decoupled from the screw, no endstops, no "
                                   "spring and no cable friction, as in the motor identification of "
                                   "Ch. 3 (the 628 rad/s software velocity limit still applies; raise "
                                   "motor.velocity_limit_rad_s to 785 = 7500 rpm for Ch. 3's 7000 rpm steps)")
    physics_rate_hz: float = param(4000.0, lo=1000.0, hi=4000.0, doc="physics sub-step rate (Sec. 3.1: 4 kHz)")
    control_rate_hz: float = param(1000.0, lo=100.0, hi=4000.0, doc="control cycle rate (commands held, ZOH)")
    initial_motor_position_rad: float = param(0.0, doc="theta_m at t = 0 (0 = cable just taut)")
    motor: MotorParams = field(default_factory=MotorParams)
    spring: SpringParams = field(default_factory=SpringParams)
    load: LoadParams = field(default_factory=LoadParams)
    geometry: GeometryParams = field(default_factory=GeometryParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    gait: GaitParams = field(default_factory=GaitParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    wearer: WearerParams = field(default_factory=WearerParams)  # gait.mode entraining

    @property
    def substeps(self) -> int:
        return int(round(self.physics_rate_hz / self.control_rate_hz))

    @property
    def control_period_ns(self) -> int:
        return int(round(1e9 / self.control_rate_hz))

    def validate(self) -> None:
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                f"parameter 'physics_rate_hz' = {self.physics_rate_hz} must be an integer multiple of "
                f"'control_rate_hz' = {self.control_rate_hz}")
        if abs(1e9 / self.control_rate_hz - round(1e9 / self.control_rate_hz)) > 1e-6:
            raise ParameterError(
                f"parameter 'control_rate_hz' = {self.control_rate_hz} must give an integer period in ns")
        m = self.motor
        if self.configuration == "connected" and not (
                m.position_min_rad <= self.initial_motor_position_rad <= m.position_max_rad):
            raise ParameterError(
                f"parameter 'initial_motor_position_rad' = {self.initial_motor_position_rad!r} is outside the "
                f"endstops [{m.position_min_rad}, {m.position_max_rad}] ('motor.position_min_rad', "
                "'motor.position_max_rad')")
        if self.gait.mode == "csv" and not self.gait.csv_path:
            raise ParameterError("parameter 'gait.csv_path' = '' must name a CSV file when gait.mode is 'csv'")


def load_plant_params(*sources: str | Path | Mapping[str, Any] | None, node_name: str | None = "plant"
                      ) -> PlantParams:
    """Defaults, then each source (YAML path, ROS params file or mapping) on top."""
    return load(PlantParams, *sources, node_name=node_name)
