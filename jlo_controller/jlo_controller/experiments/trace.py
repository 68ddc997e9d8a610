"""A run as aligned per-cycle arrays, from the offline core or read back from a bag.

Row ``k`` of a :class:`RunTrace` is control cycle ``k`` (stamp ``k * control_period_ns``): the
state the plant published for the cycle (/jlo/state), the reference for it (/jlo/reference),
the command that answered it (/jlo/command), the gait phase and stride index (/jlo/gait/phase),
and the plant internals published with that state (/jlo/plant/internals: limit bits of the cycle
that ended at this stamp, acceleration, load-side torque). Metrics and plots only ever see a
``RunTrace``, so the ROS path and the offline path are scored by the same code, and comparing
the two is a column-by-column difference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from jlo_sim.core import kernel as K

# Columns compared between the ROS and the offline path (everything a run produces).
COMPARED = ("tau_des", "dtau_des", "command", "theta_m", "theta_e", "dtheta_m", "dtheta_e", "tau_m", "tau_s",
            "phase", "stride", "flags", "accel", "tau_se", "tau_delivered")


@dataclass
class RunTrace:
    label: str
    control_period_ns: int
    stamp_ns: np.ndarray  # int64 [n]
    tau_des: np.ndarray  # reference spring torque [Nm]
    dtau_des: np.ndarray  # its derivative [Nm/s]
    command: np.ndarray  # motor velocity command [rad/s]
    theta_m: np.ndarray
    theta_e: np.ndarray
    dtheta_m: np.ndarray
    dtheta_e: np.ndarray
    tau_m: np.ndarray
    tau_s: np.ndarray  # measured spring torque (loadcell) [Nm]
    phase: np.ndarray  # plant gait phase [0, 1)
    stride: np.ndarray  # stride index (increments at each heel strike)
    flags: np.ndarray  # int64 limit bits (jlo_msgs_py.topics.LIMIT_*)
    accel: np.ndarray  # motor acceleration [rad/s^2]
    tau_se: np.ndarray  # load-side (wearer) torque [Nm]
    # The spring torque the wearer receives, r F_s,m - r F_s,e from the plant's internals (not the
    # loadcell's reading: with realistic sensors that has noise and offset) [Nm]
    tau_delivered: np.ndarray = field(default_factory=lambda: np.zeros(0))
    active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # controller index per row
    controllers: tuple[str, ...] = ()  # labels indexed by ``active``
    switch_cycles: tuple[int, ...] = ()  # first cycle of each newly active controller
    source: str = ""  # 'offline' or the bag path

    def __post_init__(self) -> None:
        if self.tau_delivered.size == 0:
            self.tau_delivered = np.full(self.stamp_ns.size, np.nan)
        if self.active.size == 0:
            self.active = np.zeros(self.stamp_ns.size, dtype=np.int64)
        if not self.controllers:
            self.controllers = (self.label,)

    @property
    def n(self) -> int:
        return int(self.stamp_ns.size)

    @property
    def t_s(self) -> np.ndarray:
        return self.stamp_ns * 1e-9

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = tau_s,des - tau_s (Eq. 5.11)."""
        return self.tau_des - self.tau_s

    def heel_strikes_s(self) -> np.ndarray:
        """Times of the heel strikes inside the run: where the stride index increments, and the first
        sample when the run starts exactly at a heel strike (phase 0)."""
        idx = [int(i) for i in np.flatnonzero(np.diff(self.stride) > 0) + 1]
        if self.n and self.phase[0] == 0.0:
            idx.insert(0, 0)
        return self.t_s[np.asarray(idx, dtype=np.int64)]

    def columns(self) -> dict[str, np.ndarray]:
        return {c: getattr(self, c) for c in COMPARED}

    def head(self, n: int) -> RunTrace:
        """The first ``n`` cycles."""
        kw = {c: getattr(self, c)[:n] for c in COMPARED}
        return RunTrace(self.label, self.control_period_ns, self.stamp_ns[:n], active=self.active[:n],
                        controllers=self.controllers,
                        switch_cycles=tuple(c for c in self.switch_cycles if c < n), source=self.source, **kw)

    def rows(self, keep: np.ndarray) -> RunTrace:
        """The rows where ``keep`` is true (a run on a wall clock whose bag misses some cycles)."""
        kw = {c: getattr(self, c)[keep] for c in COMPARED}
        return RunTrace(self.label, self.control_period_ns, self.stamp_ns[keep], active=self.active[keep],
                        controllers=self.controllers, switch_cycles=self.switch_cycles, source=self.source, **kw)

    def save_npz(self, path: str) -> None:
        arrays: dict[str, Any] = {"stamp_ns": self.stamp_ns, "active": self.active, **self.columns()}
        np.savez_compressed(path, **arrays)


def from_outputs(label: str, control_period_ns: int, outputs: np.ndarray, commands: np.ndarray,
                 references: np.ndarray, k0: int = 0, active: np.ndarray | None = None,
                 controllers: tuple[str, ...] = (), switch_cycles: tuple[int, ...] = ()) -> RunTrace:
    """Build a trace from the offline core's arrays.

    ``outputs[i]`` is the plant output at cycle ``k0 + i`` (``kernel.Y_*``), ``commands[i]`` and
    ``references[i]`` the command and reference of that cycle; rows with a command are kept.
    """
    n = int(commands.shape[0])
    y = outputs[:n]
    refs = np.asarray(references, dtype=float).reshape(-1, 2)[:n]
    stamps = (np.arange(n, dtype=np.int64) + k0) * np.int64(control_period_ns)
    return RunTrace(
        label=label, control_period_ns=control_period_ns, stamp_ns=stamps,
        tau_des=refs[:, 0].copy(), dtau_des=refs[:, 1].copy(), command=np.asarray(commands, float).copy(),
        theta_m=y[:, K.Y_THETA_M].copy(), theta_e=y[:, K.Y_THETA_E].copy(), dtheta_m=y[:, K.Y_DTHETA_M].copy(),
        dtheta_e=y[:, K.Y_DTHETA_E].copy(), tau_m=y[:, K.Y_TAU_M].copy(), tau_s=y[:, K.Y_TAU_S].copy(),
        phase=y[:, K.Y_PHASE].copy(), stride=y[:, K.Y_STRIDE].astype(np.int64),
        flags=y[:, K.Y_FLAGS].astype(np.int64), accel=y[:, K.Y_ACCEL].copy(), tau_se=y[:, K.Y_TAU_SE].copy(),
        tau_delivered=y[:, K.Y_TAU_SM] - y[:, K.Y_TAU_SE],
        active=np.zeros(n, dtype=np.int64) if active is None else np.asarray(active, dtype=np.int64)[:n],
        controllers=controllers or (label,), switch_cycles=switch_cycles, source="offline",
    )


@dataclass
class Agreement:
    """Column-wise max |ROS - offline| over the common cycles."""

    cycles: int
    max_abs_diff: dict[str, float]
    length_ros: int
    length_offline: int
    switch_cycles_ros: tuple[int, ...] = ()
    switch_cycles_offline: tuple[int, ...] = ()

    @property
    def worst(self) -> float:
        return max(self.max_abs_diff.values()) if self.max_abs_diff else math.nan

    @property
    def agree(self) -> bool:
        """Same numbers in lock-step: bit-identical (the same step function runs in both paths)."""
        return (self.cycles > 0 and self.length_ros == self.length_offline and self.worst == 0.0
                and self.switch_cycles_ros == self.switch_cycles_offline)

    def summary(self) -> str:
        worst_col = max(self.max_abs_diff, key=lambda c: self.max_abs_diff[c]) if self.max_abs_diff else "-"
        verdict = "agree" if self.agree else "DISAGREE"
        text = (f"ROS and offline paths {verdict}: max |diff| = {self.worst:.3g} over {self.cycles} cycles "
                f"(worst column: {worst_col})")
        if self.length_ros != self.length_offline:
            text += f"; lengths differ: ROS {self.length_ros}, offline {self.length_offline} cycles"
        if self.switch_cycles_ros != self.switch_cycles_offline:
            text += f"; switch cycles differ: ROS {self.switch_cycles_ros}, offline {self.switch_cycles_offline}"
        return text

    def as_dict(self) -> dict:
        return {"agree": self.agree, "cycles": self.cycles, "max_abs_diff": self.max_abs_diff,
                "worst": self.worst, "length_ros": self.length_ros, "length_offline": self.length_offline,
                "switch_cycles_ros": list(self.switch_cycles_ros),
                "switch_cycles_offline": list(self.switch_cycles_offline)}


def compare(ros: RunTrace, offline: RunTrace) -> Agreement:
    n = min(ros.n, offline.n)
    diffs: dict[str, float] = {}
    if n and not np.array_equal(ros.stamp_ns[:n], offline.stamp_ns[:n]):
        diffs["stamp_ns"] = float(np.max(np.abs(ros.stamp_ns[:n] - offline.stamp_ns[:n])))
    for c in COMPARED:
        a = np.asarray(getattr(ros, c)[:n], dtype=float)
        b = np.asarray(getattr(offline, c)[:n], dtype=float)
        both_nan = np.isnan(a) & np.isnan(b)
        d = np.where(both_nan, 0.0, np.abs(a - b))
        diffs[c] = float(np.nanmax(np.where(np.isnan(d), np.inf, d))) if n else 0.0
    return Agreement(n, diffs, ros.n, offline.n, tuple(ros.switch_cycles), tuple(offline.switch_cycles))
