"""The data of one identification run as aligned numpy arrays, from a bag or an offline run.

Everything the fits need is one sample per control cycle k, stamp ``k * period``:

* the measurement of /jlo/state stamped k (theta_m, theta_e, dtheta_m, dtheta_e, tau_m, tau_s);
* the motor velocity command that answered it (/jlo/command stamped k), i.e. the setpoint the
  drive held from cycle k to k+1 (ZOH);
* optionally the plant's limit bits of the step k-1 -> k (/jlo/plant/internals, plant only);
* optionally the experiment description the excite node published (/jlo/ident/experiment);
* optionally, from a device on its own clock (the hardware bridge, /jlo/device/cycle), which of
  the device's cycles each state is and the setpoint its drive held while it was reached: the fits
  then take the samples on the device's clock (:mod:`jlo_ident.device_clock`).

:func:`load_runs` is the only place that touches a bag: it goes through the bag library's reader
(``jlo_msgs_py.bag.BagReader``, docs/bags.md) and turns its errors into
:class:`jlo_ident.errors.BagError` / :class:`MissingTopicError` with one-line messages.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jlo_msgs_py import topics

from .errors import BagError, DataError, MissingTopicError

ProgressFn = Callable[[float, str], None]
READ_WINDOWS = 40  # a long bag is read in this many time windows, so that progress can be shown
PROGRESS_MIN_MESSAGES = 50_000  # bags with fewer messages are read in one go


@dataclass
class RunData:
    """Aligned per-cycle arrays of one run (see the module docstring). Units SI."""

    source: str
    stamp_ns: np.ndarray
    theta_m: np.ndarray
    theta_e: np.ndarray
    dtheta_m: np.ndarray
    dtheta_e: np.ndarray
    tau_m: np.ndarray
    tau_s: np.ndarray
    command: np.ndarray
    limit_flags: np.ndarray | None = None
    marker: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)
    device_cycle: np.ndarray | None = None  # the device's own cycle counter of each state (nan: unknown)
    device_setpoint: np.ndarray | None = None  # the setpoint the device's drive held while it was reached
    device_setpoint_cycle: np.ndarray | None = None  # the first device cycle of that setpoint
    # on the device's clock (jlo_ident.device_clock): the cycles never read, filled [bool]
    filled: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.stamp_ns.size)

    @property
    def period_ns(self) -> int:
        return int(np.median(np.diff(self.stamp_ns))) if self.n > 1 else 0

    @property
    def sample_rate_hz(self) -> float:
        return 1e9 / self.period_ns

    @property
    def duration_s(self) -> float:
        return self.n * self.period_ns * 1e-9

    def slice(self, start: int, stop: int) -> RunData:
        sl = slice(start, stop)
        return RunData(self.source, self.stamp_ns[sl], self.theta_m[sl], self.theta_e[sl], self.dtheta_m[sl],
                       self.dtheta_e[sl], self.tau_m[sl], self.tau_s[sl], self.command[sl],
                       None if self.limit_flags is None else self.limit_flags[sl], self.marker, list(self.notes),
                       None if self.device_cycle is None else self.device_cycle[sl],
                       None if self.device_setpoint is None else self.device_setpoint[sl],
                       None if self.device_setpoint_cycle is None else self.device_setpoint_cycle[sl],
                       None if self.filled is None else self.filled[sl])


def run_from_arrays(source: str, state_stamp_ns: np.ndarray, measurement: np.ndarray,
                    command_stamp_ns: np.ndarray, command: np.ndarray, *,
                    internals_cycle: np.ndarray | None = None, internals_flags: np.ndarray | None = None,
                    marker: dict[str, Any] | None = None, device: dict[str, np.ndarray] | None = None) -> RunData:
    """Align states and commands by stamp (the command stamped k answers the state stamped k).

    The run ends with the last state that was answered. A state without an answer inside the run
    (a lost message) gets the previous command, as a velocity drive holds its setpoint; more than
    1 % of them is refused. Duplicate commands for one cycle keep the first (the drive's rule).
    ``device``: the /jlo/device/cycle columns (``cycle``, ``device_cycle``, ``device_setpoint_rad_s``,
    ``device_setpoint_cycle``), joined to the states by cycle (a state without one: nan); with them
    neither a gap in the states nor states without a command are refused (the fits take the
    device's cycles and setpoints, :mod:`jlo_ident.device_clock`).
    """
    s_ns = np.asarray(state_stamp_ns, dtype=np.int64)
    meas = np.asarray(measurement, dtype=float)
    c_ns = np.asarray(command_stamp_ns, dtype=np.int64)
    cmd = np.asarray(command, dtype=float)
    if meas.ndim != 2 or meas.shape[1] != 6 or meas.shape[0] != s_ns.size:
        raise DataError(f"{source}: /jlo/state must give 6 values per message, got shape {meas.shape}")
    if s_ns.size < 3:
        raise DataError(f"{source}: too short: {s_ns.size} /jlo/state messages")
    if c_ns.size == 0:
        raise DataError(f"{source}: no /jlo/command messages: nothing was commanded")
    # a state re-sent in lock-step appears twice with the same stamp: keep the first
    s_ns, first = np.unique(s_ns, return_index=True)
    meas = meas[first]
    c_ns_u, c_first = np.unique(c_ns, return_index=True)
    cmd_u = cmd[c_first]
    d = np.diff(s_ns)
    period = int(np.median(d))
    if period <= 0:
        raise DataError(f"{source}: /jlo/state stamps do not advance")
    gaps = np.flatnonzero(d != period)
    notes: list[str] = []
    on_device = device is not None and len(device["cycle"]) > 0
    if gaps.size and on_device:
        # the samples are taken on the device's clock (jlo_ident.device_clock): a lost state is a
        # device cycle never read there, as any other
        notes.append(f"/jlo/state has {gaps.size} gaps in its stamps (lost messages): device cycles never read")
    elif gaps.size:
        # a gap in the states (lost messages) breaks the cycle-by-cycle model: use the longest
        # stretch without one
        edges = np.concatenate(([0], gaps + 1, [s_ns.size]))
        lengths = np.diff(edges)
        j = int(np.argmax(lengths))
        a, b = int(edges[j]), int(edges[j + 1])
        notes.append(f"/jlo/state has {gaps.size} gaps in its stamps; using the longest gap-free stretch "
                     f"({b - a} of {s_ns.size} cycles)")
        s_ns, meas = s_ns[a:b], meas[a:b]
    pos = np.searchsorted(c_ns_u, s_ns)
    pos_c = np.clip(pos, 0, max(c_ns_u.size - 1, 0))
    answered = (pos < c_ns_u.size) & (c_ns_u[pos_c] == s_ns)
    if not answered.any():
        raise DataError(f"{source}: no /jlo/command answers any /jlo/state (stamps do not match: commands "
                        f"{c_ns_u[0]}..{c_ns_u[-1]} ns, states {s_ns[0]}..{s_ns[-1]} ns)")
    first_ans = int(np.flatnonzero(answered)[0])
    last_ans = int(np.flatnonzero(answered)[-1])
    sl = slice(first_ans, last_ans + 1)
    s_ns, meas, answered, pos_c = s_ns[sl], meas[sl], answered[sl], pos_c[sl]
    u = np.where(answered, cmd_u[pos_c], np.nan)
    missing = int((~answered).sum())
    if missing:
        if missing > 0.01 * answered.size and not on_device:  # on the device's clock its setpoints count
            raise DataError(f"{source}: {missing} of {answered.size} states have no /jlo/command (more than 1 %)")
        idx = np.where(answered, np.arange(u.size), 0)
        np.maximum.accumulate(idx, out=idx)
        u = u[idx]
        notes.append(f"{missing} states without a command: the previous command was held")
    flags = None
    if internals_cycle is not None and internals_flags is not None and len(internals_cycle):
        cyc = np.asarray(internals_cycle, dtype=np.int64)
        fl = np.asarray(internals_flags, dtype=float)
        cycles = s_ns // period
        cu, ci = np.unique(cyc, return_index=True)
        p = np.clip(np.searchsorted(cu, cycles), 0, cu.size - 1)
        hit = cu[p] == cycles
        flags = np.where(hit, np.nan_to_num(fl[ci][p]), 0.0).astype(np.int64)
    dev_cycle = dev_setpoint = dev_since = None
    if device is not None and len(device["cycle"]):
        cu, ci = np.unique(np.asarray(device["cycle"], dtype=np.int64), return_index=True)
        p = np.clip(np.searchsorted(cu, s_ns // period), 0, cu.size - 1)
        hit = cu[p] == s_ns // period
        dev_cycle = np.where(hit, np.asarray(device["device_cycle"], dtype=float)[ci][p], np.nan)
        dev_setpoint = np.where(hit, np.asarray(device["device_setpoint_rad_s"], dtype=float)[ci][p], np.nan)
        dev_since = np.where(hit, np.asarray(device["device_setpoint_cycle"], dtype=float)[ci][p], np.nan)
    return RunData(source, s_ns, meas[:, 0].copy(), meas[:, 1].copy(), meas[:, 2].copy(), meas[:, 3].copy(),
                   meas[:, 4].copy(), meas[:, 5].copy(), u, flags, marker, notes, dev_cycle, dev_setpoint,
                   dev_since)


def run_from_offline(source: str, outputs: np.ndarray, commands: np.ndarray, period_ns: int, first_cycle: int = 0,
                     marker: dict[str, Any] | None = None) -> RunData:
    """A run from ``jlo_sim.core.closed_loop`` results (``outputs[k]`` for k = 0..n, ``commands[k]``
    for k = 0..n-1): exactly what a lock-step bag of the same run holds."""
    from jlo_sim.core import kernel as K

    n = commands.size
    y = outputs[:n]
    stamps = (np.arange(n, dtype=np.int64) + first_cycle) * period_ns
    return RunData(source, stamps, y[:, K.Y_THETA_M].copy(), y[:, K.Y_THETA_E].copy(), y[:, K.Y_DTHETA_M].copy(),
                   y[:, K.Y_DTHETA_E].copy(), y[:, K.Y_TAU_M].copy(), y[:, K.Y_TAU_S].copy(),
                   np.asarray(commands, dtype=float).copy(), y[:, K.Y_FLAGS].astype(np.int64), marker)


# ---- bags -------------------------------------------------------------------------------------
def _windows(start_ns: int, end_ns: int, count: int) -> list[tuple[int | None, int | None]]:
    edges = np.linspace(start_ns, end_ns + 1, count + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _read_topic(bag: Any, topic: str, names: tuple[str, ...], windows: list[tuple[int | None, int | None]] | None,
                progress: Callable[[int], None] | None) -> dict[str, np.ndarray]:
    """Columns ``names`` (+ ``stamp_ns``) of ``topic``, window by window when ``windows`` is given."""
    parts: list[dict[str, np.ndarray]] = []
    for w in (windows or [(None, None)]):
        arr = bag.topic_arrays(topic, start_ns=w[0], end_ns=w[1])
        if len(arr):
            cols = {"stamp_ns": arr.stamp_ns if arr.stamp_ns is not None else arr.log_time_ns}
            for name in names:
                if name not in arr:
                    raise DataError(f"{topic} lacks field {name!r} (type {arr.msgtype}): does it follow the "
                                    "topic contract (jlo_msgs_py.topics)?")
                cols[name] = arr[name]
            parts.append(cols)
        if progress is not None:
            progress(len(arr))
    if not parts:
        return {"stamp_ns": np.zeros(0, np.int64), **{n: np.zeros(0) for n in names}}
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _markers(bag: Any) -> list[dict[str, Any]]:
    """The distinct experiment descriptions in the bag (the excite node re-publishes its own once
    per second; one bag may hold several experiments run one after the other), by start."""
    if topics.IDENT_EXPERIMENT not in bag.topics:
        return []
    arr = bag.topic_arrays(topics.IDENT_EXPERIMENT)
    out: dict[tuple[int, str], dict[str, Any]] = {}
    for text in (arr["data"] if len(arr) else []):
        try:
            doc = json.loads(str(text))
            key = (int(doc["first_stamp_ns"]), str(doc["experiment"]))
            int(doc["n_cycles"])
        except (ValueError, KeyError, TypeError):
            continue
        if isinstance(doc, dict):
            out.setdefault(key, doc)
    return [out[k] for k in sorted(out)]


def load_run(path: str | Path, progress: ProgressFn | None = None, internals: bool | str = "auto",
             namespace: str | None = None) -> RunData:
    """The run of a bag that holds one experiment (the first one when it holds several; see
    :func:`load_runs`)."""
    return load_runs(path, progress, internals, namespace)[0]


def load_runs(path: str | Path, progress: ProgressFn | None = None, internals: bool | str = "auto",
              namespace: str | None = None) -> list[RunData]:
    """Read a bag (rosbag2 directory or .mcap) into one :class:`RunData` per experiment.

    Needs /jlo/state and /jlo/command; uses /jlo/ident/experiment and, for the load-side
    experiment (``internals="auto"``) or always (``True``), /jlo/plant/internals (limit bits) when
    present. ``progress(fraction, label)`` is called while reading.

    A bag with the excite node's experiment descriptions gives one run per experiment it holds,
    each cut to that experiment's cycles (what the plant did before, between and after, e.g.
    free-running after its watchdog tripped, is left out); a bag without them gives one run of
    all its answered cycles.

    ``namespace``: the stack's namespace in the bag (``/left`` reads /left/jlo/state ...); None =
    the one namespace that holds jlo/state (``/`` for an un-namespaced bag; a bag with several
    needs it said).
    """
    from jlo_msgs_py.bag import BagReader
    from jlo_msgs_py.bag import errors as bag_errors

    src = str(path)
    try:
        with BagReader(path, namespace=namespace) as bag:
            if namespace is None:
                found = topics.namespaces_of(bag.topics, topics.STATE)
                if len(found) > 1:
                    raise DataError(f"{src}: the bag holds {topics.STATE} of several stacks ({', '.join(found)}): "
                                    "say which with --namespace")
                bag.namespace = found[0] if found else "/"
            have = bag.topics
            name = bag.resolve
            for t in (topics.STATE, topics.COMMAND):
                if t not in have:
                    listing = ", ".join(sorted(have)) or "no topics"
                    raise MissingTopicError(f"{src}: topic {name(t)} is not in the bag (it has: {listing}); the fits "
                                            f"need {name(topics.STATE)} and {name(topics.COMMAND)}")
            if have[topics.STATE].msgtype != "sensor_msgs/msg/JointState":
                raise DataError(f"{src}: {name(topics.STATE)} has type {have[topics.STATE].msgtype}, expected "
                                "sensor_msgs/msg/JointState")
            markers = _markers(bag)
            kinds = {m.get("experiment") for m in markers} or {None}
            # the limit bits only matter for the load side (the plant's load-model bound): read
            # them only for a bag that holds that experiment (they are a third of a plant bag)
            with_internals = topics.PLANT_INTERNALS in have and (
                internals is True or (internals == "auto" and bool(kinds & {"load", None})))
            with_device = topics.DEVICE_CYCLE in have
            wanted = [topics.STATE, topics.COMMAND] + ([topics.PLANT_INTERNALS] if with_internals else []) + (
                [topics.DEVICE_CYCLE] if with_device else [])
            total = sum(have[t].message_count for t in wanted)
            windows = None
            done = [0]
            report: Callable[[int], None] | None = None
            if progress is not None and total >= PROGRESS_MIN_MESSAGES:
                windows = _windows(bag.start_ns, bag.end_ns, READ_WINDOWS)

                def report(k: int) -> None:
                    done[0] += k
                    progress(min(1.0, done[0] / total), f"reading {Path(src).name}")
            state = _read_topic(bag, topics.STATE, ("measurement",), windows, report)
            cmd = _read_topic(bag, topics.COMMAND, ("motor_velocity_command_rad_s",), windows, report)
            ints = None
            dev = None
            if with_device:
                try:
                    dev = _read_topic(bag, topics.DEVICE_CYCLE, topics.DEVICE_CYCLE_FIELDS, windows, report)
                except DataError:
                    dev = None  # another layout: the samples stay on the bridge's clock
            if with_internals and not markers:
                c = cmd["motor_velocity_command_rad_s"]
                if c.size and float(np.nanmax(np.abs(c))) > 0.0:
                    with_internals = False  # the motor moved: not the load-side experiment
            if with_internals:
                try:
                    ints = _read_topic(bag, topics.PLANT_INTERNALS, ("cycle", "limit_flags"), windows, report)
                except DataError:
                    ints = None  # another layout: the limit bits are only a help
    except bag_errors.MissingTopicError as exc:
        raise MissingTopicError(str(exc)) from None
    except bag_errors.BagError as exc:
        raise BagError(f"{src}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    except OSError as exc:
        raise BagError(f"cannot read bag {src}: {exc.strerror or exc}") from None
    if progress is not None and windows is not None:
        progress(1.0, f"reading {Path(src).name}")
    if not len(state["stamp_ns"]):
        raise DataError(f"{src}: {topics.STATE} holds no messages")
    if not markers:
        return [_run(src, state, cmd, ints, None, None, dev)]
    runs: list[RunData] = []
    skipped: list[str] = []
    first_error: DataError | None = None
    for m in markers:
        lo = int(m["first_stamp_ns"])
        period = int(m.get("control_period_ns") or 0) or None
        hi = None if period is None else lo + int(m["n_cycles"]) * period
        try:
            runs.append(_run(src, state, cmd, ints, m, (lo, hi, period), dev))
        except DataError as exc:
            first_error = first_error or exc
            skipped.append(f"the {m.get('experiment')} experiment from stamp {lo} ns is left out: "
                           f"{str(exc).splitlines()[0]}")
    if not runs:
        assert first_error is not None
        raise first_error
    if len(markers) > 1:
        runs[0].notes.insert(0, f"the bag holds {len(markers)} experiments: "
                             + ", ".join(f"{m.get('experiment')} from cycle {m.get('first_cycle')}" for m in markers))
    runs[0].notes.extend(skipped)
    return runs


def _run(src: str, state: dict[str, np.ndarray], cmd: dict[str, np.ndarray], ints: dict[str, np.ndarray] | None,
         marker: dict[str, Any] | None, window: tuple[int, int | None, int | None] | None,
         device: dict[str, np.ndarray] | None = None) -> RunData:
    """run_from_arrays on the messages inside ``window`` = (first stamp, end stamp, period) [ns]."""
    s_ns, c_ns = state["stamp_ns"], cmd["stamp_ns"]
    s_sel: slice | np.ndarray = slice(None)
    c_sel: slice | np.ndarray = slice(None)
    i_sel: slice | np.ndarray = slice(None)
    if window is not None:
        lo, hi, period = window
        top = np.iinfo(np.int64).max if hi is None else hi
        s_sel = (s_ns >= lo) & (s_ns < top)
        c_sel = (c_ns >= lo) & (c_ns < top)
        if ints is not None and period:
            cyc = np.asarray(ints["cycle"], dtype=float)
            i_sel = (cyc >= lo // period) & (cyc < top // period)
    label = src if marker is None else f"{src} ({marker.get('experiment')})"
    return run_from_arrays(label, s_ns[s_sel], state["measurement"][s_sel], c_ns[c_sel],
                           cmd["motor_velocity_command_rad_s"][c_sel],
                           internals_cycle=None if ints is None else ints["cycle"][i_sel],
                           internals_flags=None if ints is None else ints["limit_flags"][i_sel],
                           marker=marker, device=device)
