"""A :class:`~.trace.RunTrace` read back from a bag recorded during a ROS run.

Rows are matched by header stamp (cycle k has stamp ``k * control_period_ns``): /jlo/state,
/jlo/reference, /jlo/command, /jlo/gait/phase and /jlo/plant/internals of cycle k form row k.
In lock-step the plant re-sends an unanswered state, so a stamp may appear more than once; the
copies must be identical (checked) and one is kept. A cycle missing from any of these topics
means the recording is incomplete, which is an error, never a silent gap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from jlo_msgs_py.bag import BagReader

from jlo_msgs_py import topics as T

from .errors import IncompleteRecordingError, RunError
from .trace import RunTrace

PER_CYCLE = (T.STATE, T.REFERENCE, T.COMMAND, T.GAIT_PHASE, T.PLANT_INTERNALS)


def _by_cycle(topic: str, stamps: np.ndarray, columns: np.ndarray, period_ns: int, n: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """(values of cycles 0..n-1, messages per cycle). Repeated stamps must carry the same values."""
    stamps = np.asarray(stamps, dtype=np.int64)
    cycles, rest = np.divmod(stamps, period_ns)
    if np.any(rest):
        bad = int(stamps[np.flatnonzero(rest)[0]])
        raise RunError(f"{topic}: stamp {bad} ns is not a control-cycle stamp (period {period_ns} ns)")
    inside = (cycles >= 0) & (cycles < n)
    cyc = cycles[inside]
    vals = columns[inside]
    counts = np.bincount(cyc, minlength=n)[:n]
    missing = np.flatnonzero(counts == 0)
    if missing.size:
        raise IncompleteRecordingError(f"{topic}: the bag has no message for {missing.size} of cycles 0..{n - 1} "
                       f"(first missing: cycle {int(missing[0])}); the recording is incomplete")
    order = np.argsort(cyc, kind="stable")
    cyc_sorted = cyc[order]
    first = np.searchsorted(cyc_sorted, np.arange(n), side="left")
    out = vals[order][first]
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
                   controllers: tuple[str, ...] = (), namespace: str = "/"
                   ) -> tuple[RunTrace, dict[str, object]]:
    """Read the per-cycle topics of cycles 0..n_cycles-1 from the bag into a trace.

    ``namespace``: the namespace the stack ran in (``/left`` reads ``/left/jlo/state`` ...).

    Returns the trace and a few facts about the recording (messages per topic, repeated
    states, commands per cycle), which the runner reports.
    """
    n = int(n_cycles)
    info: dict[str, object] = {}
    with BagReader(path, namespace=namespace) as bag:
        have = bag.topics
        missing = [bag.resolve(t) for t in PER_CYCLE if t not in have]
        if missing:
            raise RunError(f"bag {path} lacks the topic(s) {', '.join(missing)} (it has: {', '.join(sorted(have))})")
        st = bag.topic_arrays(T.STATE)
        ref = bag.topic_arrays(T.REFERENCE)
        cmd = bag.topic_arrays(T.COMMAND)
        gait = bag.topic_arrays(T.GAIT_PHASE)
        internals = bag.topic_arrays(T.PLANT_INTERNALS)
        switches = bag.topic_arrays(T.SWITCH_EVENTS) if T.SWITCH_EVENTS in have else None
        info["messages"] = {t: bag.topics[t].message_count for t in sorted(have)}
        info["custom_data"] = dict(bag.custom_data)
    meas, st_count = _by_cycle(T.STATE, st.stamp_ns, np.asarray(st["measurement"], float), control_period_ns, n)
    refs, _ = _by_cycle(T.REFERENCE, ref.stamp_ns, np.asarray(ref["reference"], float), control_period_ns, n)
    # A command answers the state of its stamp; two different commands for one cycle would be a
    # drive fault (two sources), which _by_cycle refuses.
    u, cmd_count = _by_cycle(T.COMMAND, cmd.stamp_ns,
                             np.asarray(cmd["motor_velocity_command_rad_s"], float).reshape(-1, 1),
                             control_period_ns, n)
    ph, _ = _by_cycle(T.GAIT_PHASE, gait.stamp_ns,
                      np.column_stack([gait["phase"], gait["stride"]]).astype(float), control_period_ns, n)
    names = ("cycle", "motor_acceleration_rad_s2", "spring_torque_load_side_nm", "limit_flags")
    cols = np.column_stack([np.asarray(internals[c], float) for c in names])
    # internals carry no header: their 'cycle' column is the cycle they belong to
    inner, _ = _by_cycle(T.PLANT_INTERNALS, (cols[:, 0].astype(np.int64) * control_period_ns), cols,
                         control_period_ns, n)
    info["repeated_states"] = int(np.sum(st_count - 1))
    info["commands_per_cycle_max"] = int(cmd_count.max()) if n else 0
    info["commands_per_cycle_min"] = int(cmd_count.min()) if n else 0

    switch_cycles: tuple[int, ...] = ()
    active = np.zeros(n, dtype=np.int64)
    if switches is not None and len(switches):
        # Handovers between two controllers (the manager's "announced" switch); the start of the
        # first controller (from nobody, "immediate") is not a switch, a failed one changed nothing.
        sw = sorted(int(switches["values.cycle"][i]) for i in range(len(switches))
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
        tau_s=meas[:, 5], phase=ph[:, 0], stride=ph[:, 1].astype(np.int64),
        flags=inner[:, 3].astype(np.int64), accel=inner[:, 1], tau_se=inner[:, 2],
        active=active, controllers=controllers or (label,), switch_cycles=switch_cycles, source=str(path),
    )
    return trace, info
