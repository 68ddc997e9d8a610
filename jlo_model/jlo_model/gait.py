"""Ankle-angle playback over the gait cycle.

The wearer drives the ankle, so theta_e(t) is prescribed (Sec. 5.2 plays back measured angles).
The default profile is the normative sagittal ankle angle of Winter, *Biomechanics and Motor
Control of Human Movement*, Table A.4 (positive = dorsiflexion), at 0, 5, ..., 100 % gait cycle.
Its 0 % and 100 % samples differ by 1.4 deg (the table averages strides that do not close), so we
remove that drift with a linear ramp over the cycle and interpolate with a periodic cubic spline:
theta_e, its velocity and acceleration are then continuous across heel strike.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from .errors import GaitProfileError

# Winter, Table A.4, ankle angle [deg] at 0, 5, ..., 100 % of the gait cycle.
WINTER_ANKLE_DEG = (
    -0.4, -7.0, -6.1, -1.4, 1.9, 4.0, 5.2, 6.7, 6.8, 6.5, 2.2, -8.0,
    -19.0, -18.5, -11.2, -5.5, -2.4, -1.2, 0.2, 1.7, -1.8,
)
WINTER_PHASE_PERCENT = tuple(float(5 * i) for i in range(21))


@dataclass(frozen=True)
class GaitProfile:
    """A closed, periodic ankle-angle profile: breakpoints [0, 1] and cubic coefficients.

    ``coefficients[i] = (c3, c2, c1, c0)`` on ``[breaks[i], breaks[i+1])`` in powers of
    (phase - breaks[i]); angles in rad, phase as a fraction of the cycle.
    """

    breaks: np.ndarray
    coefficients: np.ndarray
    locked: bool = False

    def angle_rad(self, phase: np.ndarray | float) -> np.ndarray:
        ph = np.asarray(phase, dtype=float)
        out = np.empty(ph.shape)
        flat = out.reshape(-1)
        for i, p in enumerate(ph.reshape(-1)):
            flat[i] = eval_profile(self.breaks, self.coefficients, float(p), 0)
        return out


def check_samples(phase_percent: np.ndarray, angle_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(phase in [0, 1], angle [rad]) of one gait cycle's samples, or GaitProfileError saying what is wrong:
    at least 4 samples, finite, the phase increasing strictly within 0..100 %."""
    phase = np.asarray(phase_percent, dtype=float) / 100.0
    angle = np.asarray(angle_rad, dtype=float)
    if phase.ndim != 1 or phase.shape != angle.shape or phase.size < 4:
        raise GaitProfileError(f"a gait profile needs at least 4 (phase, angle) samples, got {phase.size}")
    if not (np.all(np.isfinite(phase)) and np.all(np.isfinite(angle))):
        raise GaitProfileError("a gait profile contains NaN or inf")
    if np.any(np.diff(phase) <= 0.0):
        raise GaitProfileError("gait phase must increase strictly from row to row")
    if phase[0] < 0.0 or phase[-1] > 1.0:
        raise GaitProfileError(
            f"gait phase must lie in 0..100 %, got {100 * phase[0]:g}..{100 * phase[-1]:g} %")
    return phase, angle


def close_profile(phase_percent: np.ndarray, angle_rad: np.ndarray) -> GaitProfile:
    """Close a sampled profile into a periodic one (linear drift removal + periodic spline).

    Samples that do not cover 0 and 100 % are wrapped around (the missing end gets the value
    linearly interpolated across the cycle boundary). The remaining mismatch between the 0 % and
    100 % samples (1.4 deg for Winter's table) is removed with a linear ramp
    ``angle - (angle_100 - angle_0) * phase``, so the 0 % sample is kept and sample i moves by
    ``-drift * phase_i``. A periodic cubic spline then makes theta_e, its velocity and its
    acceleration continuous across heel strike.
    """
    phase, angle = check_samples(phase_percent, angle_rad)
    if phase[0] != 0.0 or phase[-1] != 1.0:
        # Wrap the samples around so the spline covers [0, 1].
        first, last = (phase[0], angle[0]), (phase[-1], angle[-1])
        gap = first[0] + 1.0 - last[0]
        edge = last[1] + (first[1] - last[1]) * (1.0 - last[0]) / gap
        if phase[0] != 0.0:
            phase, angle = np.r_[0.0, phase], np.r_[edge, angle]
        if phase[-1] != 1.0:
            phase, angle = np.r_[phase, 1.0], np.r_[angle, edge]
    # imported here, not with the module: every process imports jlo_model, few close a profile
    from scipy.interpolate import CubicSpline

    drift = angle[-1] - angle[0]
    closed = angle - drift * phase
    spline = CubicSpline(phase, closed, bc_type="periodic")
    coefficients = np.ascontiguousarray(spline.c.T)  # (n_intervals, 4), highest power first
    return GaitProfile(np.ascontiguousarray(phase), coefficients)


def winter_profile() -> GaitProfile:
    return close_profile(np.array(WINTER_PHASE_PERCENT), np.radians(np.array(WINTER_ANKLE_DEG)))


def locked_profile() -> GaitProfile:
    return GaitProfile(np.array([0.0, 1.0]), np.zeros((1, 4)), locked=True)


def read_csv_samples(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(phase [%], angle [deg]) of a ``phase_percent,angle_deg`` file's rows, as they are.

    Blank lines and lines starting with ``#`` are skipped; the first other line may be a header
    (it is skipped when it is not numeric). Phase in percent of the gait cycle (0 = heel strike),
    angle in degrees, positive = dorsiflexion (as Winter's Table A.4). Extra columns are ignored.
    Every problem raises ``GaitProfileError`` naming the file (and the line).
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise GaitProfileError(f"cannot read gait profile {p}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise GaitProfileError(f"gait profile {p} is not a text (CSV) file") from None
    rows: list[tuple[float, float]] = []
    seen_first = False
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].strip().startswith("#"):
            continue
        first, seen_first = not seen_first, True
        try:
            rows.append((float(row[0]), float(row[1])))
        except (ValueError, IndexError):
            if first:
                continue  # header line
            raise GaitProfileError(
                f"{p}:{lineno}: expected 'phase_percent,angle_deg', got {','.join(row)!r}") from None
    if not rows:
        raise GaitProfileError(f"{p}: no data rows (expected 'phase_percent,angle_deg' lines)")
    data = np.array(rows)
    return data[:, 0], data[:, 1]


def load_csv_profile(path: str | Path) -> GaitProfile:
    """Read a user's own profile (:func:`read_csv_samples`) into a closed profile, exactly like the
    default one (``close_profile``). Every problem raises ``GaitProfileError`` naming the file."""
    phase_percent, angle_deg = read_csv_samples(path)
    try:
        return close_profile(phase_percent, np.radians(angle_deg))
    except GaitProfileError as exc:
        raise GaitProfileError(f"{Path(path)}: {exc}") from None


@njit(cache=True, error_model="numpy", inline="always")
def _interval(breaks: np.ndarray, n_intervals: int, phase: float) -> int:
    """Index i with breaks[i] <= phase < breaks[i+1], clamped to the profile."""
    i = int(np.searchsorted(breaks, phase, side="right")) - 1
    if i < 0:
        return 0
    if i >= n_intervals:
        return n_intervals - 1
    return i


@njit(cache=True, error_model="numpy")
def eval_profile(breaks: np.ndarray, coefficients: np.ndarray, phase: float, derivative: int) -> float:
    """Angle (0), d/dphase (1) or d2/dphase2 (2) of the profile at ``phase`` in [0, 1)."""
    i = _interval(breaks, coefficients.shape[0], phase)
    h = phase - breaks[i]
    c3 = coefficients[i, 0]
    c2 = coefficients[i, 1]
    c1 = coefficients[i, 2]
    c0 = coefficients[i, 3]
    if derivative == 0:
        return ((c3 * h + c2) * h + c1) * h + c0
    if derivative == 1:
        return (3.0 * c3 * h + 2.0 * c2) * h + c1
    return 6.0 * c3 * h + 2.0 * c2


@njit(cache=True, error_model="numpy", inline="always")
def eval_profile_all(breaks: np.ndarray, coefficients: np.ndarray, phase: float) -> tuple[float, float, float]:
    """(angle, d/dphase, d2/dphase2) with one interval search; same arithmetic as ``eval_profile``."""
    i = _interval(breaks, coefficients.shape[0], phase)
    h = phase - breaks[i]
    c3 = coefficients[i, 0]
    c2 = coefficients[i, 1]
    c1 = coefficients[i, 2]
    c0 = coefficients[i, 3]
    return (((c3 * h + c2) * h + c1) * h + c0, (3.0 * c3 * h + 2.0 * c2) * h + c1, 6.0 * c3 * h + 2.0 * c2)


@njit(cache=True, error_model="numpy", inline="always")
def gait_phase(t_s: float, stride_period_s: float, phase_offset: float) -> float:
    """Gait phase in [0, 1) at time t (0 = heel strike)."""
    x = t_s / stride_period_s + phase_offset
    return x - math.floor(x)


@njit(cache=True, error_model="numpy")
def stride_index(t_s: float, stride_period_s: float, phase_offset: float) -> int:
    return int(math.floor(t_s / stride_period_s + phase_offset))


def profile_for(mode: str, csv_path: str = "") -> GaitProfile:
    if mode == "locked":
        return locked_profile()
    if mode == "csv":
        return load_csv_profile(csv_path)
    return winter_profile()  # normative, and entraining (the same profile at the oscillator's phase)
