"""Offline closed loop: the plant kernel and a compiled controller law in one compiled loop.

A controller law has the signature (numba-compiled, ``@njit``)

    law(t_s, dt_s, measurement[6], reference[2], params[:], state[:]) -> motor velocity command

with ``measurement`` as on /jlo/state ([theta_m, theta_e, dtheta_m, dtheta_e, tau_m, tau_s]) and
``reference`` as on /jlo/reference ([tau_des Nm, dtau_des/dt Nm/s]). The law may update
``state`` in place. The ROS controller nodes call the same law once per received state, so
lock-step ROS runs and this loop give equal numbers. Time is always ``stamp_ns * 1e-9`` with
``stamp_ns = k * control_period_ns``, in both paths; ``dt_s = control_period_ns * 1e-9``.

One loop body (``_run_one``) serves the single run and the batch run (N parameter sets at once,
threads over the runs), so a batch run equals N single runs bit for bit; the open-loop run
(``_run_open``) feeds given commands. All of them advance the plant with the body of
``kernel.step_cycle`` (the function the ROS plant node calls), with the coefficient bundles built
once per run and the arrays borrowed without reference counting (``borrow.py``): the same
arithmetic, bit for bit. The loops that record every cycle call it compiled once
(``kernel.step_cycle_called``: each per-law loop then compiles in seconds, not ~20 s); the
registered per-law heel-strike loops of the population inline it (``kernel.step_cycle_with``),
15-30 % less per cycle where 4.5e9 cycles are run; the heel-strike loop for any other law (compiled
in every process that runs one) calls it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from jlo_model.borrow import borrowed
from numba import njit, prange

from . import kernel as K
from .plant import Plant

ALL_COLUMNS = np.arange(K.N_OUT, dtype=np.int64)


@njit(cache=True, error_model="numpy", inline="always")
def _record_row(record: np.ndarray, row: int, y: np.ndarray, columns: np.ndarray, all_columns: bool) -> None:
    if all_columns:
        record[row, :] = y
    else:
        for c in range(columns.shape[0]):
            record[row, c] = y[columns[c]]


# The loop bodies are inlined into their callers at numba's IR level (inline="always"), so a caller
# that passes a *global* law (``register_compiled_loops``' per-law runners) compiles to a plain static
# call of that law, which numba can cache on disk; the same body with the law as an argument
# (``_run_one``) cannot be cached (numba keys it by the law's dispatcher object and refuses the
# "dynamic global"), so it is compiled once per law and process. Same IR either way: the runners
# and ``_run_one`` give the same numbers bit for bit (tests/test_closed_loop_runners.py).
@njit(error_model="numpy", inline="always")
def closed_loop_body(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                     coefs: np.ndarray, law: Any, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray,
                     k0: int, period_ns: int, y: np.ndarray, columns: np.ndarray, all_columns: bool,
                     record: np.ndarray, commands: np.ndarray) -> int:
    """Run ``commands.shape[0]`` cycles from cycle k0. Returns the faulting cycle offset or -1.

    ``y`` holds the outputs of cycle k0 on entry and of the last cycle on return. Row i of
    ``record`` gets ``y[columns]`` of cycle k0 + i (row 0 = the entry state). The law computes
    ``commands[i]`` from the outputs of cycle k0 + i and ``refs[i]``; a non-finite command stops
    the run there (the drive would fault) and its offset is returned.
    """
    dt = period_ns * 1e-9
    kc = K.kernel_coefficients(p, ad, bd)  # step_cycle's bundles, once per run (K.step_cycle_called)
    # views without reference counting for the cycles (borrow.py): the arguments outlive the loop
    x = borrowed(x)
    p = borrowed(p)
    breaks = borrowed(breaks)
    coefs = borrowed(coefs)
    cparams = borrowed(cparams)
    cstate = borrowed(cstate)
    refs = borrowed(refs)
    y = borrowed(y)
    record = borrowed(record)
    columns = borrowed(columns)
    commands = borrowed(commands)
    _record_row(record, 0, y, columns, all_columns)
    meas = y[:K.N_MEAS]  # a view: step_cycle rewrites y in place
    for i in range(commands.shape[0]):
        k = k0 + i
        u = law(float(k * period_ns) * 1e-9, dt, meas, refs[i], cparams, cstate)
        if not math.isfinite(u):
            return i
        commands[i] = u
        K.step_cycle_called(x, u, k, p, kc, breaks, coefs, y)  # called, not inlined: see there
        _record_row(record, i + 1, y, columns, all_columns)
    return -1


@njit(error_model="numpy", inline="always")
def heel_strike_body(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                     coefs: np.ndarray, law: Any, step: Any, cparams: np.ndarray, cstate: np.ndarray,
                     refs: np.ndarray, k0: int, period_ns: int, y: np.ndarray, strikes: np.ndarray,
                     count: np.ndarray) -> int:
    """``closed_loop_body`` recording only the heel strikes: ``strikes[0]`` = ``y[Y_HEEL_STRIKE]`` on
    entry, then ``y[Y_HEEL_STRIKE]`` of every cycle whose ``Y_STRIDE`` differs from the previous
    cycle's (what ``entrainment.heel_strikes`` extracts from a full record, without writing two
    columns per cycle). ``count[0]`` = entries written. ``step`` is ``kernel.step_cycle_with``
    (inlined: ~20 s to compile, the fastest cycles) or ``kernel.step_cycle_called`` (a call:
    seconds to compile). Same loop, same kernel operations: the state and outputs are those of
    ``closed_loop_body`` bit for bit."""
    dt = period_ns * 1e-9
    kc = K.kernel_coefficients(p, ad, bd)
    # views without reference counting for the cycles (borrow.py): the arguments outlive the loop
    x = borrowed(x)
    p = borrowed(p)
    breaks = borrowed(breaks)
    coefs = borrowed(coefs)
    cparams = borrowed(cparams)
    cstate = borrowed(cstate)
    refs = borrowed(refs)
    y = borrowed(y)
    strikes = borrowed(strikes)
    n = 0
    strikes[n] = y[K.Y_HEEL_STRIKE]
    n += 1
    last = y[K.Y_STRIDE]
    meas = y[:K.N_MEAS]
    for i in range(refs.shape[0]):
        k = k0 + i
        u = law(float(k * period_ns) * 1e-9, dt, meas, refs[i], cparams, cstate)
        if not math.isfinite(u):
            count[0] = n
            return i
        step(x, u, k, p, kc, breaks, coefs, y)
        if y[K.Y_STRIDE] != last:
            last = y[K.Y_STRIDE]
            if n < strikes.shape[0]:
                strikes[n] = y[K.Y_HEEL_STRIKE]
            n += 1
    count[0] = n
    return -1


@njit(error_model="numpy")
def _run_one(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
             coefs: np.ndarray, law: Any, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray,
             k0: int, period_ns: int, y: np.ndarray, columns: np.ndarray, all_columns: bool,
             record: np.ndarray, commands: np.ndarray) -> int:
    """:func:`closed_loop_body` for any law (compiled once per law and process, not cacheable)."""
    return closed_loop_body(x, p, ad, bd, breaks, coefs, law, cparams, cstate, refs, k0, period_ns, y, columns,
                            all_columns, record, commands)


@njit(error_model="numpy")
def _run_heel_strikes(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
                      coefs: np.ndarray, law: Any, cparams: np.ndarray, cstate: np.ndarray, refs: np.ndarray,
                      k0: int, period_ns: int, y: np.ndarray, strikes: np.ndarray, count: np.ndarray) -> int:
    """:func:`heel_strike_body` for any law (compiled once per law and process, not cacheable: so it
    calls the kernel, ``kernel.step_cycle_called``, instead of inlining it)."""
    return heel_strike_body(x, p, ad, bd, breaks, coefs, law, K.step_cycle_called, cparams, cstate, refs, k0,
                            period_ns, y, strikes, count)


# law dispatcher -> (runner, heel-strike runner) without the law argument, cached on disk
_COMPILED: dict[Any, tuple[Any, Any]] = {}


def register_compiled_loops(law: Any, run: Any, heel_strikes: Any) -> None:
    """Register on-disk-cached loops for ``law``: ``run(x, p, ad, bd, breaks, coefs, cparams, cstate,
    refs, k0, period_ns, y, columns, all_columns, record, commands)`` and ``heel_strikes(x, p, ad, bd,
    breaks, coefs, cparams, cstate, refs, k0, period_ns, y, strikes, count)`` must be
    ``@njit(cache=True)`` functions in a module file that call :func:`closed_loop_body` /
    :func:`heel_strike_body` with ``law`` as a module global (``jlo_controller.core.loops``).
    :func:`run_closed_loop` and :func:`run_closed_loop_heel_strikes` then use them: a new process
    loads them from numba's cache instead of compiling ``_run_one`` for the law."""
    _COMPILED[law] = (run, heel_strikes)


def compiled_loops(law: Any) -> tuple[Any, Any] | None:
    """The registered (runner, heel-strike runner) of ``law``, or None."""
    return _COMPILED.get(law)


@njit(cache=True, error_model="numpy")
def _run_open(x: np.ndarray, p: np.ndarray, ad: np.ndarray, bd: np.ndarray, breaks: np.ndarray,
              coefs: np.ndarray, k0: int, y: np.ndarray, columns: np.ndarray, all_columns: bool,
              record: np.ndarray, commands: np.ndarray) -> None:
    """``_run_one`` with given commands (no law: this one is cached on disk)."""
    kc = K.kernel_coefficients(p, ad, bd)
    x = borrowed(x)
    p = borrowed(p)
    breaks = borrowed(breaks)
    coefs = borrowed(coefs)
    y = borrowed(y)
    record = borrowed(record)
    columns = borrowed(columns)
    commands = borrowed(commands)
    _record_row(record, 0, y, columns, all_columns)
    for i in range(commands.shape[0]):
        K.step_cycle_called(x, commands[i], k0 + i, p, kc, breaks, coefs, y)
        _record_row(record, i + 1, y, columns, all_columns)


@dataclass
class ClosedLoopResult:
    """Outputs ``y[k]`` for k = 0..n (see ``kernel.Y_*``), commands ``u[k]`` for k = 0..n-1.

    ``outputs[:, j]`` is column ``columns[j]`` of the kernel outputs (all of them by default).
    ``start_cycle`` is the cycle of ``outputs[0]``.
    """

    outputs: np.ndarray
    commands: np.ndarray
    control_period_ns: int
    fault_cycle: int | None = None
    columns: tuple[int, ...] = tuple(range(K.N_OUT))
    start_cycle: int = 0

    @property
    def t_s(self) -> np.ndarray:
        return (self.start_cycle + np.arange(self.outputs.shape[0])) * (self.control_period_ns * 1e-9)

    def column(self, index: int) -> np.ndarray:
        """The recorded column of kernel output ``index`` (a ``kernel.Y_*``)."""
        return self.outputs[:, self.columns.index(index)]


def _columns(columns: Sequence[int] | None) -> tuple[np.ndarray, bool]:
    """(column indices, whether they are all outputs in order)."""
    if columns is None:
        return ALL_COLUMNS, True
    cols = np.asarray(columns, dtype=np.int64).reshape(-1)
    if cols.size == 0 or np.any(cols < 0) or np.any(cols >= K.N_OUT):
        raise ValueError(f"columns must be kernel output indices in 0..{K.N_OUT - 1}, got {list(cols)}")
    return np.ascontiguousarray(cols), bool(np.array_equal(cols, ALL_COLUMNS))


def _references(references: np.ndarray) -> np.ndarray:
    refs = np.ascontiguousarray(references, dtype=np.float64)
    if refs.ndim != 2 or refs.shape[1] != 2:
        raise ValueError(f"references must have shape (n, 2) = [tau_des Nm, dtau_des/dt Nm/s], got {refs.shape}")
    return refs


def run_closed_loop(plant: Plant, law: Any, cparams: np.ndarray, cstate: np.ndarray,
                    references: np.ndarray, columns: Sequence[int] | None = None) -> ClosedLoopResult:
    """Run ``len(references)`` cycles from the plant's current state (the plant is advanced).

    ``references[i]`` is the reference of cycle ``plant.cycle + i``. ``cstate`` is updated in
    place by the law. ``columns`` selects the recorded outputs (default: all ``Y_*``).
    On a non-finite command the run stops at that cycle: ``fault_cycle`` is set and the plant
    stays at that cycle.
    """
    refs = _references(references)
    n = refs.shape[0]
    cols, all_columns = _columns(columns)
    record = np.empty((n + 1, cols.size))
    commands = np.zeros(n)
    d = plant.data
    start = plant.cycle
    cp = np.ascontiguousarray(cparams, dtype=np.float64)
    loops = _COMPILED.get(law)
    if loops is not None:
        fault = loops[0](plant.x, d.p, d.ad, d.bd, d.breaks, d.coefs, cp, cstate, refs, start,
                         plant.params.control_period_ns, plant.y, cols, all_columns, record, commands)
    else:
        fault = _run_one(plant.x, d.p, d.ad, d.bd, d.breaks, d.coefs, law, cp, cstate, refs,
                         start, plant.params.control_period_ns, plant.y, cols, all_columns, record, commands)
    done = n if fault < 0 else fault
    plant.cycle += done
    return ClosedLoopResult(record[: done + 1], commands[:done], plant.params.control_period_ns,
                            None if fault < 0 else plant.cycle, tuple(int(c) for c in cols), start)


def run_closed_loop_heel_strikes(plant: Plant, law: Any, cparams: np.ndarray, cstate: np.ndarray,
                                 references: np.ndarray) -> tuple[np.ndarray, int | None]:
    """:func:`run_closed_loop` recording only the heel strikes (entrainment populations).

    Returns (heel-strike times [s]: the entry state's ``Y_HEEL_STRIKE`` then that of every cycle
    whose stride index changed, exactly what a full record's ``Y_STRIDE`` / ``Y_HEEL_STRIKE``
    columns give; the fault cycle or None). The plant advances as with :func:`run_closed_loop`,
    bit for bit (same loop body and kernel)."""
    refs = _references(references)
    n = refs.shape[0]
    d = plant.data
    start = plant.cycle
    cp = np.ascontiguousarray(cparams, dtype=np.float64)
    # one heel strike per stride; a stride is never shorter than 1/100 of the cycles it could take,
    # so 1 + n / 10 entries cover any run with a period above 10 cycles (more are counted, not lost)
    size = 2 + n // 10
    while True:
        strikes = np.empty(size)
        count = np.zeros(1, dtype=np.int64)
        x0, y0 = plant.x.copy(), plant.y.copy()
        s0 = cstate.copy()
        loops = _COMPILED.get(law)
        if loops is not None:
            fault = loops[1](plant.x, d.p, d.ad, d.bd, d.breaks, d.coefs, cp, cstate, refs, start,
                             plant.params.control_period_ns, plant.y, strikes, count)
        else:
            fault = _run_heel_strikes(plant.x, d.p, d.ad, d.bd, d.breaks, d.coefs, law, cp, cstate, refs, start,
                                      plant.params.control_period_ns, plant.y, strikes, count)
        if count[0] <= size:
            break
        # more strikes than the buffer (a stride of under 10 cycles): run again with room for all
        plant.x[:], plant.y[:] = x0, y0
        cstate[:] = s0
        size = int(count[0])
    done = n if fault < 0 else fault
    plant.cycle += done
    return strikes[:count[0]].copy(), None if fault < 0 else plant.cycle


def run_open_loop(plant: Plant, commands: np.ndarray, columns: Sequence[int] | None = None) -> ClosedLoopResult:
    """Feed a precomputed command sequence (excitation experiments, lsim checks)."""
    u = np.ascontiguousarray(commands, dtype=np.float64).reshape(-1).copy()
    if not np.all(np.isfinite(u)):
        raise ValueError("open-loop command sequence contains NaN or inf")
    cols, all_columns = _columns(columns)
    record = np.empty((u.size + 1, cols.size))
    d = plant.data
    start = plant.cycle
    _run_open(plant.x, d.p, d.ad, d.bd, d.breaks, d.coefs, start, plant.y, cols, all_columns, record, u)
    plant.cycle += u.size
    return ClosedLoopResult(record, u, plant.params.control_period_ns, None, tuple(int(c) for c in cols), start)


# ---- N parameter sets at once ----------------------------------------------------------------------


@njit(error_model="numpy", parallel=True)
def _run_batch(xs: np.ndarray, ps: np.ndarray, ads: np.ndarray, bds: np.ndarray, breaks_all: np.ndarray,
               coefs_all: np.ndarray, offsets: np.ndarray, law: Any, cparams: np.ndarray, cstates: np.ndarray,
               refs: np.ndarray, k0s: np.ndarray, period_ns: int, ys: np.ndarray, columns: np.ndarray,
               all_columns: bool, records: np.ndarray, commands: np.ndarray, faults: np.ndarray) -> None:
    per_run_refs = refs.shape[0] > 1
    for i in prange(xs.shape[0]):
        b = np.int64(i)  # prange indices may be unsigned; mixing them with int64 gives floats
        o0 = offsets[b]
        o1 = offsets[b + 1]
        r = b if per_run_refs else np.int64(0)
        faults[b] = _run_one(xs[b], ps[b], ads[b], bds[b], breaks_all[o0 + b:o1 + b + 1], coefs_all[o0:o1],
                             law, cparams[b], cstates[b], refs[r], k0s[b], period_ns, ys[b], columns,
                             all_columns, records[b], commands[b])


@dataclass
class BatchResult:
    """N runs: ``outputs[b, k, j]`` (column ``columns[j]``), ``commands[b, k]``.

    A run that faulted (non-finite command) has ``fault_cycles[b] >= 0`` (the cycle offset) and
    NaN outputs/commands after it; the others have -1.
    """

    outputs: np.ndarray
    commands: np.ndarray
    control_period_ns: int
    fault_cycles: np.ndarray
    columns: tuple[int, ...]

    def column(self, index: int) -> np.ndarray:
        """[N, n + 1] array of kernel output ``index`` (a ``kernel.Y_*``)."""
        return self.outputs[:, :, self.columns.index(index)]


def run_closed_loop_batch(plants: Sequence[Plant], law: Any, cparams: np.ndarray, cstates: np.ndarray,
                          references: np.ndarray, columns: Sequence[int] | None = None,
                          threads: int | None = None) -> BatchResult:
    """Step N plants (N parameter sets: sweeps, Monte Carlo), each with its own controller.

    ``cparams[b]`` / ``cstates[b]`` are run b's law parameters and state (``cstates`` is updated in
    place); ``references`` is (n, 2) for all runs or (N, n, 2) per run. The plants are advanced
    like ``run_closed_loop`` advances one; they must share the control period (the same cycle
    index means the same time). ``columns`` selects recorded outputs (memory: N x (n+1) x columns
    doubles). ``threads`` caps numba's worker threads (default: all). The result equals N calls
    of ``run_closed_loop`` bit for bit (same loop body, same kernel).
    """
    plants = list(plants)
    if not plants:
        raise ValueError("run_closed_loop_batch needs at least one plant")
    period_ns = plants[0].params.control_period_ns
    for i, pl in enumerate(plants):
        if pl.params.control_period_ns != period_ns:
            raise ValueError(f"plant {i} has control period {pl.params.control_period_ns} ns, plant 0 has "
                             f"{period_ns} ns: a batch must share the control period")
    nb = len(plants)
    cp = np.ascontiguousarray(cparams, dtype=np.float64)
    cs = np.ascontiguousarray(cstates, dtype=np.float64)
    if cp.ndim != 2 or cp.shape[0] != nb or cs.ndim != 2 or cs.shape[0] != nb:
        raise ValueError(f"cparams and cstates must be 2-D with one row per plant ({nb}), got {cp.shape} and "
                         f"{cs.shape}")
    refs = np.ascontiguousarray(references, dtype=np.float64)
    if refs.ndim == 2:
        refs = refs[None]
    if refs.ndim != 3 or refs.shape[2] != 2 or refs.shape[0] not in (1, nb):
        raise ValueError(f"references must be (n, 2) or ({nb}, n, 2), got {np.shape(references)}")
    n = refs.shape[1]
    cols, all_columns = _columns(columns)
    xs = np.stack([pl.x for pl in plants])
    ys = np.stack([pl.y for pl in plants])
    ps = np.stack([pl.data.p for pl in plants])
    ads = np.stack([pl.data.ad for pl in plants])
    bds = np.stack([pl.data.bd for pl in plants])
    # Gait profiles may differ in length: concatenate, run b uses intervals offsets[b]:offsets[b+1]
    # (and its breaks at the same offsets shifted by b, one more break than intervals).
    n_int = np.array([pl.data.coefs.shape[0] for pl in plants], dtype=np.int64)
    offsets = np.zeros(nb + 1, dtype=np.int64)
    offsets[1:] = np.cumsum(n_int)
    breaks_all = np.ascontiguousarray(np.concatenate([pl.data.breaks for pl in plants]))
    coefs_all = np.ascontiguousarray(np.concatenate([pl.data.coefs for pl in plants]))
    k0s = np.array([pl.cycle for pl in plants], dtype=np.int64)
    records = np.full((nb, n + 1, cols.size), np.nan)
    commands = np.full((nb, n), np.nan)
    faults = np.full(nb, -1, dtype=np.int64)
    previous_threads = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    try:
        _run_batch(xs, ps, ads, bds, breaks_all, coefs_all, offsets, law, cp, cs, refs, k0s, period_ns, ys,
                   cols, all_columns, records, commands, faults)
    finally:
        numba.set_num_threads(previous_threads)
    for b, pl in enumerate(plants):
        pl.x[:] = xs[b]
        pl.y[:] = ys[b]
        pl.cycle += n if faults[b] < 0 else int(faults[b])
    if cstates is not cs:
        np.copyto(cstates, cs)
    return BatchResult(records, commands, period_ns, faults, tuple(int(c) for c in cols))
