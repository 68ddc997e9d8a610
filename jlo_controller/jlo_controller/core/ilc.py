"""Iterative learning control: one learning layer shared by ``pd_star_ilc`` and ``fl_ilc``.

The JLO's real torque controller is PD* plus iterative learning (thesis Sec. 1.2: Mahdian et al.
[11] with the ILC of Zhang et al. [13], who report 0.57 Nm RMSE). The thesis gives no learning
law, so everything below is an ASSUMPTION of this project, chosen as the textbook P-type ILC with
a phase lead, a zero-phase Q-filter and forgetting (Bristow, Tharayil, Alleyne 2006, "A survey of
iterative learning control"):

Trials. A trial starts at every *pulse start detected in the reference the controller receives*
(never from the scenario's schedule): the reference rises by more than ``detection_threshold_nm``
above its minimum over the last ``detection_window_s``; the detector re-arms once the reference
is back within the threshold of its pre-pulse value. The learning index n is the number of
control cycles since the latest pulse start; a trial runs until the next start (M cycles, one
pulse period). A trial longer than ``max_trial_s`` (no further pulse) is discarded.

Where the correction acts (series / reference-adjusting ILC). The learned correction c[n] [Nm]
is added to the reference the feedback controller sees, tau'_des = tau_des + c[n], with the rate
d tau'_des/dt = d tau_des/dt + (c[n+1] - c[n]) / dt (used by FL's Eq. 5.8). The feedback loop
from tau_des to tau_s has unit DC gain for both PD* and FL, so the learning gain is
dimensionless and means the same for both.

Learning law, applied once per trial (the trial j that just ended, M cycles long)::

    c_{j+1}[n] = sat( Q{ gamma c_j[n] + L e_j[n + l] } ),   n = 0 .. M-1

with e_j = tau_des - tau_s (the *unmodified* reference, the loadcell torque), L
``learning_gain``, l the ``lead_s`` in cycles (the learning-phase lead: the loop's response to
c[n] shows up in tau_s a few cycles later), gamma the ``forgetting`` factor, sat the bound
``correction_limit_nm``. e_j[n + l] past the trial's end is the start of the next trial (the
update runs l cycles into it): the trial is one period of a repeating pulse train, so the end of
the learned correction -- the cycles just before the next pulse -- learns from the next pulse's
first error, and the loop can learn to start moving *before* a pulse it has seen repeat. That
is what lets a learning controller get below the causal floor of a 20 ms edge; it
relies on the pulses repeating with a stable period (true for time-triggered pulses; with
gait-triggered ones the period follows the stride).

Learning window: c is learned only from the pulse start to some time after it and over some time
before the next start, and is 0 elsewhere: between the pulses the error follows the gait, whose
phase drifts from pulse to pulse (e.g. period 0.975 s vs a 1 s stride), so it does not repeat in
pulse time and learning it would only add last trial's disturbance to this one. With ``window:
period`` (the default) both parts adapt to the pulse period the controller measures: the trial that
ended is M cycles long (start to start, in the reference), and the window is the first
``window_after_start_fraction`` x M cycles and the last ``window_before_start_fraction`` x M
cycles of it, so one set of gains serves any pulse period (or gait-triggered pulses, whose period
follows the stride). ``window: seconds`` keeps the fixed ``window_after_start_s`` and
``window_before_start_s`` instead. The correction's anticipating end is applied at the cycles
before the *predicted* next start, the last measured period after this start.

Q-filter: a 2nd-order Butterworth low-pass at ``q_cutoff_hz`` applied forward and backward
(zero phase, magnitude squared; as ``scipy.signal.filtfilt`` with ``padtype=None``) over the
trial extended *circularly* by ``q_pad_s`` on both sides (the trial is one period), so the ends of
the correction are filtered like its middle. It removes what the loop cannot follow and what the
noise put in; with gamma < 1 and the bound the correction stays bounded whatever the error.

Cost. Per cycle: the detector (a ring of the last references), one lookup, one store; once per
trial the update, O(M) (a few microseconds for a 975-cycle trial, bench/bench_controller.py).
Everything lives in the controller's state vector, so ``reset`` (the node's takeover) clears the
learned correction, and the offline loop and the ROS node run the same compiled code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from jlo_msgs_py.config import param
from jlo_msgs_py.flat_layout import FlatLayout
from numba import njit

# Buffers are sized for the highest control rate the controller node accepts (node.control_rate_hz).
MAX_RATE_HZ = 4000.0
RING = 64  # maximum detection window [cycles]

# ---- parameter vector (offset ``po`` inside the controller's parameter vector) ------------------
_Q = FlatLayout("Q_")
Q_GAIN = _Q.add("Q_GAIN")
Q_LEAD = _Q.add("Q_LEAD")
Q_CUTOFF = _Q.add("Q_CUTOFF")
Q_FORGET = _Q.add("Q_FORGET")
Q_LIMIT = _Q.add("Q_LIMIT")
Q_THRESHOLD = _Q.add("Q_THRESHOLD")
Q_WINDOW = _Q.add("Q_WINDOW")
Q_PAD = _Q.add("Q_PAD")
Q_NBUF = _Q.add("Q_NBUF")
Q_ENABLED = _Q.add("Q_ENABLED")
Q_AFTER = _Q.add("Q_AFTER")
Q_BEFORE = _Q.add("Q_BEFORE")
Q_WINDOW_PERIOD = _Q.add("Q_WINDOW_PERIOD")  # 1: the window's two parts are fractions of the measured period
Q_AFTER_FRACTION = _Q.add("Q_AFTER_FRACTION")
Q_BEFORE_FRACTION = _Q.add("Q_BEFORE_FRACTION")
N_Q = _Q.end()
_Q.check(globals())

# ---- state vector (offset ``so`` inside the controller's state vector) -----------------------------
_I = FlatLayout("I_")
I_INIT = _I.add("I_INIT")  # 1 once the detector has seen a reference
I_ARMED = _I.add("I_ARMED")  # 1: waiting for a pulse start
I_BASE = _I.add("I_BASE")  # pre-pulse reference value [Nm]
I_N = _I.add("I_N")  # cycles since the latest pulse start (-1 before the first)
I_M_PREV = _I.add("I_M_PREV")  # length of the trial waiting for its update (0 = none)
I_M_FF = _I.add("I_M_FF")  # length of the learned correction (0 = none yet)
I_UPDATES = _I.add("I_UPDATES")  # learning updates since the last reset
I_PULSES = _I.add("I_PULSES")  # pulse starts detected since the last reset
I_CORRECTION = _I.add("I_CORRECTION")  # correction applied in the last cycle [Nm]
I_MAX_CORRECTION = _I.add("I_MAX_CORRECTION")  # largest |c| of the learned correction [Nm]
I_RING_POS = _I.add("I_RING_POS")
I_REF = _I.add("I_REF", 2)  # the modified reference handed to the feedback law
I_TRIAL_SSE = _I.add("I_TRIAL_SSE")  # sum of e^2 over the current trial [Nm^2] (for per-pulse RMSE)
I_LAST_TRIAL_RMSE = _I.add("I_LAST_TRIAL_RMSE")  # RMSE of the trial that ended last [Nm]
N_HEADER = _I.end()
_I.check(globals())


def buffer_cycles(max_trial_s: float) -> int:
    return int(math.ceil(max_trial_s * MAX_RATE_HZ)) + 1


def state_size(max_trial_s: float) -> int:
    """Entries the learning layer needs: header, detection ring, correction, two error trials, work."""
    n = buffer_cycles(max_trial_s)
    return N_HEADER + RING + 6 * n


@dataclass(frozen=True)
class ILCParams:
    """The learning layer's parameters (ROS parameters ``ilc.*``); see the module docstring. The gains
    and the window (``learning_gain``, ``lead_s``, ``q_cutoff_hz``, ``forgetting``, ``window_*_fraction``)
    are ``fl_ilc``'s, chosen on the training scenario ``tuning`` and not on the scored pulse run
    (experiments/tuning.py); ``pd_star_ilc`` has its own choice (ilc_controllers.py)."""

    enabled: bool = param(True, doc="learn and apply the correction (false: the plain feedback controller)")
    learning_gain: float = param(0.2, lo=0.0, hi=2.0, doc="L of the learning law [Nm/Nm] (assumption)")
    lead_s: float = param(0.015, lo=0.0, hi=0.2, doc="learning-phase lead l: e[n + l] updates c[n] [s] (assumption)")
    q_cutoff_hz: float = param(15.0, lo=0.0, lo_open=True,
                               doc="cutoff of the zero-phase Q-filter (2nd-order Butterworth, forward and "
                                   "backward) [Hz]; at or above the Nyquist frequency: no filter")
    q_pad_s: float = param(0.2, lo=0.0, hi=2.0, doc="circular extension of the trial for the Q-filter [s]")
    forgetting: float = param(0.99, lo=0.0, hi=1.0, doc="gamma of the learning law (1 = no forgetting)")
    correction_limit_nm: float = param(10.0, lo=0.0, doc="bound of |correction| [Nm]")
    detection_threshold_nm: float = param(0.5, lo=0.0, lo_open=True,
                                          doc="a pulse starts when the reference rises this much above its "
                                              "minimum over the detection window [Nm]")
    detection_window_s: float = param(0.01, lo=0.0, lo_open=True, hi=0.064,
                                      doc="window of the pulse-start detector [s] (at most 64 cycles)")
    max_trial_s: float = param(1.5, lo=0.01, hi=10.0,
                               doc="longest trial (pulse period) learned; a longer one is discarded [s]")
    window: str = param("period", choices=("period", "seconds"),
                        doc="the learning window: 'period' = fractions of the measured pulse period "
                            "(window_*_fraction), 'seconds' = fixed times (window_*_s)")
    window_after_start_fraction: float = param(0.3, lo=0.0, hi=1.0,
                                               doc="window 'period': the correction is learned from the pulse "
                                                   "start over this share of the measured pulse period")
    window_before_start_fraction: float = param(0.05, lo=0.0, hi=1.0,
                                                doc="window 'period': ... and over this share of it before the "
                                                    "next pulse start (learned anticipation); elsewhere it is 0 "
                                                    "(between the pulses the error follows the gait, not the "
                                                    "pulse)")
    window_after_start_s: float = param(0.3, lo=0.0, hi=10.0,
                                        doc="window 'seconds': the correction is learned from the pulse start up "
                                            "to this time after it [s]")
    window_before_start_s: float = param(0.1, lo=0.0, hi=10.0,
                                         doc="window 'seconds': ... and over this time before the next pulse "
                                             "start [s]")


def pack_ilc(p: ILCParams) -> np.ndarray:
    v = np.zeros(N_Q)
    v[Q_GAIN] = p.learning_gain
    v[Q_LEAD] = p.lead_s
    v[Q_CUTOFF] = p.q_cutoff_hz
    v[Q_FORGET] = p.forgetting
    v[Q_LIMIT] = p.correction_limit_nm
    v[Q_THRESHOLD] = p.detection_threshold_nm
    v[Q_WINDOW] = p.detection_window_s
    v[Q_PAD] = p.q_pad_s
    v[Q_NBUF] = float(buffer_cycles(p.max_trial_s))
    v[Q_ENABLED] = 1.0 if p.enabled else 0.0
    v[Q_AFTER] = p.window_after_start_s
    v[Q_BEFORE] = p.window_before_start_s
    v[Q_WINDOW_PERIOD] = 1.0 if p.window == "period" else 0.0
    v[Q_AFTER_FRACTION] = p.window_after_start_fraction
    v[Q_BEFORE_FRACTION] = p.window_before_start_fraction
    return v


@njit(cache=True)
def butterworth2(cutoff_hz: float, dt: float) -> tuple[float, float, float, float, float, bool]:
    """(b0, b1, b2, a1, a2, ok) of the 2nd-order Butterworth low-pass (bilinear, prewarped)."""
    w = math.pi * cutoff_hz * dt
    if not (w < 0.5 * math.pi * 0.999):
        return 1.0, 0.0, 0.0, 0.0, 0.0, False
    k = math.tan(w)
    s2 = math.sqrt(2.0)
    norm = 1.0 / (1.0 + s2 * k + k * k)
    b0 = k * k * norm
    return b0, 2.0 * b0, b0, 2.0 * (k * k - 1.0) * norm, (1.0 - s2 * k + k * k) * norm, True


@njit(cache=True)
def filtfilt2(x: np.ndarray, n: int, b0: float, b1: float, b2: float, a1: float, a2: float) -> None:
    """In place over x[:n]: forward then backward pass of the biquad, each started at its steady state
    for the first input (``scipy.signal.filtfilt(b, a, x, padtype=None)``)."""
    if n <= 0:
        return
    z1 = (1.0 - b0) * x[0]
    z2 = (b2 - a2) * x[0]
    for i in range(n):
        xi = x[i]
        y = b0 * xi + z1
        z1 = b1 * xi - a1 * y + z2
        z2 = b2 * xi - a2 * y
        x[i] = y
    z1 = (1.0 - b0) * x[n - 1]
    z2 = (b2 - a2) * x[n - 1]
    for i in range(n - 1, -1, -1):
        xi = x[i]
        y = b0 * xi + z1
        z1 = b1 * xi - a1 * y + z2
        z2 = b2 * xi - a2 * y
        x[i] = y


@njit(cache=True)
def _learn(dt: float, ip: np.ndarray, po: int, s: np.ndarray, so: int) -> None:
    """The learning law over the trial that ended (module docstring)."""
    nbuf = int(ip[po + Q_NBUF])
    o_ff = so + N_HEADER + RING
    o_prev = o_ff + nbuf
    o_cur = o_prev + nbuf
    o_work = o_cur + nbuf
    m = int(s[so + I_M_PREV])
    m_ff = int(s[so + I_M_FF])
    lead = int(round(ip[po + Q_LEAD] / dt))
    if lead > m - 1:
        lead = m - 1
    gain = ip[po + Q_GAIN]
    gamma = ip[po + Q_FORGET]
    pad = int(round(ip[po + Q_PAD] / dt))
    if pad > m:
        pad = m
    if ip[po + Q_WINDOW_PERIOD] > 0.5:  # fractions of this trial's measured length (the pulse period)
        after = int(round(ip[po + Q_AFTER_FRACTION] * m))
        before = m - int(round(ip[po + Q_BEFORE_FRACTION] * m))
    else:
        after = int(round(ip[po + Q_AFTER] / dt))
        before = m - int(round(ip[po + Q_BEFORE] / dt))
    # x[n] = gamma c[n] + L e[n + lead] inside the learning window (0 outside), written into the
    # work array after a circular head of pad.
    for i in range(m):
        x = 0.0
        if i < after or i >= before:
            j = i + lead
            e = s[o_prev + j] if j < m else s[o_cur + j - m]
            c = s[o_ff + i] if i < m_ff else 0.0
            x = gamma * c + gain * e
        s[o_work + pad + i] = x
    for i in range(pad):
        s[o_work + i] = s[o_work + m + i]  # x[m - pad + i]
        s[o_work + pad + m + i] = s[o_work + pad + i]  # x[i]
    b0, b1, b2, a1, a2, ok = butterworth2(ip[po + Q_CUTOFF], dt)
    work = s[o_work:o_work + m + 2 * pad]
    if ok:
        filtfilt2(work, m + 2 * pad, b0, b1, b2, a1, a2)
    limit = ip[po + Q_LIMIT]
    peak = 0.0
    for i in range(m):
        c = work[pad + i]
        if c > limit:
            c = limit
        elif c < -limit:
            c = -limit
        s[o_ff + i] = c
        if abs(c) > peak:
            peak = abs(c)
    s[so + I_M_FF] = m
    s[so + I_MAX_CORRECTION] = peak
    s[so + I_M_PREV] = 0.0
    s[so + I_UPDATES] += 1.0


@njit(cache=True)
def ilc_reference(dt: float, ref: np.ndarray, ip: np.ndarray, po: int, s: np.ndarray, so: int) -> np.ndarray:
    """Before the feedback law: detect a pulse start, advance the trial index and return the
    modified reference ``[tau_des + c[n], dtau_des + dc/dt]`` (a view into the state vector)."""
    out = s[so + I_REF:so + I_REF + 2]
    out[0] = ref[0]
    out[1] = ref[1]
    tau_des = ref[0]
    if ip[po + Q_ENABLED] < 0.5 or not (math.isfinite(tau_des) and math.isfinite(ref[1])):
        return out
    nbuf = int(ip[po + Q_NBUF])
    o_ring = so + N_HEADER
    o_ff = o_ring + RING
    o_prev = o_ff + nbuf
    o_cur = o_prev + nbuf
    window = int(round(ip[po + Q_WINDOW] / dt))
    if window < 1:
        window = 1
    elif window > RING:
        window = RING
    if s[so + I_INIT] < 0.5:
        s[so + I_INIT] = 1.0
        s[so + I_ARMED] = 1.0
        s[so + I_BASE] = tau_des
        s[so + I_N] = -1.0
        for i in range(RING):
            s[o_ring + i] = tau_des
    pos = int(s[so + I_RING_POS])
    lo = tau_des
    for i in range(window):
        v = s[o_ring + (pos - 1 - i) % RING]
        if v < lo:
            lo = v
    s[o_ring + pos] = tau_des
    s[so + I_RING_POS] = (pos + 1) % RING
    threshold = ip[po + Q_THRESHOLD]
    n = int(s[so + I_N])
    if s[so + I_ARMED] > 0.5 and tau_des - lo > threshold:
        # A pulse starts: the running trial (if complete and not too long) waits for its update.
        s[so + I_ARMED] = 0.0
        s[so + I_BASE] = lo
        s[so + I_PULSES] += 1.0
        if 0 <= n < nbuf - 1:
            m = n + 1
            for i in range(m):
                s[o_prev + i] = s[o_cur + i]
            s[so + I_M_PREV] = m
            s[so + I_LAST_TRIAL_RMSE] = math.sqrt(s[so + I_TRIAL_SSE] / m)
        else:
            s[so + I_M_PREV] = 0.0
        s[so + I_TRIAL_SSE] = 0.0
        n = 0
    elif n >= 0:
        n += 1
        if s[so + I_ARMED] < 0.5 and tau_des - s[so + I_BASE] <= threshold:
            s[so + I_ARMED] = 1.0
    s[so + I_N] = n
    m_ff = int(s[so + I_M_FF])
    c = 0.0
    dc = 0.0
    if 0 <= n < m_ff:
        c = s[o_ff + n]
        nxt = s[o_ff + n + 1] if n + 1 < m_ff else s[o_ff]
        dc = (nxt - c) / dt
    s[so + I_CORRECTION] = c
    out[0] = tau_des + c
    out[1] = ref[1] + dc
    return out


@njit(cache=True)
def ilc_record(dt: float, meas: np.ndarray, ref: np.ndarray, ip: np.ndarray, po: int, s: np.ndarray,
               so: int) -> None:
    """After the feedback law: store this cycle's error e = tau_des - tau_s and run the learning
    update once the lead's worth of the new trial is in."""
    if ip[po + Q_ENABLED] < 0.5:
        return
    n = int(s[so + I_N])
    nbuf = int(ip[po + Q_NBUF])
    if n < 0 or n >= nbuf:
        return
    e = ref[0] - meas[5]
    if not math.isfinite(e):
        e = 0.0
    o_cur = so + N_HEADER + RING + 2 * nbuf
    s[o_cur + n] = e
    s[so + I_TRIAL_SSE] += e * e
    m = int(s[so + I_M_PREV])
    if m > 0:
        lead = int(round(ip[po + Q_LEAD] / dt))
        if lead > m - 1:
            lead = m - 1
        if n + 1 >= lead:
            _learn(dt, ip, po, s, so)


def correction(params_array: np.ndarray, state: np.ndarray, po: int, so: int) -> np.ndarray:
    """The learned correction c[0 .. M-1] [Nm] (a copy; empty before the first update)."""
    nbuf = int(params_array[po + Q_NBUF])
    m = int(state[so + I_M_FF])
    o_ff = so + N_HEADER + RING
    return state[o_ff:o_ff + min(m, nbuf)].copy()
