"""The nonparametric frequency response of the motor's velocity loop from step records
(Eqs. 3.1-3.3, coherence Eq. 3.10). Part of :mod:`jlo_ident.core.motor`, which re-exports it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

from ..errors import DataError
from .motor_steps import SEGMENTS_PER_RECORD, StepRecord
from .signals import require_length


# ---- nonparametric FRF (Eqs. 3.1-3.3, 3.10) -------------------------------------------------------
@dataclass(frozen=True)
class FrequencyResponse:
    frequency_hz: np.ndarray
    h: np.ndarray  # Eq. 3.1
    coherence: np.ndarray  # Eq. 3.10
    s_uu: np.ndarray
    s_yy: np.ndarray
    s_yu: np.ndarray
    sample_rate_hz: float
    segments: int


def estimate_frf(records: Sequence[StepRecord], segments_per_record: int = SEGMENTS_PER_RECORD
                 ) -> FrequencyResponse:
    """H = S_yu / S_uu with S_yu = (1/N) conj(F(u)) F(y) (Eqs. 3.1-3.3; the conjugate makes Eq. 3.2's
    product a cross spectrum), averaged over the Hann-windowed segments of all records (Sec. 3.1),
    and the coherence gamma^2 = |S_yu|^2 / (S_yy S_uu) (Eq. 3.10). Frequencies 0 < f <= fs/2.

    The spectra are scipy.signal's Welch estimates (``csd``/``welch``: non-overlapping periodic Hann
    segments, no detrending, the mean over segments), scaled back from a one-sided density to
    Eq. 3.2's (1/N)|F|^2 (they agree with Eq. 3.2 written out as an FFT loop to ~2e-15 of
    their peak, tests/test_scipy_equivalence.py). Each record gives its first
    ``segments_per_record`` segments of the shortest record's segment length."""
    if not records:
        raise DataError("no step records to estimate the frequency response from")
    fs = records[0].sample_rate_hz
    seg = min(r.command.size for r in records) // segments_per_record
    require_length("step record segment", seg, 16)
    win = signal.windows.hann(seg, sym=False)
    used = seg * segments_per_record
    kw: dict[str, Any] = dict(fs=fs, window=win, nperseg=seg, noverlap=0, detrend=False, scaling="density",
                              return_onesided=True, average="mean")
    s_uu = np.zeros(seg // 2 + 1)
    s_yy = np.zeros(seg // 2 + 1)
    s_yu = np.zeros(seg // 2 + 1, dtype=complex)
    for r in records:
        if r.sample_rate_hz != fs:
            raise DataError("step records have different sample rates")
        u, y = r.command[:used], r.velocity[:used]
        f, p_uu = signal.welch(u, **kw)
        s_uu += p_uu
        s_yy += signal.welch(y, **kw)[1]
        s_yu += signal.csd(u, y, **kw)[1]  # conj(F(u)) F(y), as Eq. 3.2 needs
    # density -> (1/N)|F|^2: times fs sum(w^2) / N, and the one-sided doubling undone (not at DC
    # and, for even N, not at Nyquist), averaged over the records
    scale = np.full(f.size, fs * float(np.sum(win * win)) / seg / len(records))
    scale[1:f.size - 1 if seg % 2 == 0 else f.size] *= 0.5
    s_uu *= scale
    s_yy *= scale
    s_yu *= scale
    count = len(records) * segments_per_record
    keep = f > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        h = s_yu / s_uu
        coh = np.abs(s_yu) ** 2 / (s_yy * s_uu)
    coh = np.where(np.isfinite(coh), np.clip(coh, 0.0, 1.0), 0.0)
    return FrequencyResponse(f[keep], h[keep], coh[keep], s_uu[keep], s_yy[keep], s_yu[keep], fs, count)

