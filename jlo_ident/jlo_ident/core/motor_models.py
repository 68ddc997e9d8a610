"""The parametric models of the motor's velocity loop (Eqs. 3.4, 3.5), their ZOH discretization
and responses. Part of :mod:`jlo_ident.core.motor`, which re-exports every name."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal


# ---- parametric models (Eqs. 3.4, 3.5) -------------------------------------------------------------
def second_order_tf(omega_n: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3.4: (s + omega_n^2) / (s^2 + 2 zeta omega_n s + omega_n^2)."""
    a0 = omega_n * omega_n
    return np.array([1.0, a0]), np.array([1.0, 2.0 * zeta * omega_n, a0])


def third_order_tf(omega_n: float, zeta: float, pole: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3.5 in the plant's unit-DC reading (``jlo_sim.core.plant.transfer_function``):
    (s^2 + p s + p omega_n^2) / ((s + p)(s^2 + 2 zeta omega_n s + omega_n^2))."""
    a0 = omega_n * omega_n
    return (np.array([1.0, pole, pole * a0]),
            np.polymul([1.0, pole], [1.0, 2.0 * zeta * omega_n, a0]))


def _zoh_state_space(num: np.ndarray, den: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, C) of the exact ZOH discretization of the strictly proper num/den (controllable
    canonical form), by scipy.signal.cont2discrete (the matrix exponential of [[A, B], [0, 0]] dt;
    bit for bit a hand-written expm of that matrix, tests/test_scipy_equivalence.py)."""
    den = np.asarray(den, dtype=float)
    num = np.asarray(num, dtype=float) / den[0]
    den = den / den[0]
    n = den.size - 1
    a = np.zeros((n, n))
    a[0, :] = -den[1:]
    a[1:, : n - 1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0  # B = e_1
    c = np.zeros(n)
    c[n - num.size:] = num
    ad, bd, _c, _d, _dt = signal.cont2discrete((a, b, c[None, :], np.zeros((1, 1))), dt, method="zoh")
    return ad, bd[:, 0], c


def zoh_tf(num: np.ndarray, den: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) in z^-1 of the ZOH discretization (one-sample delay included)."""
    ad, bd, c = _zoh_state_space(num, den, dt)
    dend = np.poly(ad)
    # C adj(zI - Ad) Bd by Leverrier's recursion: numerator coefficients of z^(n-1) .. z^0
    n = ad.shape[0]
    numd = np.zeros(n + 1)
    m = np.eye(n)
    for k in range(1, n + 1):
        numd[k] = c @ m @ bd
        m = ad @ m + dend[k] * np.eye(n)
    return numd, dend


def model_response(num: np.ndarray, den: np.ndarray, frequency_hz: np.ndarray, sample_rate_hz: float,
                   domain: str = "zoh") -> np.ndarray:
    """Frequency response of num/den: continuous H(j 2 pi f) or its ZOH discretization at fs,
    C (z I - Ad)^-1 Bd at z = exp(j 2 pi f / fs)."""
    f = np.asarray(frequency_hz, dtype=float)
    if domain == "continuous":
        s = 2j * math.pi * f
        return np.polyval(num, s) / np.polyval(den, s)
    if domain != "zoh":
        raise ValueError(f"unknown model domain {domain!r} (zoh or continuous)")
    numd, dend = zoh_tf(num, den, 1.0 / sample_rate_hz)
    z = np.exp(2j * math.pi * f / sample_rate_hz)
    return np.polyval(numd, z) / np.polyval(dend, z)


def step_response(num: np.ndarray, den: np.ndarray, command: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """Linear response to a command held over each cycle (ZOH), sampled like the bag's states
    (output k is the state stamped k, which the commands before k produced)."""
    numd, dend = zoh_tf(num, den, 1.0 / sample_rate_hz)
    return signal.lfilter(numd, dend, np.asarray(command, dtype=float))


def peak_linear_acceleration(num: np.ndarray, den: np.ndarray, level: float, duration_s: float,
                             dt: float = 1e-5) -> float:
    """Largest |acceleration| of the linear step response (what the limit would clip): the exact
    step response on a 10 us grid, differentiated."""
    y = step_response(num, den, np.ones(int(duration_s / dt) + 1), 1.0 / dt)
    return float(np.max(np.abs(np.diff(y)))) / dt * abs(level)
