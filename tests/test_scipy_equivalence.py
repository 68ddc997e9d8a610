"""The FRF estimate (scipy.signal.csd/welch) and the ZOH discretizations
(scipy.signal.cont2discrete) agree with direct hand-written implementations of the equations, kept
here as the reference (Eqs. 3.1-3.3, 3.10 and the augmented matrix exponential)."""

from __future__ import annotations

import numpy as np
from jlo_ident.core import motor
from jlo_model.params import PlantParams
from jlo_sim.core import plant as plant_mod
from scipy import signal
from scipy.linalg import expm


def _reference_frf(records, segments_per_record):
    """The estimate written out by hand: S_yu = (1/N) conj(F(u)) F(y) per Hann segment, averaged."""
    fs = records[0].sample_rate_hz
    seg = min(r.command.size for r in records) // segments_per_record
    win = signal.windows.hann(seg, sym=False)
    s_uu, s_yy, s_yu = np.zeros(seg // 2 + 1), np.zeros(seg // 2 + 1), np.zeros(seg // 2 + 1, dtype=complex)
    count = 0
    for r in records:
        for k in range(segments_per_record):
            sl = slice(k * seg, (k + 1) * seg)
            fu, fy = np.fft.rfft(win * r.command[sl]), np.fft.rfft(win * r.velocity[sl])
            s_uu += np.abs(fu) ** 2 / seg
            s_yy += np.abs(fy) ** 2 / seg
            s_yu += np.conj(fu) * fy / seg
            count += 1
    s_uu, s_yy, s_yu = s_uu / count, s_yy / count, s_yu / count
    f = np.fft.rfftfreq(seg, 1.0 / fs)
    keep = f > 0
    h = s_yu / s_uu
    coh = np.clip(np.abs(s_yu) ** 2 / (s_yy * s_uu), 0.0, 1.0)
    return f[keep], h[keep], coh[keep], s_uu[keep], s_yy[keep], s_yu[keep]


def _records(seed: int, lengths: list[int]):
    rng = np.random.default_rng(seed)
    num, den = motor.zoh_tf(*motor.second_order_tf(600.0, 0.5), 1e-3)
    out = []
    for n in lengths:
        u = np.repeat(rng.normal(size=n // 40 + 1), 40)[:n]  # step-rich like the velocity steps
        y = signal.lfilter(num, den, u) + 1e-3 * rng.normal(size=n)
        out.append(motor.StepRecord(1.0, n // 3, 0, u, y, 1000.0))
    return out


def test_frf_from_scipy_csd_welch_agrees_with_the_hand_written_estimate():
    for lengths in ([3000, 3000, 3000], [3001, 3017, 3100, 2999]):  # odd/even segments, unequal records
        recs = _records(len(lengths), lengths)
        new = motor.estimate_frf(recs)
        f, h, coh, s_uu, s_yy, s_yu = _reference_frf(recs, motor.SEGMENTS_PER_RECORD)
        np.testing.assert_array_equal(new.frequency_hz, f)
        for got, ref in ((new.s_uu, s_uu), (new.s_yy, s_yy), (new.s_yu, s_yu)):
            assert np.max(np.abs(got - ref)) <= 1e-14 * np.max(np.abs(ref))  # measured: ~2e-15
        good = coh > 0.5  # where the fit looks (Eq. 3.9 weights by coherence)
        assert good.sum() > 0.3 * good.size
        assert np.max(np.abs(new.h[good] - h[good])) <= 1e-14 * np.max(np.abs(h))  # measured: ~3e-15
        # the coherence is a ratio of spectra: FFT rounding relative to a bin's own (small) size shows
        assert np.max(np.abs(new.coherence[good] - coh[good])) <= 5e-13  # measured: ~1e-13
        assert np.max(np.abs(new.coherence - coh)) <= 1e-12  # near-empty bins: a ratio of tiny spectra
        assert new.segments == len(lengths) * motor.SEGMENTS_PER_RECORD


def _reference_discretize(a, b, dt):
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a
    m[:n, n] = b
    e = expm(m * dt)
    return e[:n, :n], e[:n, n]


def test_zoh_via_cont2discrete_equals_the_matrix_exponential_bit_for_bit():
    p = PlantParams()
    a, b = plant_mod.state_space(p)  # the plant's motor model, as the kernel data are built
    dt = 1.0 / p.physics_rate_hz
    ad, bd = plant_mod.discretize(a, b, dt)
    ad0, bd0 = _reference_discretize(a, b, dt)
    np.testing.assert_array_equal(ad, ad0)
    np.testing.assert_array_equal(bd, bd0)
    # and what scipy.signal.cont2discrete's zoh gives (the plant computes the exponential itself,
    # so that importing it does not import scipy.signal)
    n = a.shape[0]
    ad1, bd1, *_ = signal.cont2discrete((a, b.reshape(n, 1), np.zeros((1, n)), np.zeros((1, 1))), dt, method="zoh")
    np.testing.assert_array_equal(ad, ad1)
    np.testing.assert_array_equal(bd, bd1[:, 0])
    # the identification's ZOH model of Eq. 3.5 (controllable canonical form)
    num, den = motor.third_order_tf(632.0, 0.53, 2000.0)
    ad, bd, c = motor._zoh_state_space(num, den, 1e-3)
    n = den.size - 1
    acc = np.zeros((n, n))
    acc[0, :] = -den[1:] / den[0]
    acc[1:, :-1] = np.eye(n - 1)
    ad0, bd0 = _reference_discretize(acc, np.eye(n)[0], 1e-3)
    np.testing.assert_array_equal(ad, ad0)
    np.testing.assert_array_equal(bd, bd0)
