"""A run on the device's own clock: one sample per device cycle, paired with the setpoint the
device's drive held.

The fits assume one sample per control cycle, the command of sample k held from sample k to k+1
(ZOH). The simulated plant steps on the cycles of its own ``jlo/state``, so its bags are that
already. A device that cycles on its own clock (a TwinCAT PLC behind the ADS bridge) is read by
the bridge on the bridge's clock: two clocks that are not synchronised, so a bridge cycle may read
one PLC cycle twice (a duplicate sample), skip one (a gap), and a bridge command may be applied
for two PLC cycles or for none. Fitted as they are, such data distort a step: an overshoot seen a
cycle late, a plateau a cycle longer (the motor fit's omega_n and zeta off by several percent).

``jlo/device/cycle`` says, for every ``jlo/state``, which PLC cycle it is (the PLC task's cycle
counter), the setpoint the PLC's drive held while that state was reached (the PLC's own record of
what it applied, after its clamps and quick stop) and the first PLC cycle of that setpoint.
:func:`on_device_clock` rebuilds the run on that clock:

* sample n = the state of PLC cycle n; its command = the setpoint held from n to n + 1 (read with
  PLC cycle n + 1, or, for a cycle never read, from the next read's setpoint and its first cycle:
  exact unless the setpoint changed twice inside one gap, e.g. a quick-stop ramp);
* a PLC cycle read twice keeps its first read;
* a PLC cycle never read is filled (ASSUMPTIONS, beyond the thesis; gaps are 1-3 cycles on a
  loaded machine): the positions and torques linearly between their neighbours; each velocity by
  the quadratic in time through the velocities on both sides whose integral over the gap is the
  position's change (the velocity is the position's derivative: Simpson's rule for one missing
  cycle; a linear fill missed the motor's step transients by up to 6 rad/s where this misses by
  0.3, tests/test_ads_device_clock.py). The gaps are counted in the run's notes, and the filled
  cycles marked (``RunData.filled``): the motor fit leaves out a step with more than
  :data:`MAX_FILL_IN_STEP` of them in a row (a stalled recorder's dozens of cycles are no step
  response; :func:`drop_steps_with_long_fills`).

Stamps become ``n * period`` (the PLC's cycle time is the control period: the contract). Pure:
no rclpy.
"""

from __future__ import annotations

import numpy as np

from .errors import DataError
from .rundata import RunData

MEASUREMENTS = ("theta_m", "theta_e", "dtheta_m", "dtheta_e", "tau_m", "tau_s")
VELOCITY_OF = {"dtheta_m": "theta_m", "dtheta_e": "theta_e"}
MAX_FILL_IN_STEP = 3  # ASSUMPTION: cycles in a row a step record may have filled (1-3 on a loaded machine)


def run_lengths(mask: np.ndarray) -> np.ndarray:
    """Per sample: the length of the run of True it belongs to (0 where False)."""
    m = np.concatenate(([False], mask, [False]))
    d = np.diff(m.astype(np.int8))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    out = np.zeros(mask.size, np.int64)
    for a, b in zip(starts, stops, strict=True):
        out[a:b] = b - a
    return out


def drop_steps_with_long_fills(command: np.ndarray, velocity: np.ndarray, filled: np.ndarray,
                               records: list) -> tuple[np.ndarray, np.ndarray, int]:
    """``command``/``velocity`` without the windows of the step ``records`` (``StepRecord`` s) that
    hold more than MAX_FILL_IN_STEP filled cycles in a row; and how many were left out. The motor
    experiment's records tile its schedule (rest, step, rest), so a window cut out leaves rest
    against rest."""
    long = run_lengths(filled) > MAX_FILL_IN_STEP
    keep = np.ones(command.size, bool)
    dropped = 0
    for r in records:
        a, b = r.start_index, r.start_index + r.command.size
        if long[a:b].any():
            keep[a:b] = False
            dropped += 1
    return command[keep], velocity[keep], dropped


def _fill_velocity(v: np.ndarray, theta: np.ndarray, cycles: np.ndarray, c0: int, dt: float) -> None:
    """In place: in each gap of ``cycles`` the quadratic through the velocities on both sides whose
    integral over the gap is the change of ``theta`` (module docstring); ``v``/``theta`` indexed
    from cycle ``c0``."""
    for j in np.flatnonzero(np.diff(cycles) > 1):
        a, b = int(cycles[j]) - c0, int(cycles[j + 1]) - c0
        if b >= v.size:
            break
        length = (b - a) * dt
        va, vb = v[a], v[b]
        k = 6.0 * (theta[b] - theta[a] - 0.5 * length * (va + vb)) / length**3
        t = np.arange(1, b - a) * dt
        v[a + 1:b] = va + (vb - va) * t / length + k * t * (length - t)


def _since(run: RunData, rows: np.ndarray, cycles: np.ndarray) -> np.ndarray:
    """The first device cycle of each read's setpoint (the cycle before the read where unknown)."""
    if run.device_setpoint_cycle is None:
        return cycles - 1
    since = run.device_setpoint_cycle[rows]
    return np.where(np.isfinite(since), since, cycles - 1).astype(np.int64)


def _setpoints(values: np.ndarray, since: np.ndarray, cycles: np.ndarray) -> tuple[np.ndarray, int]:
    """The setpoint held over each cycle from ``cycles[0]`` to ``cycles[-1] - 1``: read i (of cycle
    ``cycles[i]``) gives ``values[i]``, held since cycle ``since[i]``; the cycles of a gap before
    that keep the previous read's value. Returns them and how many cycles that assumption filled."""
    c0 = int(cycles[0])
    u = np.empty(int(cycles[-1]) - c0)
    held = 0
    for i in range(1, cycles.size):
        lo, c = int(cycles[i - 1]), int(cycles[i])  # u[lo - 1] came with read i - 1
        start = min(max(lo, int(since[i])), c - 1)
        u[start - c0:c - c0] = values[i]
        if start > lo:
            u[lo - c0:start - c0] = values[i - 1]
            held += start - lo
    return u, held


def has_device_clock(run: RunData) -> bool:
    return run.device_cycle is not None and bool(np.isfinite(run.device_cycle).any())


def on_device_clock(run: RunData) -> RunData:
    """``run`` with one sample per device cycle (module docstring); raises DataError when fewer
    than 3 device cycles are known."""
    assert run.device_cycle is not None and run.device_setpoint is not None
    known = np.isfinite(run.device_cycle) & np.isfinite(run.device_setpoint)
    c_all = run.device_cycle[known].astype(np.int64)
    if c_all.size < 3:
        raise DataError(f"{run.source}: {c_all.size} states carry the device's cycle (jlo/device/cycle)")
    if np.any(np.diff(c_all) < 0):  # the device restarted its counter: keep the longest rising stretch
        edges = np.concatenate(([0], np.flatnonzero(np.diff(c_all) < 0) + 1, [c_all.size]))
        j = int(np.argmax(np.diff(edges)))
        sel = np.zeros(c_all.size, bool)
        sel[edges[j]:edges[j + 1]] = True
    else:
        sel = np.ones(c_all.size, bool)
    rows = np.flatnonzero(known)[sel]
    c_read = c_all[sel]
    cycles, first = np.unique(c_read, return_index=True)  # a cycle read twice: its first read
    rows = rows[first]
    twice = int(c_read.size - cycles.size)
    c0, c1 = int(cycles[0]), int(cycles[-1])
    n = np.arange(c0, c1, dtype=np.int64)  # the last cycle has no setpoint after it
    if n.size < 3:
        raise DataError(f"{run.source}: the device's cycles span only {n.size + 1} cycles")
    full = np.arange(c0, c1 + 1, dtype=np.int64)
    cols = {name: np.interp(full, cycles, getattr(run, name)[rows]) for name in MEASUREMENTS}
    period = run.period_ns
    for v, theta in VELOCITY_OF.items():
        _fill_velocity(cols[v], cols[theta], cycles, c0, period * 1e-9)
    cols = {name: c[:n.size] for name, c in cols.items()}
    u, held = _setpoints(run.device_setpoint[rows], _since(run, rows, cycles), cycles)
    missing = int(n.size + 1 - cycles.size)
    gaps = int(np.count_nonzero(np.diff(cycles) > 1))
    longest = int(np.max(np.diff(cycles))) - 1 if cycles.size > 1 else 0
    notes = list(run.notes)
    notes.append(f"on the device's clock (jlo/device/cycle): {n.size} device cycles {c0}..{c1 - 1}, the commands "
                 f"the setpoints its drive held; {twice} read twice (the first kept), {missing} never read in "
                 f"{gaps} gaps (longest {longest}: measurements interpolated; {held} setpoints taken as unchanged "
                 "across a gap)")
    filled = np.ones(n.size, bool)
    filled[cycles[cycles < c1] - c0] = False
    return RunData(run.source, n * period, cols["theta_m"], cols["theta_e"], cols["dtheta_m"], cols["dtheta_e"],
                   cols["tau_m"], cols["tau_s"], u, None, run.marker, notes, filled=filled)
