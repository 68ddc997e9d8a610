"""On-disk-cached offline closed loops, one per compiled controller law.

``jlo_sim.core.closed_loop._run_one`` takes the law as an argument; numba cannot cache such a
function on disk, so every process (every Dask worker, every test process) would compile it
once per law (several seconds each, 10-30 s under load). Here each law gets its own runners,
which call the closed loop's inlined bodies (``closed_loop_body``, ``heel_strike_body``) with the
law as a module global: a plain static call that numba caches (``cache=True``). After the first
compilation on a machine, every process loads them from the cache (``jlo_model._numba_cache``).
They are registered with ``closed_loop.register_compiled_loops``, so ``run_closed_loop`` (and
with it ``simulate``, the experiments, the sweeps and the populations) uses them transparently;
the loop body is the same IR as ``_run_one``'s, so the numbers are the same bit for bit
(tests/test_closed_loop_runners.py). A law that is not registered here still runs through
``_run_one``.
"""

from __future__ import annotations

import numpy as np
from jlo_sim.core.closed_loop import closed_loop_body, heel_strike_body, register_compiled_loops
from jlo_sim.core.kernel import step_cycle_with
from numba import njit

from .feedback_linearizing import feedback_linearizing_law, feedback_linearizing_step
from .ilc_controllers import fl_ilc_law, pd_star_ilc_law
from .pd_star import pd_star_law, pd_star_step

# The argument lists of closed_loop_body / heel_strike_body without the law (see there); the heel-strike
# runners inline the kernel (step_cycle_with): the population's cycles.


@njit(cache=True, error_model="numpy")
def _pd_star_run(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray, coefs: np.ndarray,
                 cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int, period_ns: int, y: np.ndarray,
                 columns: np.ndarray, all_columns: bool, record: np.ndarray, commands: np.ndarray) -> int:
    return closed_loop_body(x, p, ad, bd, breaks, coefs, pd_star_step, cparams, cstate, refs, k0, period_ns, y,
                            columns, all_columns, record, commands)


@njit(cache=True, error_model="numpy")
def _pd_star_heel_strikes(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                          coefs: np.ndarray, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int,
                          period_ns: int, y: np.ndarray, strikes: np.ndarray, count: np.ndarray) -> int:
    return heel_strike_body(x, p, ad, bd, breaks, coefs, pd_star_step, step_cycle_with, cparams, cstate, refs, k0,
                            period_ns, y, strikes, count)


@njit(cache=True, error_model="numpy")
def _fl_run(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray, coefs: np.ndarray,
            cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int, period_ns: int, y: np.ndarray,
            columns: np.ndarray, all_columns: bool, record: np.ndarray, commands: np.ndarray) -> int:
    return closed_loop_body(x, p, ad, bd, breaks, coefs, feedback_linearizing_step, cparams, cstate, refs, k0,
                            period_ns, y, columns, all_columns, record, commands)


@njit(cache=True, error_model="numpy")
def _fl_heel_strikes(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                     coefs: np.ndarray, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int,
                     period_ns: int, y: np.ndarray, strikes: np.ndarray, count: np.ndarray) -> int:
    return heel_strike_body(x, p, ad, bd, breaks, coefs, feedback_linearizing_step, step_cycle_with, cparams, cstate,
                            refs, k0, period_ns, y, strikes, count)


@njit(cache=True, error_model="numpy")
def _pd_star_ilc_run(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                     coefs: np.ndarray, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int,
                     period_ns: int, y: np.ndarray, columns: np.ndarray, all_columns: bool, record: np.ndarray,
                     commands: np.ndarray) -> int:
    return closed_loop_body(x, p, ad, bd, breaks, coefs, pd_star_ilc_law, cparams, cstate, refs, k0, period_ns, y,
                            columns, all_columns, record, commands)


@njit(cache=True, error_model="numpy")
def _pd_star_ilc_heel_strikes(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                              coefs: np.ndarray, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int,
                              period_ns: int, y: np.ndarray, strikes: np.ndarray, count: np.ndarray) -> int:
    return heel_strike_body(x, p, ad, bd, breaks, coefs, pd_star_ilc_law, step_cycle_with, cparams, cstate, refs, k0,
                            period_ns, y, strikes, count)


@njit(cache=True, error_model="numpy")
def _fl_ilc_run(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray, coefs: np.ndarray,
                cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int, period_ns: int, y: np.ndarray,
                columns: np.ndarray, all_columns: bool, record: np.ndarray, commands: np.ndarray) -> int:
    return closed_loop_body(x, p, ad, bd, breaks, coefs, fl_ilc_law, cparams, cstate, refs, k0, period_ns, y,
                            columns, all_columns, record, commands)


@njit(cache=True, error_model="numpy")
def _fl_ilc_heel_strikes(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                         coefs: np.ndarray, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray, k0: int,
                         period_ns: int, y: np.ndarray, strikes: np.ndarray, count: np.ndarray) -> int:
    return heel_strike_body(x, p, ad, bd, breaks, coefs, fl_ilc_law, step_cycle_with, cparams, cstate, refs, k0,
                            period_ns, y, strikes, count)


LOOPS = {
    pd_star_law: (_pd_star_run, _pd_star_heel_strikes),
    feedback_linearizing_law: (_fl_run, _fl_heel_strikes),
    pd_star_ilc_law: (_pd_star_ilc_run, _pd_star_ilc_heel_strikes),
    fl_ilc_law: (_fl_ilc_run, _fl_ilc_heel_strikes),
}
for _law, (_run, _strikes) in LOOPS.items():
    register_compiled_loops(_law, _run, _strikes)
