"""The entraining wearer: a limit-cycle phase oscillator driven by the delivered torque.

With ``gait.mode: entraining`` the ankle angle is not played back against time: it is the gait
profile (Winter, Table A.4, as for ``normative``) evaluated at the phase phi of a phase oscillator
whose input is the torque the exoskeleton actually delivers, the spring torque tau_s of Eq. 4.6
at every physics sub-step (not the reference):

    dphi/dt = omega_i + c * Z(phi) * tau_s(t)          phi in cycles, 0 = heel strike

* omega_i = 1 / T_i: the intrinsic stride frequency of stride i. T_i = T0 exp(sigma g_i) with T0
  the preferred stride period (``gait.stride_period_s``), sigma the stride-to-stride variability
  (``wearer.stride_noise_cv``) and g_i a standard normal sample drawn from a counter-based hash
  of (``wearer.seed``, i) (``kernel.gaussian``): the same seed and stride always give the same
  T_i, in the ROS plant and offline, from any restart. Drawn once per stride, at its heel strike.
* c [cycles / (N m s)] (``wearer.coupling_per_nm_s``): the phase advance of a unit torque impulse
  at the peak of the phase response curve.
* Z(phi): the phase response curve (PRC) per unit torque impulse, two von Mises lobes,

      Z(phi) = v(phi - phi_a) - rho v(phi - phi_d),  v(x) = exp(kappa (cos 2 pi x - 1)),

  an advance lobe (peak 1) centred in push-off at phi_a and a delay lobe (depth rho) centred in
  early/mid stance at phi_d, of concentration kappa.

Why this model (docs/entrainment.md has the full reasoning and the sources): Ahn & Hogan (PLoS ONE
7(3) e31767, 2012) found that gait entrains to periodic plantarflexion pulses only near the
preferred period (a narrow basin), always phase-locked so that the pulse assists push-off, and
slowly (tens of strides); Ahn & Hogan (PLoS ONE 7(11) e47963, 2012) reproduced this with a
simple state-determined limit-cycle walker, where a push-off impulse at the end of double stance
shortens the stride; Funato et al. (PLoS Comput Biol 12(5) e1004950, 2016) measured phase
response curves of human walking: the phase shift depends on the gait phase of the
perturbation, with advances and delays. A phase oscillator with a PRC is the simplest model with
these properties: the stride map of the pulse onset phase psi is psi' = psi - d / T0 + Delta(psi)
(d = T0 - pulse period), Delta the phase shift of one delivered pulse; it locks where
Delta(psi*) = d / T0 on a falling flank of Delta, only if |d| / T0 is below the peak of Delta (the
basin), and reaches the lock by drifting at d / T0 per stride (slow). The lobe shapes, phases,
widths and the coupling are ASSUMPTIONS (the papers give the behaviours, not these numbers).

Everything here is a pure compiled function of scalars; ``kernel.step_cycle`` calls
:func:`oscillator_substep` once per physics sub-step and keeps the oscillator's state in the plant
state vector (``kernel.X_*``), so the oscillator is part of the bit-for-bit kernel.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

WearerCoefficients = namedtuple("WearerCoefficients", (
    "on", "period_s", "coupling", "advance_phase", "delay_phase", "delay_ratio", "kappa", "noise_cv",
    "seed",
))
WearerCoefficients.__doc__ = "Parameters of the entraining wearer (see the module doc)."


@njit(cache=True, error_model="numpy", inline="always")
def _lobe(x: float, kappa: float) -> float:
    return math.exp(kappa * (math.cos(2.0 * math.pi * x) - 1.0))


@njit(cache=True, error_model="numpy")
def prc(phase: float, advance_phase: float, delay_phase: float, delay_ratio: float, kappa: float) -> float:
    """Z(phi): phase shift per unit torque impulse, relative to the coupling (peak advance 1)."""
    return _lobe(phase - advance_phase, kappa) - delay_ratio * _lobe(phase - delay_phase, kappa)


@njit(cache=True, error_model="numpy", inline="always")
def prc_of(phase: float, wc: WearerCoefficients) -> float:
    return prc(phase, wc.advance_phase, wc.delay_phase, wc.delay_ratio, wc.kappa)


@njit(cache=True, error_model="numpy", inline="always")
def stride_frequency_hz(wc: WearerCoefficients, g: float) -> float:
    """omega_i = 1 / (T0 exp(sigma g)) for the stride's standard normal sample g [1/s]."""
    return 1.0 / (wc.period_s * math.exp(wc.noise_cv * g))


@njit(cache=True, error_model="numpy", inline="always")
def phase_rate(phase: float, omega: float, tau_nm: float, wc: WearerCoefficients) -> float:
    """dphi/dt = omega_i + c Z(phi) tau_s [cycles/s], kept at or above 1 % of omega_i.

    The floor (an assumption: a torque can slow the gait, not walk it backwards) keeps the phase
    monotonic so heel strikes are well defined; the default coupling never reaches it with 10 Nm.
    """
    rate = omega + wc.coupling * prc_of(phase, wc) * tau_nm
    floor = 0.01 * omega
    return rate if rate > floor else floor


@njit(cache=True, error_model="numpy", inline="always")
def oscillator_substep(phase: float, rate: float, t_start_s: float, dt_s: float) -> tuple[float, bool, float]:
    """One explicit Euler step of the oscillator over [t_start, t_start + dt] with the phase rate at
    the sub-step's start (:func:`phase_rate` of the torque delivered then). Returns (new phase in
    [0, 1), whether a heel strike fell in this sub-step, its time [s], linear within the
    sub-step, nan without one)."""
    new = phase + rate * dt_s
    if new >= 1.0:
        return new - 1.0, True, t_start_s + (1.0 - phase) / rate
    return new, False, math.nan
