"""Run a controller core and a reference on the plant core offline (no ROS).

The compiled path, :func:`jlo_sim.core.closed_loop.run_closed_loop`, runs the plant kernel and
the controller's numba law in one compiled loop; a controller without a compiled law is stepped
from Python with the same plant kernel. In both cases the controller is first ``reset`` from the
plant's current measurement, as the ROS node does when it takes over, and the references are the
ones the reference node would publish for those cycles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import ClosedLoopResult, run_closed_loop
from jlo_sim.core.plant import Plant
from numba import njit

from .base import Controller
from .references import Reference, plant_estimated_phases, plant_gait_phases


@dataclass
class OfflineRun:
    """Outputs ``y[k]`` (k = 0..n, ``kernel.Y_*``), commands and references (k = 0..n-1)."""

    result: ClosedLoopResult
    references: np.ndarray

    @property
    def outputs(self) -> np.ndarray:
        return self.result.outputs

    @property
    def commands(self) -> np.ndarray:
        return self.result.commands

    @property
    def t_s(self) -> np.ndarray:
        return self.result.t_s

    @property
    def tau_s(self) -> np.ndarray:
        return self.result.outputs[:, K.Y_TAU_S]


def phase_in_loop(plant_params: Any, reference: Reference) -> bool:
    """True when the reference of a cycle depends on the closed loop itself: gait-triggered pulses
    (truth or estimate) against the entraining wearer (``gait.mode: entraining``), whose
    phase responds to the torque delivered, so the references cannot be sampled ahead from an
    open-loop copy of the plant. ``simulate`` then computes each cycle's reference inside the loop
    from that cycle's outputs, as the reference node does on /jlo/gait/phase (or
    /jlo/gait/phase_estimate) k."""
    return bool(reference.needs_gait_phase and plant_params.gait.mode == "entraining")


def references_for(plant: Plant, reference: Reference, n_cycles: int, estimator: Any = None) -> np.ndarray:
    """The references of the plant's next ``n_cycles`` cycles, as the reference node publishes them.

    Gait-triggered pulses use the plant's true phase, or with ``pulses.phase_source: estimate``
    the phase estimator's (``estimator``: its parameters, default the defaults), as the reference
    node does on /jlo/gait/phase or /jlo/gait/phase_estimate. Not for :func:`phase_in_loop`
    (the entraining wearer's phase depends on the commands; ``simulate`` handles it)."""
    if phase_in_loop(plant.params, reference):
        raise ValueError("gait-triggered pulses against the entraining wearer depend on the closed loop: "
                         "pass the Reference to simulate(), which computes them cycle by cycle")
    phases = strides = None
    if reference.needs_phase_estimate:
        phases, strides = plant_estimated_phases(plant, n_cycles, estimator)
    elif reference.needs_gait_phase:
        phases, strides = plant_gait_phases(plant, n_cycles)
    return reference.sample(n_cycles, plant.params.control_period_ns, plant.cycle, phases, strides)


def simulate(plant: Plant, controller: Controller, reference: Reference | np.ndarray, n_cycles: int | None = None,
             reset: bool = True, horizon: Callable[[int], np.ndarray | None] | None = None,
             estimator: Any = None) -> OfflineRun:
    """Close the loop for ``n_cycles`` cycles from the plant's current state (the plant advances).

    ``reference`` is a :class:`Reference` or an (n, 2) array of ``[tau_des, dtau_des]`` rows.
    ``horizon(k)``: what /jlo/reference/horizon carries with the reference of cycle k,
    given to a core with ``uses_horizon`` before each update; None = no horizon topic.
    ``estimator``: the phase estimator's parameters for ``pulses.phase_source: estimate``.
    When :func:`phase_in_loop`, the references are computed cycle by cycle from the loop's own
    outputs (:func:`_gait_phase_loop`); the returned run carries them.
    """
    if isinstance(reference, Reference):
        if n_cycles is None:
            raise ValueError("n_cycles is needed with a Reference")
        if phase_in_loop(plant.params, reference):
            if reset:
                controller.reset(plant.y[:K.N_MEAS].copy())
            return _gait_phase_loop(plant, controller, reference, int(n_cycles), estimator)
        refs = references_for(plant, reference, n_cycles, estimator)
    else:
        refs = np.ascontiguousarray(reference, dtype=np.float64).reshape(-1, 2)
        if n_cycles is not None:
            refs = refs[:n_cycles]
    if reset:
        controller.reset(plant.y[:K.N_MEAS].copy())
    if controller.compiled:
        res = run_closed_loop(plant, controller.law, controller.params_array, controller.state, refs)
        return OfflineRun(res, refs)
    return OfflineRun(_python_loop(plant, controller, refs, horizon), refs)


def _python_loop(plant: Plant, controller: Controller, refs: np.ndarray,
                 horizon: Callable[[int], np.ndarray | None] | None = None) -> ClosedLoopResult:
    n = refs.shape[0]
    period_ns = plant.params.control_period_ns
    dt = period_ns * 1e-9
    outputs = np.empty((n + 1, K.N_OUT))
    outputs[0] = plant.y
    commands = np.zeros(n)
    for i in range(n):
        k = plant.cycle
        if controller.uses_horizon:
            controller.set_horizon(k * period_ns, horizon(k) if horizon is not None else None)
        u = float(controller.update(float(k * period_ns) * 1e-9, dt, outputs[i, :K.N_MEAS].copy(), refs[i]))
        if not np.isfinite(u):
            return ClosedLoopResult(outputs[: i + 1], commands[:i], period_ns, plant.cycle)
        commands[i] = u
        outputs[i + 1] = plant.step(u).y
    return ClosedLoopResult(outputs, commands, period_ns)


def _gait_phase_loop(plant: Plant, controller: Controller, reference: Reference, n: int, estimator: Any = None
                     ) -> OfflineRun:
    """The lock-step ROS graph's order per cycle k, stepped from Python: the gait phase and stride
    period of cycle k (the plant's outputs, /jlo/gait/phase k: ``Y_PHASE``, ``Y_STRIDE_PERIOD``; or
    the phase estimator stepped on /jlo/state k, as the ``phase_estimator`` node does), the
    reference of cycle k from them (the reference node's ``Reference.at``), the controller's update
    on state k and reference k, the plant's step. Every call is the one the nodes make, so the
    numbers are those of the ROS graph bit for bit."""
    from .phase_estimator import PhaseEstimator

    period_ns = plant.params.control_period_ns
    dt = period_ns * 1e-9
    est = PhaseEstimator(estimator) if reference.needs_phase_estimate else None
    outputs = np.empty((n + 1, K.N_OUT))
    outputs[0] = plant.y
    commands = np.zeros(n)
    refs = np.zeros((n, 2))
    start = plant.cycle
    for i in range(n):
        k = plant.cycle
        stamp = k * period_ns
        y = outputs[i]
        if est is not None:
            phase, _stride, stride_period = est.update(stamp * 1e-9, y[K.Y_THETA_E], y[K.Y_DTHETA_E])
        else:
            phase, stride_period = float(y[K.Y_PHASE]), float(y[K.Y_STRIDE_PERIOD])
        refs[i] = reference.at(stamp * 1e-9, phase, stride_period)
        if controller.uses_horizon:
            controller.set_horizon(stamp, None)  # no horizon topic for gait-triggered pulses
        u = float(controller.update(float(stamp) * 1e-9, dt, y[:K.N_MEAS].copy(), refs[i]))
        if not np.isfinite(u):
            res = ClosedLoopResult(outputs[: i + 1], commands[:i], period_ns, plant.cycle, start_cycle=start)
            return OfflineRun(res, refs[:i])
        commands[i] = u
        outputs[i + 1] = plant.step(u).y
    return OfflineRun(ClosedLoopResult(outputs, commands, period_ns, start_cycle=start), refs)


# Not cached on disk (as ``closed_loop._run_one``): numba keys a function that takes a law on the
# law's dispatcher object, so a cache entry never matched in another process (each added one more
# to the index), and a later save pickled those entries' dispatchers, rebuilt as temporaries and
# possibly collected by then ("ReferenceError: underlying object has vanished"). Compiling it
# takes 0.1-0.25 s per law and process.
@njit
def _shadow_run(law: Any, outputs: np.ndarray, refs: np.ndarray, k0: int, period_ns: int, params: np.ndarray,
                state: np.ndarray) -> None:
    """A controller running in the background: the law sees every cycle, its command goes nowhere."""
    dt = period_ns * 1e-9
    for i in range(refs.shape[0]):
        t = float((k0 + i) * period_ns) * 1e-9
        law(t, dt, outputs[i, :6], refs[i], params, state)


@dataclass
class SwitchedRun(OfflineRun):
    """An :class:`OfflineRun` with the index of the driving controller per cycle."""

    active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    switch_cycles: tuple[int, ...] = ()


def simulate_switched(plant: Plant, controllers: Sequence[Controller], reference: Reference | np.ndarray,
                      n_cycles: int, switches: Sequence[tuple[int, int]], shadow: bool = True,
                      reset_on_takeover: bool = True) -> SwitchedRun:
    """The offline twin of a live switch: ``controllers[0]`` drives, then ``controllers[j]`` from cycle k
    for every ``(k, j)`` in ``switches`` (absolute cycle numbers, increasing).

    As the controller nodes do: the driving controller is reset from the state of its first cycle
    (``reset_on_takeover``); inactive ones see every cycle in the background when ``shadow`` (their
    state evolves, their commands are discarded) and start from a cleared state, as after configure.
    """
    if isinstance(reference, Reference):
        refs = references_for(plant, reference, n_cycles)
    else:
        refs = np.ascontiguousarray(reference, dtype=np.float64).reshape(-1, 2)[:n_cycles]
    n = refs.shape[0]
    k0 = plant.cycle
    period_ns = plant.params.control_period_ns
    plan = sorted((int(k), int(j)) for k, j in switches)
    for c in controllers:
        c.reset(np.zeros(K.N_MEAS))
    bounds = [k0] + [k for k, _ in plan if k0 < k < k0 + n] + [k0 + n]
    owners = [0] + [j for k, j in plan if k0 < k < k0 + n]
    outputs = np.empty((n + 1, K.N_OUT))
    outputs[0] = plant.y
    commands = np.zeros(n)
    active = np.zeros(n, dtype=np.int64)
    fault: int | None = None
    previous = -1
    for seg in range(len(owners)):
        a, b = bounds[seg] - k0, bounds[seg + 1] - k0
        if b <= a:
            continue
        drv = controllers[owners[seg]]
        if reset_on_takeover and owners[seg] != previous:
            drv.reset(plant.y[:K.N_MEAS].copy())
        previous = owners[seg]
        res = simulate(plant, drv, refs[a:b], reset=False)
        m = res.commands.shape[0]
        outputs[a + 1:a + 1 + m] = res.outputs[1:m + 1]
        commands[a:a + m] = res.commands
        active[a:b] = owners[seg]
        if shadow:
            for j, c in enumerate(controllers):
                if j != owners[seg] and c.compiled:
                    _shadow_run(c.law, outputs[a:a + m], refs[a:a + m], k0 + a, period_ns, c.params_array, c.state)
                elif j != owners[seg]:
                    for i in range(m):
                        c.update(float((k0 + a + i) * period_ns) * 1e-9, period_ns * 1e-9,
                                 outputs[a + i, :K.N_MEAS].copy(), refs[a + i])
        if res.result.fault_cycle is not None:
            fault = res.result.fault_cycle
            outputs = outputs[:a + m + 1]
            commands = commands[:a + m]
            active = active[:a + m]
            break
    result = ClosedLoopResult(outputs, commands, period_ns, fault)
    return SwitchedRun(result, refs[:commands.shape[0]], active, tuple(k for k, _ in plan))
