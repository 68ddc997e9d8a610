"""Motor closed-loop identification (Chapter 3) against analytic answers and the plant core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_ident.core import excitation as ex
from jlo_ident.core import motor as M
from jlo_ident.errors import DataError
from jlo_ident.offline import simulate_run
from scipy import signal

# A plant that is not the default one (the defaults are a1 = 666.9, a0 = 3.993e5, 24678 rad/s^2).
A1, A0, ACC = 800.0, 3.0e5, 20000.0
WN, ZETA = math.sqrt(A0), A1 / (2 * math.sqrt(A0))
PLANT = {"motor": {"tf_a1_per_s": A1, "tf_a0_per_s2": A0, "acceleration_limit_rad_s2": ACC}}


@pytest.fixture(scope="module")
def steps_run():
    return simulate_run(ex.motor_steps(), PLANT)


def test_eq37_uses_pi_squared():
    # standard 2nd-order relation M = exp(-pi zeta / sqrt(1 - zeta^2)), inverted
    for zeta in (0.2, 0.5, 0.69, 0.9):
        overshoot = math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
        assert M.damping_from_overshoot(overshoot) == pytest.approx(zeta, rel=1e-12)
    # the thesis's 18.3 % (Sec. 3.2): 0.691 with the misprinted "+ pi", 0.475 with pi^2
    assert M.damping_from_overshoot(0.183) == pytest.approx(0.4757, abs=1e-3)
    assert M.damping_from_overshoot(0.0) == 1.0


def test_initial_guess_from_an_analytic_step_response():
    wn, zeta = 500.0, 0.4
    fs = 20000.0
    t = np.arange(int(0.2 * fs)) / fs
    _, y = signal.step(([wn * wn], [1.0, 2 * zeta * wn, wn * wn]), T=t)
    n = t.size
    cmd = np.concatenate((np.zeros(n // 2), np.ones(n), np.zeros(3 * n - n // 2 - n)))
    vel = np.concatenate((np.zeros(n // 2), y, y[-1] * np.exp(-np.arange(3 * n - n // 2 - n) * 0.0)))
    rec = M.StepRecord(1.0, n, n // 2, cmd, vel, fs)
    m = M.step_metrics(rec)
    assert m.overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-3)  # Eq. 3.6
    g_wn, g_zeta = M.initial_guess(m)  # Eqs. 3.7, 3.8
    assert g_zeta == pytest.approx(zeta, rel=1e-3)
    assert g_wn == pytest.approx(wn, rel=2e-3)


def test_frf_of_the_plant_matches_the_zoh_model(steps_run):
    recs = M.extract_step_records(steps_run.command, steps_run.dtheta_m, 1000.0)
    lin = [r for r in recs if r.level_rad_s < 60.0]
    frf = M.estimate_frf(lin)  # Eqs. 3.1-3.3, 3 Hann segments per record
    assert frf.segments == 3 * len(lin)
    assert frf.frequency_hz[0] == pytest.approx(5.0)  # 200-sample segments at 1 kHz
    h = M.model_response(*M.second_order_tf(WN, ZETA), frf.frequency_hz, 1000.0, "zoh")
    assert np.all(frf.coherence > 0.99)  # noise-free and linear
    # the Hann windows on transient records leave a small leakage error (largest at 5-10 Hz)
    assert np.max(np.abs(frf.h / h - 1.0)) < 0.06
    assert np.median(np.abs(frf.h / h - 1.0)) < 0.01


def test_motor_parameters_are_recovered(steps_run):
    ident = M.identify_motor(steps_run.command, steps_run.dtheta_m, 1000.0)
    assert ident.acceleration.value_rad_s2 == pytest.approx(ACC, rel=0.02)  # brief: within 2 %
    assert ident.second.omega_n == pytest.approx(WN, rel=0.05)  # brief: within 5 %
    assert ident.second.zeta == pytest.approx(ZETA, rel=0.05)
    # what it achieves on noise-free data (documented in docs/identification.md)
    assert ident.second.omega_n == pytest.approx(WN, rel=0.005)
    assert ident.second.zeta == pytest.approx(ZETA, rel=0.01)
    # only steps below the acceleration limit enter the FRF (Sec. 3.2)
    assert max(ident.linear_levels_rad_s) < min(ident.acceleration.plateau_levels_rad_s)
    for level in ident.linear_levels_rad_s:
        peak = M.peak_linear_acceleration(*M.second_order_tf(WN, ZETA), level, 0.2)
        assert peak < ACC
    names = [r.name for r in ident.results]
    assert names == ["motor.acceleration_limit", "motor.second_order", "motor.third_order"]
    second = ident.results[1]
    assert second.params["tf_a1_per_s"] == pytest.approx(A1, rel=0.01)
    assert second.params["tf_a0_per_s2"] == pytest.approx(A0, rel=0.01)
    assert second.fit_error is not None and second.fit_error < 1e-4  # Eq. 3.9's V
    # the plant is 2nd order: the 3rd pole runs away and is not kept
    assert ident.results[2].rejected and "no 3rd pole" in ident.results[2].rejected


def test_third_order_plant():
    pole = 1500.0
    run = simulate_run(ex.motor_steps(), {"motor": {**PLANT["motor"], "model": "third_order",
                                                    "third_order_pole_rad_s": pole}})
    ident = M.identify_motor(run.command, run.dtheta_m, 1000.0)
    assert ident.third.pole == pytest.approx(pole, rel=0.05)
    assert ident.third.omega_n == pytest.approx(WN, rel=0.05)
    assert ident.third.zeta == pytest.approx(ZETA, rel=0.05)
    assert ident.third.cost < 0.01 * ident.second.cost  # both errors reported; the 3rd order wins here


def _noisy(run, std_rad_s: float, seed: int):
    return run.dtheta_m + np.random.default_rng(seed).normal(0.0, std_rad_s, run.dtheta_m.size)


def test_third_pole_needs_the_f_test():
    """On noisy 4 kHz steps of a 2nd-order plant the free 3rd pole lands at 15-90 krad/s
    (above the Nyquist frequency) and was written; the F-test on Eq. 3.9's cost rejects it there
    and keeps a slow pole of a 3rd-order plant under the same noise."""
    from jlo_ident.identify import ExperimentResult, identified_plant_parameters

    second = simulate_run(ex.motor_steps(control_rate_hz=4000.0), {**PLANT, "control_rate_hz": 4000.0})
    ident = M.identify_motor(second.command, _noisy(second, 0.3, 3), 4000.0)
    third = ident.results[2]
    assert third.success and third.rejected and "does not lower the cost significantly" in third.rejected
    assert ident.pole_test is not None and ident.pole_test.f_statistic < ident.pole_test.f_critical
    er = ExperimentResult("motor", "x", results=ident.results)
    assert "third_order_pole_rad_s" not in identified_plant_parameters([er])["motor"]
    assert ident.second.omega_n == pytest.approx(WN, rel=0.05)

    pole = 1500.0
    slow = simulate_run(ex.motor_steps(), {"motor": {**PLANT["motor"], "model": "third_order",
                                                     "third_order_pole_rad_s": pole}})
    ident = M.identify_motor(slow.command, _noisy(slow, 0.3, 3), 1000.0)
    assert ident.pole_test is not None and ident.pole_test.keep
    assert ident.results[2].rejected is None and ident.third.pole == pytest.approx(pole, rel=0.15)
    er = ExperimentResult("motor", "x", results=ident.results)
    assert identified_plant_parameters([er])["motor"]["third_order_pole_rad_s"] == ident.third.pole


def test_a_fit_at_its_optimizer_bound_is_no_success():
    """A velocity loop far slower than the search box allows (omega_n below its 0.5 rad/s bound):
    the 2nd-order fit ends at the bound and is not a success."""
    frf_f = np.linspace(1.0, 100.0, 60)
    wn = 0.05
    h = M.model_response(*M.second_order_tf(wn, 0.7), frf_f, 1000.0, "zoh")
    frf = M.FrequencyResponse(frf_f, h, np.ones_like(frf_f), np.ones_like(frf_f), np.ones_like(frf_f), h, 1000.0, 3)
    fit = M.fit_transfer_function(frf, 2, 5.0, 0.7)
    assert not fit.success and "optimizer bound of omega_n" in fit.message


def test_continuous_domain_is_biased_at_1khz(steps_run):
    """The thesis compared H(j omega) with data at 4 kHz; at 1 kHz the ZOH sampling matters."""
    zoh = M.identify_motor(steps_run.command, steps_run.dtheta_m, 1000.0, domain="zoh")
    cont = M.identify_motor(steps_run.command, steps_run.dtheta_m, 1000.0, domain="continuous")
    assert abs(cont.second.omega_n / WN - 1) > 5 * abs(zoh.second.omega_n / WN - 1)


def test_plateau_can_be_fixed_like_the_thesis(steps_run):
    ident = M.identify_motor(steps_run.command, steps_run.dtheta_m, 1000.0,
                             plateau_min_level_rad_s=2000.0 * ex.RPM_TO_RAD_S)
    assert min(ident.acceleration.plateau_levels_rad_s) == pytest.approx(2000.0 * ex.RPM_TO_RAD_S)
    assert ident.acceleration.value_rad_s2 == pytest.approx(ACC, rel=1e-3)


def test_refusals(steps_run):
    u, v = steps_run.command, steps_run.dtheta_m
    bad = v.copy()
    bad[500] = np.nan
    with pytest.raises(DataError, match="NaN"):
        M.identify_motor(u, bad, 1000.0)
    with pytest.raises(DataError, match="no velocity steps"):
        M.identify_motor(np.zeros(5000), np.zeros(5000), 1000.0)
    # the bag ends 50 ms into the last step: that step is not a complete record
    cut = u.size - 450
    with pytest.raises(DataError, match="truncated"):
        M.extract_step_records(u[cut - 300:cut], v[cut - 300:cut], 1000.0)
    # only saturated steps: nothing below the acceleration limit
    big = simulate_run(ex.motor_steps(levels_rpm=(2000.0, 3000.0, 4000.0)), PLANT)
    with pytest.raises(DataError, match="below the acceleration limit"):
        M.identify_motor(big.command, big.dtheta_m, 1000.0)
    # a drive that does not move
    with pytest.raises(DataError, match="did not follow"):
        M.identify_motor(u, np.zeros_like(v), 1000.0)


def test_no_plateau_is_reported_not_invented():
    run = simulate_run(ex.motor_steps(levels_rpm=(10.0, 50.0, 100.0, 250.0, 500.0)), PLANT)
    ident = M.identify_motor(run.command, run.dtheta_m, 1000.0)
    acc = ident.results[0]
    assert not acc.success and "no acceleration plateau" in acc.message and not acc.params
    assert ident.second.omega_n == pytest.approx(WN, rel=0.01)  # linear steps picked by their slopes
