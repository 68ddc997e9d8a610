"""The first-stride forecast prior (core/gait_prior.py): the template fit recovers a known stride
period, phase and offset from a short history, the forecast continues the walk, a template that does
not fit the wearer is not used, and the checked-in template is what the training walk gives."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from jlo_controller.core import gait_forecast as G
from jlo_controller.core import gait_prior as GP
from jlo_controller.core.preview import Preview, PreviewParams, wearer_forecast
from jlo_controller.experiments import gait_template
from jlo_model.gait import close_profile, winter_profile

DT = 1e-3
P_MIN, P_MAX = 500, 1600
FSIZE = (P_MIN, P_MAX, 300, 50.0, 1)  # preview's defaults at 1 kHz, no smoothing


def walk(profile_table: np.ndarray, period: float, phase0: float, offset: float, cycles: int) -> np.ndarray:
    """theta_e of a walk playing the tabulated template: phase0 at cycle 0, ``period`` cycles per stride."""
    return np.array([GP._at_phase(profile_table, phase0 + i / period) + offset for i in range(cycles)])


def history(theta: np.ndarray, size: int = P_MAX + 300 + 1) -> tuple[np.ndarray, int]:
    hist = np.zeros(size)
    n = 0
    for v in theta:
        n = G.push(hist, n, float(v))
    return hist, n


def test_the_fit_recovers_period_phase_and_offset_from_less_than_a_stride() -> None:
    table = GP.template_table(winter_profile())
    theta = walk(table, 1037.0, 0.42, math.radians(1.5), 700)  # 0.7 s: less than the 1.037 s stride
    hist, n = history(theta)
    period, phi0, off, rms = GP.fit(hist, n, table, P_MIN, P_MAX, 150)
    assert abs(period - 1037.0) <= 2.0
    d = (phi0 - (0.42 + 699 / 1037.0)) % 1.0  # the phase of the newest sample, on the circle
    assert min(d, 1.0 - d) < 3e-3
    assert abs(off - math.radians(1.5)) < math.radians(0.1)
    assert rms < math.radians(0.1)
    # the same numbers every time (a grid search: no randomness)
    assert GP.fit(hist, n, table, P_MIN, P_MAX, 150) == (period, phi0, off, rms)


def test_the_forecast_continues_the_walk_where_holding_does_not() -> None:
    table = GP.template_table(winter_profile())
    theta = walk(table, 1000.0, 0.1, 0.0, 650 + 250)
    hist, n = history(theta[:650])
    period, phi0, off, _ = GP.fit(hist, n, table, P_MIN, P_MAX, 150)
    got = GP.forecast(hist, n, table, period, phi0, off, 250, 50.0)
    truth = theta[650:]
    assert np.max(np.abs(got - truth)) < math.radians(0.3)
    held = np.full(250, theta[649])
    assert np.max(np.abs(held - truth)) > math.radians(5.0)  # what the forecast held before: degrees off


def test_preview_uses_the_prior_only_before_a_stride_and_only_when_it_fits() -> None:
    table = GP.template_table(winter_profile())
    pr = PreviewParams(forecast_prior="template", forecast_smoothing_s=0.0)
    prior = (table, 150, math.radians(2.0))
    theta = walk(table, 1000.0, 0.1, 0.0, 650 + 250)
    hist, n = history(theta[:650])
    f_prior, lag = wearer_forecast(pr, hist, n, FSIZE, 250, prior)
    f_none, _ = wearer_forecast(pr, hist, n, FSIZE, 250, None)
    assert lag == 0
    assert np.all(f_none == theta[649])  # no prior: held
    assert np.max(np.abs(f_prior - theta[650:])) < math.radians(0.3)
    # a wearer the template does not fit (another waveform, larger): held, as without a prior
    other = 2.0 * np.radians(10.0) * np.sin(2.0 * np.pi * np.arange(650) / 700.0 + 0.3)
    hist_o, n_o = history(other)
    f_o, _ = wearer_forecast(pr, hist_o, n_o, FSIZE, 250, prior)
    assert np.all(f_o == other[-1])
    # too short a history for the fit: held
    hist_s, n_s = history(theta[:100])
    f_s, _ = wearer_forecast(pr, hist_s, n_s, FSIZE, 250, prior)
    assert np.all(f_s == theta[99])
    # once a stride of history exists the periodic forecast takes over, prior or not
    long_theta = walk(table, 1000.0, 0.1, 0.0, 2500)
    hist_l, n_l = history(long_theta)
    f_l, lag_l = wearer_forecast(pr, hist_l, n_l, FSIZE, 250, prior)
    f_l0, _ = wearer_forecast(pr, hist_l, n_l, FSIZE, 250, None)
    assert lag_l == 1000
    assert np.array_equal(f_l, f_l0)


def test_a_template_of_another_gait_is_fitted_in_its_own_shape() -> None:
    """The fit takes the template as given: a wearer walking a scaled and shifted gait is matched with
    a residual (the gate's measure), not a perfect fit."""
    w = winter_profile()
    ph = np.linspace(0.0, 100.0, 101)
    shifted = close_profile(ph, 1.2 * w.angle_rad((ph / 100.0 - 0.03) % 1.0) + np.radians(2.0))
    theta = walk(GP.template_table(shifted), 1000.0, 0.1, 0.0, 700)
    hist, n = history(theta)
    *_, rms = GP.fit(hist, n, GP.template_table(w), P_MIN, P_MAX, 150)
    assert math.radians(0.2) < rms < math.radians(3.0)


def test_the_checked_in_template_is_the_training_walks_stride_average() -> None:
    deg, text = gait_template.learn("tuning")
    assert GP.TRAINING_TEMPLATE.read_text() == text
    assert deg.shape == (100,)
    # the training walk's stride (1.1 s) found from the measured angle alone
    assert "stride period found 1100 cycles" in text


def test_a_preview_with_a_bad_template_file_fails_at_construction(tmp_path: object) -> None:
    from pathlib import Path

    bad = Path(str(tmp_path)) / "bad.csv"
    bad.write_text("phase_percent,angle_deg\n0,1\n")
    with pytest.raises(Exception, match="at least 4"):
        Preview(dataclasses.replace(PreviewParams(), forecast_prior="template", forecast_prior_csv=str(bad)))


def test_the_template_file_is_tabulated_on_the_spline_a_gait_csv_gives() -> None:
    """The controller tabulates the CSV without scipy; the curve is jlo_model's periodic spline of the rows."""
    from jlo_model.gait import load_csv_profile

    got = GP.load_template()
    spline = GP.template_table(load_csv_profile(GP.TRAINING_TEMPLATE))
    assert np.max(np.abs(got - spline)) < 1e-12
    # a coarser template (Winter's 5 % rows) too, where the interpolation matters
    w = winter_profile()
    ph = np.arange(0.0, 100.0, 5.0)
    coarse = GP.samples_table(ph, w.angle_rad(ph / 100.0))
    assert np.max(np.abs(coarse - GP.template_table(close_profile(ph, w.angle_rad(ph / 100.0))))) < 1e-12
