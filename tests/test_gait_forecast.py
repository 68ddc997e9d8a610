"""The preview planner's forecast of the wearer's ankle angle (core/gait_forecast.py)."""

from __future__ import annotations

import numpy as np
from jlo_controller.core import gait_forecast as G
from jlo_controller.core import make_reference, simulate
from jlo_controller.core.preview import Preview, PreviewParams, horizon_values
from jlo_model.params import PlantParams
from jlo_sim.core.plant import Plant

P = 973  # a stride that is no round number of cycles


def _angle(k: np.ndarray) -> np.ndarray:
    ph = 2 * np.pi * k / P
    return 0.2 * np.sin(ph) + 0.05 * np.sin(3 * ph + 0.4) - 0.1 * np.cos(2 * ph)


def _filled(n: int, size: int = 2000) -> tuple[np.ndarray, int]:
    hist = np.zeros(size)
    count = 0
    for v in _angle(np.arange(n)):
        count = G.push(hist, count, float(v))
    return hist, count


def test_stride_lag_finds_the_period_and_forecast_repeats_it() -> None:
    hist, count = _filled(3500)
    lag = G.stride_lag(hist, count, 500, 1600, 300)
    assert lag == P
    f = G.forecast(hist, count, lag, 250, 50.0)
    assert np.allclose(f, _angle(np.arange(3500, 3750)), atol=1e-12, rtol=0)


def test_forecast_holds_the_angle_without_enough_history() -> None:
    hist, count = _filled(1500)  # < p_max + window
    assert G.stride_lag(hist, count, 500, 1600, 300) == 0
    f = G.forecast(hist, count, 0, 250, 50.0)
    assert np.array_equal(f, np.full(250, _angle(np.array([1499]))[0]))


def test_forecast_offset_to_one_stride_ago_fades() -> None:
    hist, count = _filled(3500)
    hist[(count - 1) % hist.shape[0]] += 0.01  # now is 0.01 rad off the stride before
    f = G.forecast(hist, count, P, 200, 20.0)
    d = f - _angle(np.arange(3500, 3700))
    assert abs(d[0] - 0.01 * np.exp(-1 / 20)) < 1e-12 and abs(d[-1]) < 1e-5


def test_periodic_wearer_forecast_beats_holding_the_wearer() -> None:
    # pulses from 2.55 s on (the forecast needs 1.9 s of history)
    n, h = 3800, 250
    pp = PlantParams()
    ref = make_reference("trapezoid_pulses", first_pulse_start_s=2.55)
    ahead = horizon_values(ref, 0, n + h, pp.control_period_ns)
    sse = {}
    for mode in ("periodic", "hold"):
        ctrl = Preview(PreviewParams(wearer_forecast=mode, wearer_plan_threshold_nm=0.0))  # the pulses' plans only
        run = simulate(Plant(pp), ctrl, ref, n, horizon=lambda k: ahead[k:k + h])
        e = run.tau_s[:-1] - run.references[:, 0]
        sse[mode] = float(e @ e)
        assert ctrl.plans == 2  # pulses at 2.55 and 3.525 s: at push-off, where the wearer unloads fastest
        assert (ctrl.stride_lag == 1000) == (mode == "periodic")  # the plant's 1 s stride, found
    assert sse["periodic"] < 0.8 * sse["hold"], sse


def test_smoothing_removes_the_encoder_counts_and_keeps_the_gait() -> None:
    # the gait quantized at 4096 counts per revolution (1.5 mrad steps), as the realistic ankle encoder reads it
    k = np.arange(250, dtype=float)
    gait = _angle(k)
    q = 2 * np.pi / 4096
    counts = np.round(gait / q) * q
    s = G.smooth(counts, 41)
    inner = slice(20, 230)  # the ends are held, so compare where the window is inside the data
    assert np.max(np.abs(s[inner] - gait[inner])) < q  # within one count of the gait itself (0.97 mrad here)
    assert np.max(np.abs(np.diff(s, 2))) < 0.1 * np.max(np.abs(np.diff(counts, 2)))  # no steps left to chase
    assert s.shape == counts.shape
    assert G.smooth(counts, 1) is counts  # width 1: the forecast as it is
    assert np.all(G.smooth(np.full(30, 0.3), 41) == 0.3)  # a held angle stays held
