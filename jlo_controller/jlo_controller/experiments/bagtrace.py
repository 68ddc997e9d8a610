"""A :class:`~.trace.RunTrace` read back from a bag recorded during a ROS run.

Rows are matched by header stamp (cycle k has stamp ``k * control_period_ns``): /jlo/state,
/jlo/reference, /jlo/command, /jlo/gait/phase and /jlo/plant/internals of cycle k form row k.
In lock-step the plant re-sends an unanswered state, so a stamp may appear more than once; the
copies must be identical (checked) and one is kept. A cycle missing from any of these topics
means the recording is incomplete, which is an error, never a silent gap.

A bag without the simulator-only topics (``topics.SIM_ONLY``: a plant that is not our simulator,
e.g. the hardware bridge) is read too: the gait phase and stride then come from the phase
estimator core run on the recorded ankle angle and velocity (:mod:`..core.phase_estimator`, the
numbers ``ros2 run jlo_controller phase_estimator`` would publish), the limit bits are 0 (not
measured), the motor acceleration and the load-side torque NaN. ``info["sim_only_missing"]`` lists
what was missing. A run on a plant's wall clock (``gaps_allowed``) may miss cycles: rows without
a state or a reference are left out, a cycle without a command has NaN (both counted in ``info``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from jlo_msgs_py.bag import BagReader

from jlo_msgs_py import topics as T

from .errors import IncompleteRecordingError, RunError
from .trace import RunTrace

PER_CYCLE = (T.STATE, T.REFERENCE, T.COMMAND, T.GAIT_PHASE, T.PLANT_INTERNALS)


def _by_cycle(topic: str, stamps: np.ndarray, columns: np.ndarray, period_ns: int, n: int, k0: int = 0,
              gaps_allowed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(values of cycles k0..k0+n-1, messages per cycle). Repeated stamps must carry the same values.
    A cycle without a message is an error, or with ``gaps_allowed`` a row of NaN (count 0)."""
    stamps = np.asarray(stamps, dtype=np.int64)
    cycles, rest = np.divmod(stamps, period_ns)
    if np.any(rest):
        bad = int(stamps[np.flatnonzero(rest)[0]])
        raise RunError(f"{topic}: stamp {bad} ns is not a control-cycle stamp (period {period_ns} ns)")
    cycles = cycles - k0
    inside = (cycles >= 0) & (cycles < n)
    cyc = cycles[inside]
    vals = columns[inside]
    counts = np.bincount(cyc, minlength=n)[:n]
    missing = np.flatnonzero(counts == 0)
    if missing.size and not gaps_allowed:
        raise IncompleteRecordingError(f"{topic}: the bag has no message for {missing.size} of cycles "
                                       f"{k0}..{k0 + n - 1} (first missing: cycle {k0 + int(missing[0])}); "
                                       "the recording is incomplete")
    order = np.argsort(cyc, kind="stable")
    cyc_sorted = cyc[order]
    first = np.minimum(np.searchsorted(cyc_sorted, np.arange(n), side="left"), max(cyc_sorted.size - 1, 0))
    out = vals[order][first] if cyc_sorted.size else np.full((n, columns.shape[1]), np.nan)
    if missing.size:
        out = out.astype(float)
        out[missing] = np.nan
    if np.any(counts > 1):
        # every copy of a cycle must equal the kept one (re-sent states are the same message)
        again = vals[order]
        same = np.all((again == out[cyc_sorted]) | (np.isnan(again) & np.isnan(out[cyc_sorted])), axis=1)
        if not np.all(same):
            k = int(cyc_sorted[np.flatnonzero(~same)[0]])
            raise RunError(f"{topic}: cycle {k} was published twice with different values (another ROS graph on "
                           "this ROS_DOMAIN_ID? the runner picks a free one when ROS_DOMAIN_ID is unset)")
    return out, counts


def trace_from_bag(path: str | Path, label: str, control_period_ns: int, n_cycles: int,
                   controllers: tuple[str, ...] = (), namespace: str = "/", first_cycle: int = 0,
                   gaps_allowed: bool = False) -> tuple[RunTrace, dict[str, object]]:
    """Read the per-cycle topics of cycles first_cycle .. first_cycle+n_cycles-1 from the bag into
    a trace (row 0 = ``first_cycle``, its time 0: the trace's stamps are relative to it).

    ``namespace``: the namespace the stack ran in (``/left`` reads ``/left/jlo/state`` ...).
    Without the simulator-only topics, and with ``gaps_allowed``: see the module docstring.

    Returns the trace and a few facts about the recording (messages per topic, repeated
    states, commands per cycle), which the runner reports.
    """
    n = int(n_cycles)
    k0 = int(first_cycle)
    info: dict[str, object] = {}
    with BagReader(path, namespace=namespace) as bag:
        have = bag.topics
        missing = [bag.resolve(t) for t in PER_CYCLE if t not in have and t not in T.SIM_ONLY]
        if missing:
            raise RunError(f"bag {path} lacks the topic(s) {', '.join(missing)} (it has: {', '.join(sorted(have))})")
        optional = [t for t in (T.GAIT_PHASE, T.PLANT_INTERNALS, T.SWITCH_EVENTS, T.DIAGNOSTICS) if t in have]
        read = bag.arrays(T.STATE, T.REFERENCE, T.COMMAND, *optional)  # one pass over the file
        st, ref, cmd = read[T.STATE], read[T.REFERENCE], read[T.COMMAND]
        gait, internals, switches, diag = (read[t] if t in have else None
                                           for t in (T.GAIT_PHASE, T.PLANT_INTERNALS, T.SWITCH_EVENTS, T.DIAGNOSTICS))
        info["messages"] = {t: bag.topics[t].message_count for t in sorted(have)}
        info["custom_data"] = dict(bag.custom_data)
    info["sim_only_missing"] = [t for t in PER_CYCLE if t in T.SIM_ONLY and t not in have]
    by = dict(period_ns=control_period_ns, n=n, k0=k0, gaps_allowed=gaps_allowed)
    st_all = np.asarray(st["measurement"], float)
    meas, st_count = _by_cycle(T.STATE, st.stamp_ns, st_all, **by)  # type: ignore[arg-type]
    refs, ref_count = _by_cycle(T.REFERENCE, ref.stamp_ns, np.asarray(ref["reference"], float),
                                **by)  # type: ignore[arg-type]
    # A command answers the state of its stamp; two different commands for one cycle would be a
    # drive fault (two sources), which _by_cycle refuses.
    u, cmd_count = _by_cycle(T.COMMAND, cmd.stamp_ns,
                             np.asarray(cmd["motor_velocity_command_rad_s"], float).reshape(-1, 1),
                             **by)  # type: ignore[arg-type]
    if gait is not None:
        ph, _ = _by_cycle(T.GAIT_PHASE, gait.stamp_ns, np.column_stack([gait["phase"], gait["stride"]]).astype(float),
                          **by)  # type: ignore[arg-type]
    else:
        ph = _estimated_phase(st.stamp_ns, st_all, control_period_ns, n, k0)
    if internals is not None:
        names = ("cycle", "motor_acceleration_rad_s2", "spring_torque_load_side_nm", "limit_flags",
                 "spring_torque_motor_side_nm")
        cols = np.column_stack([np.asarray(internals[c], float) for c in names])
        # internals carry no header: their 'cycle' column is the cycle they belong to
        inner, _ = _by_cycle(T.PLANT_INTERNALS, (cols[:, 0].astype(np.int64) * control_period_ns), cols,
                             **by)  # type: ignore[arg-type]
    else:  # not measured: no limit bits, no acceleration or wearer torque
        inner = np.column_stack([np.zeros(n), np.full(n, np.nan), np.full(n, np.nan), np.zeros(n), np.full(n, np.nan)])
    keep = (st_count > 0) & (ref_count > 0)
    info["cycles_without_state"] = int(np.sum(st_count == 0))
    info["cycles_without_reference"] = int(np.sum(ref_count == 0))
    info["cycles_without_command"] = int(np.sum(keep & (cmd_count == 0)))
    info["repeated_states"] = int(np.sum(np.maximum(st_count - 1, 0)))
    info["commands_per_cycle_max"] = int(cmd_count.max()) if n else 0
    info["commands_per_cycle_min"] = int(cmd_count[keep].min()) if keep.any() else 0
    info["late_plans"] = _late_plans(diag)

    switch_cycles: tuple[int, ...] = ()
    active = np.zeros(n, dtype=np.int64)
    if switches is not None and len(switches):
        # Handovers between two controllers (the manager's "announced" switch); the start of the
        # first controller (from nobody, "immediate") is not a switch, a failed one changed nothing.
        sw = sorted(int(switches["values.cycle"][i]) - k0 for i in range(len(switches))
                    if str(switches["values.from"][i]) and str(switches["values.status"][i]) == "announced")
        switch_cycles = tuple(sw)
        for c in sw:
            active[c:] += 1
        keys = ("from", "to", "cycle", "status", "requested_at_cycle")
        info["switch_events"] = [{k: str(switches[f"values.{k}"][i]) for k in keys if f"values.{k}" in switches}
                                 for i in range(len(switches))]
    trace = RunTrace(
        label=label, control_period_ns=control_period_ns,
        stamp_ns=np.arange(n, dtype=np.int64) * np.int64(control_period_ns),
        tau_des=refs[:, 0], dtau_des=refs[:, 1], command=u[:, 0],
        theta_m=meas[:, 0], theta_e=meas[:, 1], dtheta_m=meas[:, 2], dtheta_e=meas[:, 3], tau_m=meas[:, 4],
        tau_s=meas[:, 5], phase=ph[:, 0], stride=_strides(ph[:, 1]),
        flags=np.nan_to_num(inner[:, 3]).astype(np.int64), accel=inner[:, 1], tau_se=inner[:, 2],
        tau_delivered=inner[:, 4] - inner[:, 2],
        active=active, controllers=controllers or (label,), switch_cycles=switch_cycles, source=str(path),
    )
    if not keep.all():
        trace = trace.rows(keep)
    return trace, info


def _strides(stride: np.ndarray) -> np.ndarray:
    """Stride indices as int64; the NaN of an estimate before its first event take the first index
    (the estimate's first event is a push-off, not a heel strike: no stride starts there)."""
    ok = np.isfinite(stride)
    return np.where(ok, stride, stride[ok][0] if ok.any() else 0.0).astype(np.int64)


def _estimated_phase(stamps: np.ndarray, measurement: np.ndarray, period_ns: int, n: int, k0: int) -> np.ndarray:
    """(phase, stride) of cycles k0..k0+n-1 estimated from the recorded ankle angle and velocity
    (every state of the bag, once per cycle, in stamp order: the estimator warms up before k0)."""
    from ..core.phase_estimator import estimate_phases

    stamps = np.asarray(stamps, dtype=np.int64)
    cycles, first = np.unique(stamps // period_ns, return_index=True)
    est = estimate_phases(cycles * period_ns * 1e-9, measurement[first, 1], measurement[first, 3])
    out = np.full((n, 2), np.nan)
    inside = (cycles >= k0) & (cycles < k0 + n)
    out[cycles[inside] - k0] = est[inside, :2]
    return out


def _late_plans(diag: object) -> dict[str, int]:
    """Per controller that reports them on /diagnostics (``jlo_controller/<kind>``): its last
    ``late_plans`` count (plans that ran as FL+FF because they were late)."""
    out: dict[str, int] = {}
    if diag is None or not len(diag) or "values.late_plans" not in diag:  # type: ignore[arg-type, operator]
        return out
    for name, hw, value in zip(diag["name"], diag["hardware_id"], diag["values.late_plans"],  # type: ignore[index]
                               strict=True):
        if str(name).startswith("jlo_controller/") and str(value):
            out[str(hw)] = max(out.get(str(hw), 0), int(str(value)))
    return out
