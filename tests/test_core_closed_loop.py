"""Plant core, loops: compiled closed loop == Plant.step in Python, batch == N single runs, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_closed_loop, run_closed_loop_batch, run_open_loop
from jlo_sim.core.errors import CommandError
from jlo_sim.core.plant import Plant
from laws_util import pi_law


def _references(n: int, period_s: float = 0.975) -> np.ndarray:
    t = np.arange(n) * 1e-3
    refs = np.zeros((n, 2))
    refs[:, 0] = np.where((t % period_s) < 0.1, 8.0, 0.0)  # 0.1 s pulses (Sec. 5.2)
    return refs


PARAMS = np.array([60.0, 200.0, 0.01, 0.0])


def _python_loop(plant: Plant, law, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray):  # noqa: ANN001
    outs = [plant.y.copy()]
    commands = []
    dt = plant.params.control_period_ns * 1e-9
    for i in range(refs.shape[0]):
        u = law(plant.stamp_ns * 1e-9, dt, plant.y[:K.N_MEAS].copy(), refs[i].copy(), cparams, cstate)
        commands.append(u)
        outs.append(plant.step(u).y)
    return np.array(outs), np.array(commands)


def test_compiled_closed_loop_equals_stepping_plant_in_python() -> None:
    refs = _references(1500)
    fast_plant = Plant(load_plant_params({"sensors": {"enabled": True, "seed": 4}}))
    fast_state = np.zeros(2)
    result = run_closed_loop(fast_plant, pi_law, PARAMS, fast_state, refs)
    slow_plant = Plant(load_plant_params({"sensors": {"enabled": True, "seed": 4}}))
    slow_state = np.zeros(2)
    outs, commands = _python_loop(slow_plant, pi_law, PARAMS, slow_state, refs)
    np.testing.assert_array_equal(result.outputs, outs)
    np.testing.assert_array_equal(result.commands, commands)
    np.testing.assert_array_equal(fast_state, slow_state)
    np.testing.assert_array_equal(fast_plant.x, slow_plant.x)
    assert fast_plant.cycle == slow_plant.cycle == 1500 and fast_state[1] == pytest.approx(1.499)
    assert np.abs(result.column(K.Y_TAU_S)).max() > 4.0  # the loop does something


def test_runs_are_deterministic_and_resumable() -> None:
    refs = _references(1200)
    runs = []
    for _ in range(2):
        plant = Plant(load_plant_params({"sensors": {"enabled": True, "seed": 9}}))
        runs.append(run_closed_loop(plant, pi_law, PARAMS, np.zeros(2), refs).outputs)
    np.testing.assert_array_equal(runs[0], runs[1])
    # two halves from the same plant and controller state == one run
    plant = Plant(load_plant_params({"sensors": {"enabled": True, "seed": 9}}))
    state = np.zeros(2)
    first = run_closed_loop(plant, pi_law, PARAMS, state, refs[:500])
    second = run_closed_loop(plant, pi_law, PARAMS, state, refs[500:])
    np.testing.assert_array_equal(np.vstack([first.outputs, second.outputs[1:]]), runs[0])
    assert second.t_s[0] == pytest.approx(0.5)


def test_batch_equals_single_runs_bit_for_bit(tmp_path) -> None:
    csv = tmp_path / "gait.csv"
    csv.write_text("\n".join(f"{p},{6 * math.sin(math.pi * p / 50)}" for p in range(0, 101, 4)))
    overrides = [
        {},
        {"motor": {"model": "third_order"}, "gait": {"stride_period_s": 1.1}},
        {"gait": {"mode": "csv", "csv_path": str(csv)}, "load": {"model": "power_law"}},
        {"gait": {"mode": "locked"}, "spring": {"motor_side_model": "polynomial"}, "physics_rate_hz": 2000.0},
        {"sensors": {"enabled": True, "seed": 5}, "initial_motor_position_rad": 3.0},
    ]
    n = 800
    cparams = np.array([[60.0 + 10 * i, 150.0, 0.01, 0.0] for i in range(len(overrides))])
    per_run_refs = np.stack([_references(n, 0.9 + 0.05 * i) for i in range(len(overrides))])
    for refs in (_references(n), per_run_refs):
        plants = [Plant(load_plant_params(o)) for o in overrides]
        cstates = np.zeros((len(overrides), 2))
        batch = run_closed_loop_batch(plants, pi_law, cparams, cstates, refs, threads=2)
        assert np.all(batch.fault_cycles == -1)
        for b, o in enumerate(overrides):
            single = Plant(load_plant_params(o))
            state = np.zeros(2)
            r = run_closed_loop(single, pi_law, cparams[b], state, refs if refs.ndim == 2 else refs[b])
            np.testing.assert_array_equal(batch.outputs[b], r.outputs)
            np.testing.assert_array_equal(batch.commands[b], r.commands)
            np.testing.assert_array_equal(cstates[b], state)
            np.testing.assert_array_equal(plants[b].x, single.x)
            np.testing.assert_array_equal(plants[b].y, single.y)
            assert plants[b].cycle == single.cycle == n


def test_batch_columns_and_faults() -> None:
    plants = [Plant(load_plant_params()) for _ in range(3)]
    cparams = np.array([[1.0, 0.0, 0.0, 0.05], [1.0, 0.0, 0.0, 10.0], [1.0, 0.0, 0.0, 0.2]])
    batch = run_closed_loop_batch(plants, pi_law, cparams, np.zeros((3, 2)), np.zeros((300, 2)),
                                  columns=(K.Y_TAU_S, K.Y_DTHETA_M))
    assert batch.outputs.shape == (3, 301, 2)
    assert list(batch.fault_cycles) == [50, -1, 200]
    assert np.all(np.isnan(batch.commands[0, 50:])) and np.all(np.isfinite(batch.commands[0, :50]))
    assert np.all(np.isnan(batch.outputs[0, 51:])) and np.all(np.isfinite(batch.outputs[1]))
    assert [p.cycle for p in plants] == [50, 300, 200]
    assert batch.column(K.Y_DTHETA_M).shape == (3, 301)


def test_non_finite_command_stops_the_run_and_the_plant_refuses_it() -> None:
    plant = Plant(load_plant_params())
    result = run_closed_loop(plant, pi_law, np.array([1.0, 0.0, 0.0, 0.1]), np.zeros(2), np.zeros((500, 2)))
    assert result.fault_cycle == 100 and plant.cycle == 100
    assert result.outputs.shape[0] == 101 and result.commands.shape[0] == 100
    np.testing.assert_array_equal(plant.y, result.outputs[-1])
    x_before = plant.x.copy()
    for bad in (math.nan, math.inf):
        with pytest.raises(CommandError, match="not finite"):
            plant.step(bad)
    np.testing.assert_array_equal(plant.x, x_before)
    assert plant.cycle == 100
    with pytest.raises(ValueError, match="NaN or inf"):
        run_open_loop(plant, np.array([1.0, math.nan]))


def test_open_loop_equals_plant_step_and_column_selection() -> None:
    u = np.repeat(np.linspace(-50.0, 80.0, 12), 30)
    a = Plant(load_plant_params())
    b = Plant(load_plant_params())
    result = run_open_loop(a, u, columns=(K.Y_THETA_M, K.Y_TAU_S))
    stepped = np.array([b.y.copy()] + [b.step(ui).y for ui in u])
    np.testing.assert_array_equal(result.outputs, stepped[:, [K.Y_THETA_M, K.Y_TAU_S]])
    np.testing.assert_array_equal(result.column(K.Y_TAU_S), stepped[:, K.Y_TAU_S])
    with pytest.raises(ValueError, match="kernel output indices"):
        run_open_loop(a, u, columns=(K.N_OUT,))
    with pytest.raises(ValueError, match="shape"):
        run_closed_loop(a, pi_law, PARAMS, np.zeros(2), np.zeros((10, 3)))


def test_reset_returns_to_cycle_zero() -> None:
    plant = Plant(load_plant_params())
    y0 = plant.y.copy()
    run_open_loop(plant, np.full(100, 20.0))
    out = plant.reset()
    assert plant.cycle == 0 and plant.stamp_ns == 0
    np.testing.assert_array_equal(out.y, y0)
    np.testing.assert_array_equal(out.measurement, y0[: K.N_MEAS])
    with pytest.raises(ValueError, match="outside the endstops"):
        plant.reset(120.0)
