"""The on-disk-cached per-law closed loops (jlo_controller/core/loops.py) and the
heel-strike-only loop of the entrainment runs: the same numbers as the generic loop, bit for bit,
that they load from numba's on-disk cache in a new process is checked on a Dask worker
(tests/test_batch.py::test_no_recompilation_per_task_on_a_worker)."""

from __future__ import annotations

import numpy as np
from jlo_controller.core import create, make_reference, references_for
from jlo_controller.core.loops import LOOPS
from jlo_model.params import load_plant_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import (
    _columns,
    _run_one,
    compiled_loops,
    run_closed_loop,
    run_closed_loop_heel_strikes,
)
from jlo_sim.core.plant import Plant
from laws_util import pi_law


def _entraining_plant() -> Plant:
    return Plant(load_plant_params({"gait": {"mode": "entraining", "phase_offset": 0.3},
                                    "wearer": {"stride_noise_cv": 0.02, "seed": 5}}))


def _pulses(plant: Plant, n: int) -> np.ndarray:
    ref = make_reference({"shape": "trapezoid_pulses", "pulses": {"period_s": 0.95, "first_pulse_start_s": 0.2}})
    return references_for(plant, ref, n)


def test_every_compiled_law_has_registered_runners() -> None:
    for kind in ("pd_star", "feedback_linearizing", "pd_star_ilc", "fl_ilc"):
        assert compiled_loops(create(kind).law) is not None, kind
    assert len(LOOPS) == 4


def test_registered_runner_equals_the_generic_loop_bit_for_bit() -> None:
    ctrl = create("pd_star")
    n = 2500
    outs = []
    for generic in (False, True):
        plant = _entraining_plant()
        refs = _pulses(plant, n)
        ctrl.reset(plant.y[:K.N_MEAS].copy())
        if generic:
            cols, all_columns = _columns(None)
            record = np.empty((n + 1, K.N_OUT))
            commands = np.zeros(n)
            d = plant.data
            assert _run_one(plant.x, d.p, d.ad, d.bd, d.breaks, d.coefs, ctrl.law, ctrl.params_array, ctrl.state,
                            refs, 0, plant.params.control_period_ns, plant.y, cols, all_columns, record,
                            commands) == -1
        else:
            res = run_closed_loop(plant, ctrl.law, ctrl.params_array, ctrl.state, refs)
            record, commands = res.outputs, res.commands
        outs.append((record, commands, plant.x.copy(), ctrl.state.copy()))
    for a, b in zip(outs[0], outs[1], strict=True):
        assert np.array_equal(a, b)
    assert np.max(outs[0][0][:, K.Y_TAU_S_TRUE]) > 5.0  # pulses were delivered: the wearer was driven


def test_heel_strike_loop_gives_the_heel_strikes_of_a_full_record() -> None:
    n = 4200
    pd = create("pd_star")
    cases = [(pd.law, pd.params_array, pd.state.size),
             (pi_law, np.array([40.0, 0.0, 0.0, 0.0]), 2)]  # a law with no registered loops
    for law, cparams, n_state in cases:
        full, strikes_plant = _entraining_plant(), _entraining_plant()
        refs = _pulses(full, n)
        s_full, s_strikes = np.zeros(n_state), np.zeros(n_state)
        res = run_closed_loop(full, law, cparams, s_full, refs, columns=(K.Y_STRIDE, K.Y_HEEL_STRIKE))
        st, hs = res.column(K.Y_STRIDE), res.column(K.Y_HEEL_STRIKE)
        expected = np.r_[hs[0], hs[np.nonzero(np.diff(st))[0] + 1]]
        strikes, fault = run_closed_loop_heel_strikes(strikes_plant, law, cparams, s_strikes, refs)
        assert fault is None
        assert expected.size >= 5  # the run starts mid-stride and walks 4 strides
        assert np.array_equal(strikes, expected)
        assert np.array_equal(full.x, strikes_plant.x) and np.array_equal(full.y, strikes_plant.y)
        assert np.array_equal(s_full, s_strikes) and full.cycle == strikes_plant.cycle == n


def test_heel_strike_loop_stops_at_a_nan_command() -> None:
    plant = _entraining_plant()
    strikes, fault = run_closed_loop_heel_strikes(plant, pi_law, np.array([40.0, 0.0, 0.0, 1.5]), np.zeros(2),
                                                  _pulses(plant, 3000))
    assert fault == 1500 and plant.cycle == 1500
    assert strikes.size == 2  # the virtual start of stride 0 and the heel strike at 0.7 s
