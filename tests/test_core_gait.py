"""Plant core, gait playback: Winter's profile closed periodically, CSV profiles, locked ankle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_model.errors import GaitProfileError
from jlo_model.params import load_plant_params
from jlo_msgs_py.config import ParameterError
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import Plant

from jlo_model import gait as G


def _eval(profile: G.GaitProfile, phase: float, derivative: int) -> float:
    return G.eval_profile(profile.breaks, profile.coefficients, phase, derivative)


def test_winter_profile_is_periodic_and_smooth_at_heel_strike() -> None:
    prof = G.winter_profile()
    # the last interval's cubic at its right end (phase 1 from the left) ...
    c3, c2, c1, c0 = prof.coefficients[-1]
    h = 1.0 - prof.breaks[-2]
    left = (((c3 * h + c2) * h + c1) * h + c0, (3 * c3 * h + 2 * c2) * h + c1, 6 * c3 * h + 2 * c2)
    # ... equals the profile at phase 0 (heel strike): angle, velocity and acceleration
    for d in range(3):
        assert left[d] == pytest.approx(_eval(prof, 0.0, d), rel=1e-9, abs=1e-12)
    assert _eval(prof, 1.0 - 1e-9, 0) == pytest.approx(_eval(prof, 0.0, 0), abs=1e-8)
    # one interval search for all derivatives gives the same numbers
    for ph in np.linspace(0.0, 0.999, 37):
        assert G.eval_profile_all(prof.breaks, prof.coefficients, ph) == tuple(_eval(prof, ph, d) for d in range(3))


def test_winter_samples_are_reproduced_after_drift_removal() -> None:
    prof = G.winter_profile()
    samples = np.array(G.WINTER_ANKLE_DEG)
    drift = samples[-1] - samples[0]  # -1.4 deg: the table's 0 % and 100 % differ
    assert drift == pytest.approx(-1.4)
    for i, deg in enumerate(samples[:-1]):
        phase = i / 20.0
        expected = math.radians(deg - drift * phase)
        assert _eval(prof, phase, 0) == pytest.approx(expected, abs=1e-13)
    assert prof.angle_rad(np.array([0.0, 0.40])) == pytest.approx(
        [math.radians(-0.4), math.radians(6.8 + 1.4 * 0.40)], abs=1e-13)


def test_plant_plays_back_the_profile_with_period_and_offset() -> None:
    params = load_plant_params({"gait": {"stride_period_s": 1.25, "phase_offset": 0.3}, "load": {"model": "none"}})
    plant = Plant(params)
    result = run_open_loop(plant, np.zeros(3000))
    t = result.t_s
    phase = (t / 1.25 + 0.3) % 1.0
    prof = G.winter_profile()
    np.testing.assert_allclose(result.column(K.Y_PHASE), phase, atol=1e-12)
    np.testing.assert_allclose(result.column(K.Y_THETA_E), [_eval(prof, p, 0) for p in result.column(K.Y_PHASE)],
                               rtol=0, atol=1e-15)
    # velocity and acceleration are the time derivatives of the angle
    th, dth, ddth = (result.column(c) for c in (K.Y_THETA_E, K.Y_DTHETA_E, K.Y_DDTHETA_E))
    np.testing.assert_allclose((th[2:] - th[:-2]) / 2e-3, dth[1:-1], atol=2e-3)
    # (the spline's acceleration is piecewise linear: central differences err near the knots)
    np.testing.assert_allclose((dth[2:] - dth[:-2]) / 2e-3, ddth[1:-1], atol=1.0)
    # heel strikes: the stride index steps by one each time the phase wraps
    stride = result.column(K.Y_STRIDE)
    steps = np.flatnonzero(np.diff(stride))
    assert list(np.diff(stride)[steps]) == [1, 1]
    assert np.all(result.column(K.Y_PHASE)[steps + 1] < 0.01)
    assert stride[0] == 0 and stride[-1] == 2


def test_heel_strikes_fall_exactly_on_stride_multiples() -> None:
    plant = Plant(load_plant_params())  # 1 s strides, 1 kHz cycles
    result = run_open_loop(plant, np.zeros(5000), columns=(K.Y_STRIDE, K.Y_PHASE))
    stride, phase = result.column(K.Y_STRIDE), result.column(K.Y_PHASE)
    np.testing.assert_array_equal(np.flatnonzero(np.diff(stride)) + 1, [1000, 2000, 3000, 4000, 5000])
    assert np.all(phase[::1000] == 0.0)


def test_locked_ankle() -> None:
    plant = Plant(load_plant_params({"gait": {"mode": "locked"}}))
    result = run_open_loop(plant, np.zeros(500))
    for col in (K.Y_THETA_E, K.Y_DTHETA_E, K.Y_DDTHETA_E, K.Y_TAU_SE):
        assert np.all(result.column(col) == 0.0)
    assert result.column(K.Y_PHASE)[-1] == pytest.approx(0.5)  # the phase still runs


def test_csv_profile_loads_and_plays(tmp_path) -> None:
    path = tmp_path / "gait.csv"
    phase = np.arange(0.0, 101.0, 10.0)
    angle = 8.0 * np.sin(2 * np.pi * phase / 100.0)
    rows = "\n".join(f"{p},{a}" for p, a in zip(phase, angle, strict=True))
    path.write_text("# my profile\nphase_percent,angle_deg\n\n" + rows)
    prof = G.load_csv_profile(path)
    np.testing.assert_allclose([_eval(prof, p / 100.0, 0) for p in phase[:-1]], np.radians(angle[:-1]), atol=1e-12)
    plant = Plant(load_plant_params({"gait": {"mode": "csv", "csv_path": str(path)}}))
    y = run_open_loop(plant, np.zeros(250)).outputs[-1]
    assert y[K.Y_THETA_E] == pytest.approx(_eval(prof, 0.25, 0), abs=1e-12)
    assert y[K.Y_THETA_E] == pytest.approx(math.radians(8.0), abs=2e-3)


def test_csv_profile_without_the_ends_is_wrapped(tmp_path) -> None:
    path = tmp_path / "inner.csv"
    path.write_text("10,1\n30,3\n50,-2\n70,-4\n90,0\n")
    prof = G.load_csv_profile(path)
    assert prof.breaks[0] == 0.0 and prof.breaks[-1] == 1.0
    assert _eval(prof, 0.0, 0) == pytest.approx(math.radians(0.5), abs=1e-12)  # halfway between 90 % and 10 %
    assert _eval(prof, 0.3, 0) == pytest.approx(math.radians(3.0), abs=1e-12)


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ("0,1\n50,x\n100,2\n", "expected 'phase_percent,angle_deg'"),
        ("0,1\n50,2\n", "at least 4"),
        ("0,1\n50,2\n40,3\n100,1\n", "increase strictly"),
        ("0,1\n50,2\n90,3\n120,1\n", "0..100 %"),
        ("0,1\n30,nan\n60,3\n100,1\n", "NaN or inf"),
        ("phase,angle\n", "no data rows"),
    ],
)
def test_csv_errors_name_the_file(tmp_path, content: str, fragment: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(GaitProfileError) as err:
        G.load_csv_profile(path)
    assert fragment in str(err.value) and str(path) in str(err.value)


def test_csv_unreadable(tmp_path) -> None:
    with pytest.raises(GaitProfileError, match="cannot read gait profile"):
        G.load_csv_profile(tmp_path / "missing.csv")
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(GaitProfileError, match="not a text"):
        G.load_csv_profile(binary)
    with pytest.raises(ParameterError, match="gait.csv_path"):
        load_plant_params({"gait": {"mode": "csv"}})


def test_gait_phase_and_stride_index() -> None:
    assert G.gait_phase(2.25, 1.0, 0.0) == pytest.approx(0.25)
    assert G.gait_phase(0.0, 1.0, 0.75) == 0.75
    assert G.stride_index(2.25, 1.0, 0.0) == 2 and G.stride_index(0.3, 1.0, 0.75) == 1
