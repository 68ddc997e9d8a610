"""The entraining wearer (jlo_sim/core/wearer.py) on the plant core: the oscillator's
period without input, the phase shift of a pulse against the PRC, determinism of the stride
noise, and bad wearer parameters refused with one line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_controller.core import create, make_reference, references_for
from jlo_model.params import load_plant_params
from jlo_msgs_py.config import ParameterError
from jlo_sim.core import kernel as K
from jlo_sim.core import wearer as W
from jlo_sim.core.closed_loop import run_closed_loop, run_open_loop
from jlo_sim.core.plant import Plant


def _plant(**over: object) -> Plant:
    wearer = dict(over.pop("wearer", {}))  # type: ignore[call-overload]
    gait = {"mode": "entraining", **dict(over.pop("gait", {}))}  # type: ignore[call-overload]
    return Plant(load_plant_params({"gait": gait, "wearer": wearer, **over}))


def _heel_strikes(outputs: np.ndarray) -> np.ndarray:
    st = outputs[:, K.Y_STRIDE]
    change = np.nonzero(np.diff(st))[0] + 1
    return outputs[change, K.Y_HEEL_STRIKE]


@pytest.mark.parametrize("period", [0.9, 1.0, 1.23])
def test_without_input_the_oscillator_keeps_its_period(period: float) -> None:
    # Disconnected: no spring, no delivered torque, so no input; noise off.
    plant = _plant(configuration="disconnected", gait={"stride_period_s": period, "phase_offset": 0.3},
                   wearer={"stride_noise_cv": 0.0})
    res = run_open_loop(plant, np.zeros(int(6.5 * period * 1000)))
    hs = _heel_strikes(res.outputs)
    assert hs.size == 6
    np.testing.assert_allclose(np.diff(hs), period, rtol=0, atol=1e-9)
    np.testing.assert_allclose(hs[0], (1.0 - 0.3) * period, atol=1e-9)
    # the published stride period is the latest completed stride's
    assert res.outputs[-1, K.Y_STRIDE_PERIOD] == pytest.approx(period, abs=1e-9)


def test_coupling_zero_ignores_the_delivered_torque() -> None:
    # Connected, a controller tracking 10 Nm pulses, but coupling 0: the stride stays T0.
    plant = _plant(wearer={"stride_noise_cv": 0.0, "coupling_per_nm_s": 0.0})
    ctrl = create("feedback_linearizing", {"feedforward": True})
    refs = references_for(plant, make_reference({"shape": "trapezoid_pulses", "pulses": {"period_s": 0.9}}), 5200)
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    res = run_closed_loop(plant, ctrl.law, ctrl.params_array, ctrl.state, refs)
    assert np.max(res.outputs[:, K.Y_TAU_S_TRUE]) > 8.0  # the pulses are delivered
    np.testing.assert_allclose(np.diff(_heel_strikes(res.outputs)), 1.0, atol=1e-9)


@pytest.mark.parametrize("phase0", [0.15, 0.35, 0.5])
def test_a_short_impulse_shifts_the_phase_by_the_prc(phase0: float) -> None:
    # The oscillator functions themselves: 10 Nm for 1 ms (J = 0.01 N m s) centred at phase0 shifts
    # the phase by c Z(phase0) J to first order in J.
    wc = W.WearerCoefficients(True, 1.0, 0.12, 0.5, 0.15, 0.5, 4.0, 0.0, 0.0)
    dt = 1e-5
    j = 0.01

    def integrate(tau_nm: float) -> float:
        ph, t = phase0 - 0.0005, 0.0
        for _ in range(int(round(0.001 / dt))):
            rate = W.phase_rate(ph, 1.0, tau_nm, wc)
            ph, _hs, _t = W.oscillator_substep(ph, rate, t, dt)
            t += dt
        return ph

    shift = integrate(10.0) - integrate(0.0)
    expected = 0.12 * W.prc(phase0, 0.5, 0.15, 0.5, 4.0) * j
    assert abs(expected) > 1e-4
    assert shift == pytest.approx(expected, rel=0.02)


def test_a_delivered_pulse_shifts_the_heel_strikes_by_the_prc_integral() -> None:
    # Through the kernel in closed loop: one 10 Nm pulse. The heel strikes after it move by
    # c * integral Z(phi) tau_s dt over the run (the delivered spring torque, not the reference),
    # relative to a run without the pulse (the same controller, so the same small torque between).
    wearer = {"stride_noise_cv": 0.0}
    out = {}
    for peak in (10.0, 0.0):
        plant = _plant(wearer=wearer)
        ref = make_reference({"shape": "trapezoid_pulses",
                              "pulses": {"peak_nm": peak, "count": 1, "first_pulse_start_s": 1.45}})
        refs = references_for(plant, ref, 3600)
        ctrl = create("feedback_linearizing", {"feedforward": True})
        ctrl.reset(plant.y[:K.N_MEAS].copy())
        out[peak] = run_closed_loop(plant, ctrl.law, ctrl.params_array, ctrl.state, refs).outputs
    p = load_plant_params({"gait": {"mode": "entraining"}}).wearer

    def drive(y: np.ndarray) -> float:
        z = np.array([W.prc(ph, p.prc_advance_phase, p.prc_delay_phase, p.prc_delay_ratio, p.prc_concentration)
                      for ph in y[:, K.Y_PHASE]])
        f = p.coupling_per_nm_s * z * y[:, K.Y_TAU_S_TRUE]
        return float(np.sum(0.5 * (f[1:] + f[:-1])) * 1e-3)

    hs_pulse, hs_none = _heel_strikes(out[10.0]), _heel_strikes(out[0.0])
    measured = hs_none[2] - hs_pulse[2]  # the third heel strike (t ~ 3 s), after the pulse
    predicted = drive(out[10.0][:3000]) - drive(out[0.0][:3000])
    assert predicted > 0.02  # a push-off pulse advances the gait
    assert measured == pytest.approx(predicted, rel=0.02)
    np.testing.assert_array_equal(hs_pulse[:1], hs_none[:1])  # nothing moves before the pulse


def test_stride_noise_is_seeded_and_counter_based() -> None:
    a, b, c = (_plant(configuration="disconnected", wearer={"seed": s, "stride_noise_cv": 0.02}) for s in (7, 7, 8))
    ha, hb, hc = (_heel_strikes(run_open_loop(pl, np.zeros(40000)).outputs) for pl in (a, b, c))
    np.testing.assert_array_equal(ha, hb)
    assert not np.array_equal(ha[:10], hc[:10])
    cv = np.std(np.diff(ha)) / np.mean(np.diff(ha))
    assert 0.01 < cv < 0.03
    # stride i's period is exp(sigma g(seed, i)) T0 from the counter-based normal sample
    expected = [math.exp(0.02 * K.gaussian(7.0, i, 1)) for i in range(1, 6)]
    np.testing.assert_allclose(np.diff(ha)[:5], expected, atol=1e-9)


def test_other_gait_modes_leave_the_wearer_state_alone() -> None:
    plant = Plant(load_plant_params({}))
    res = run_open_loop(plant, np.zeros(2500))
    y = res.outputs
    np.testing.assert_array_equal(y[:, K.Y_STRIDE_PERIOD], 1.0)
    assert y[-1, K.Y_STRIDE] == 2 and y[-1, K.Y_HEEL_STRIKE] == 2.0
    assert plant.x[K.X_PHASE] == 0.0


@pytest.mark.parametrize("name, value", [
    ("coupling_per_nm_s", -0.1), ("prc_concentration", 0.0), ("stride_noise_cv", 0.5), ("prc_advance_phase", 1.0),
])
def test_bad_wearer_parameters_are_refused_by_name(name: str, value: float) -> None:
    with pytest.raises(ParameterError, match=f"wearer.{name}") as exc:
        load_plant_params({"gait": {"mode": "entraining"}, "wearer": {name: value}})
    assert "\n" not in str(exc.value)
