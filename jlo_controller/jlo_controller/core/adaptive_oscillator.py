"""Adaptive-oscillator gait-phase estimation (pure, no rclpy): an option of the
phase estimator (``method: adaptive_oscillator``), compared with its push-off event method.

A pool of adaptive frequency oscillators (Righetti, Buchli & Ijspeert 2006, Physica D
216:269-281, "Dynamic Hebbian learning in adaptive frequency oscillators") learns the frequency
and the Fourier waveform of the ankle angle theta_e online, in the form Ronsse et al. used for
gait assistance (Ronsse et al. 2011, Med. Biol. Eng. Comput. 49:1173-1185, "Oscillator-based
assistance of cyclical movements: model-based and model-free approaches"; Ronsse et al. 2011,
IEEE TBME 58(4):1001-1012):

    theta_hat = alpha_0 + sum_i alpha_i sin(phi_i),   F = theta_e - theta_hat
    dphi_i/dt  = i omega + nu_phi F / S cos(phi_i)       (i = 1..M harmonics)
    domega/dt  = nu_omega F / S cos(phi_1)
    dalpha_0/dt = eta F,   dalpha_i/dt = eta F sin(phi_i),  S = sum_j |alpha_j| (at least 1e-3)

(the division by S, Ronsse's normalisation, makes the phase and frequency gains independent of
the signal's amplitude). Explicit Euler per sample with the sample interval. phi_1 locks to the
fundamental of theta_e: alpha_1 sin(phi_1) = A sin(2 pi p + c), p the gait phase, c the phase of
the fundamental of the gait template (Winter's profile, the same ASSUMPTION as the event
method's template; on a person: of a calibration walk). So the gait phase estimate is
p = phi_1 / 2 pi - c / 2 pi (mod 1), the stride period 2 pi / omega, the stride index the count of
wraps of p since the start. Output NaN for the first ``ao_warmup_strides`` initial stride
periods (the oscillator converging). ASSUMPTIONS: the gains and the number of harmonics (chosen
on simulated walking, docs/controllers.md; not from the papers, which tune them per use).
Every number here beyond the cited equations is an assumption.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MAX_HARMONICS = 12

# parameter vector entries (offsets from the estimator's AO block start, see phase_estimator.E_AO)
A_HARMONICS = 0
A_NU_PHI = 1
A_NU_OMEGA = 2
A_ETA = 3
A_OFFSET = 4  # c / 2 pi of the template's fundamental [cycles]
A_WARMUP = 5  # seconds without output
A_INITIAL_PERIOD = 6
N_A = 7

# state entries (offsets from the estimator's AO state block start)
B_OMEGA = 0  # [rad/s]
B_T_START = 1  # time of the first sample [s] (nan before)
B_T_PREV = 2
B_STRIDE = 3  # wraps of the phase estimate since the start
B_LAST = 4  # previous phase estimate (nan before the first)
B_PHI = 5  # MAX_HARMONICS phases [rad]
B_ALPHA = B_PHI + MAX_HARMONICS  # MAX_HARMONICS + 1 amplitudes [rad]
N_B = B_ALPHA + MAX_HARMONICS + 1


def template_offset(breaks: np.ndarray, coefs: np.ndarray, samples: int = 2000) -> float:
    """c / 2 pi: the phase of the template's fundamental as ``A sin(2 pi p + c)`` [cycles]."""
    from jlo_model.gait import eval_profile

    ph = np.arange(samples) / samples
    th = np.array([eval_profile(breaks, coefs, float(p), 0) for p in ph])
    c1 = np.mean(th * np.exp(-2j * np.pi * ph))  # theta ~ 2|c1| cos(2 pi p + arg c1)
    return float(((np.angle(c1) + 0.5 * np.pi) / (2.0 * np.pi)) % 1.0)


@njit(cache=True)
def ao_reset(p: np.ndarray, a0: int, s: np.ndarray, b0: int) -> None:
    for j in range(N_B):
        s[b0 + j] = 0.0
    s[b0 + B_OMEGA] = 2.0 * math.pi / p[a0 + A_INITIAL_PERIOD]
    s[b0 + B_T_START] = math.nan
    s[b0 + B_T_PREV] = math.nan
    s[b0 + B_LAST] = math.nan


@njit(cache=True)
def ao_step(t: float, theta: float, p: np.ndarray, a0: int, s: np.ndarray, b0: int, out: np.ndarray) -> None:
    """One sample: theta_e at time t in, ``out[:] = (phase, stride, period)`` (NaN while warming up)."""
    m = int(p[a0 + A_HARMONICS])
    if math.isnan(s[b0 + B_T_START]):
        s[b0 + B_T_START] = t
    dt = t - s[b0 + B_T_PREV] if math.isfinite(s[b0 + B_T_PREV]) else 0.0
    s[b0 + B_T_PREV] = t
    omega = s[b0 + B_OMEGA]
    if dt > 0.0 and math.isfinite(theta):
        est = s[b0 + B_ALPHA]
        total = abs(s[b0 + B_ALPHA])
        for i in range(m):
            est += s[b0 + B_ALPHA + 1 + i] * math.sin(s[b0 + B_PHI + i])
            total += abs(s[b0 + B_ALPHA + 1 + i])
        if total < 1e-3:
            total = 1e-3
        f = theta - est
        g = f / total
        eta = p[a0 + A_ETA]
        nu_phi = p[a0 + A_NU_PHI]
        d_omega = p[a0 + A_NU_OMEGA] * g * math.cos(s[b0 + B_PHI])
        s[b0 + B_ALPHA] += dt * eta * f
        for i in range(m):
            phi = s[b0 + B_PHI + i]
            s[b0 + B_ALPHA + 1 + i] += dt * eta * f * math.sin(phi)
            phi += dt * ((i + 1) * omega + nu_phi * g * math.cos(phi))
            s[b0 + B_PHI + i] = phi - 2.0 * math.pi * math.floor(phi / (2.0 * math.pi))
        omega += dt * d_omega
        if omega < 0.1 * s[b0 + B_OMEGA]:  # never let the frequency collapse (belt and braces)
            omega = 0.1 * s[b0 + B_OMEGA]
        s[b0 + B_OMEGA] = omega
    ph = s[b0 + B_PHI] / (2.0 * math.pi) - p[a0 + A_OFFSET]
    ph -= math.floor(ph)
    last = s[b0 + B_LAST]
    if math.isfinite(last) and ph < last - 0.5:
        s[b0 + B_STRIDE] += 1.0
    s[b0 + B_LAST] = ph
    if t - s[b0 + B_T_START] < p[a0 + A_WARMUP]:
        out[0] = math.nan
        out[1] = math.nan
        out[2] = math.nan
        return
    out[0] = ph
    out[1] = s[b0 + B_STRIDE]
    out[2] = 2.0 * math.pi / omega
