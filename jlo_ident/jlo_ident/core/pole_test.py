"""Is the 3rd pole of Eq. 3.5 in the data? Model selection between Eqs. 3.4 and 3.5.

The thesis fits both models and compares their Eq. 3.9 costs V by eye (Sec. 3.2). A 3-parameter
fit always reaches a cost at most that of the 2-parameter one, so a lower V alone proves nothing:
on noisy 4 kHz data of a 2nd-order plant the 3rd pole landed at 15-90 krad/s, above the Nyquist
frequency, and was written to the parameter file. Here the pole is kept only when an F-test for
nested least-squares models on Eq. 3.9's cost supports it (:func:`third_pole_test`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # motor.py imports this module: types only, no import cycle at run time
    from .motor import FrequencyResponse, TfFit

DEGENERATE_POLE_RATIO = 100.0  # a 3rd pole this far above omega_n is not in the data


THIRD_POLE_ALPHA = 0.01  # significance level of the F-test (ASSUMPTION: the thesis compares V by eye)
HANN_ENBW_BINS = 1.5  # equivalent noise bandwidth of the Hann window: neighbouring bins are correlated


@dataclass(frozen=True)
class PoleTest:
    """F-test of Eq. 3.5 (3 parameters) against Eq. 3.4 (2 parameters) on Eq. 3.9's cost."""

    keep: bool
    f_statistic: float
    f_critical: float
    dof: float  # residual degrees of freedom of the 3rd-order fit
    effective_points: float
    reason: str


def effective_residuals(frf: FrequencyResponse) -> float:
    """Independent residuals behind Eq. 3.9's V: the weights w = gamma^2 / sqrt(f) concentrate the
    cost on a few low-frequency bins, so the count is Kish's effective size of the squared
    weights, (sum w^2)^2 / sum w^4, times 2 (real and imaginary part of ln(Hf/Ht)), divided by
    the Hann window's equivalent noise bandwidth (1.5 bins; ASSUMPTION: adjacent bins of a Hann-
    windowed segment are correlated, every 1.5th is taken as independent)."""
    w2 = (frf.coherence / np.sqrt(frf.frequency_hz)) ** 2
    s4 = float(np.sum(w2 * w2))
    if s4 <= 0.0:
        return 0.0
    return 2.0 * float(np.sum(w2)) ** 2 / s4 / HANN_ENBW_BINS


def third_pole_test(frf: FrequencyResponse, second: TfFit, third: TfFit, alpha: float = THIRD_POLE_ALPHA
                    ) -> PoleTest:
    """Keep Eq. 3.5's 3rd pole only when it lowers Eq. 3.9's cost significantly.

    Nested least-squares models: F = (V_2 - V_3) / (V_3 / nu), nu = n_eff - 3, compared with the
    F(1, nu) quantile at 1 - ``alpha``; n_eff from :func:`effective_residuals`. V_2 and V_3 are
    the costs of Eq. 3.9 of the two fits (Eqs. 3.4, 3.5). A pole at the optimizer's upper bound
    or more than DEGENERATE_POLE_RATIO omega_n away, or a 3rd-order fit that failed, is not kept
    either.
    """
    from scipy import stats

    n_eff = effective_residuals(frf)
    nu = n_eff - 3.0
    v2, v3 = float(second.cost), float(third.cost)
    if nu < 1.0:
        return PoleTest(False, math.nan, math.nan, nu, n_eff,
                        f"too few independent FRF points ({n_eff:.3g}) to test a 3rd parameter")
    crit = float(stats.f.ppf(1.0 - alpha, 1, nu))
    f_stat = (v2 - v3) / (v3 / nu) if v3 > 0.0 else (math.inf if v2 > 0.0 else 0.0)
    test = (f"F-test on Eq. 3.9's cost: V_2 = {v2:.4g}, V_3 = {v3:.4g}, F = {f_stat:.3g} against "
            f"F(1, {nu:.1f}) at {1 - alpha:g} = {crit:.3g} ({n_eff:.1f} independent residuals)")
    if not third.success:
        return PoleTest(False, f_stat, crit, nu, n_eff, f"the 3rd-order fit failed ({third.message}); {test}")
    assert third.pole is not None
    if third.pole_at_bound or third.pole > DEGENERATE_POLE_RATIO * third.omega_n:
        where = "its optimizer bound" if third.pole_at_bound else f"beyond {DEGENERATE_POLE_RATIO:g} omega_n"
        return PoleTest(False, f_stat, crit, nu, n_eff,
                        f"p = {third.pole:.4g} rad/s ran to {where}: the data show no 3rd pole; {test}")
    if not f_stat > crit:
        return PoleTest(False, f_stat, crit, nu, n_eff, f"the 3rd pole does not lower the cost significantly: {test}")
    return PoleTest(True, f_stat, crit, nu, n_eff, f"the 3rd pole lowers the cost significantly: {test}")
