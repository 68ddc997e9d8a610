"""The ``preview`` controller: plan each upcoming pulse within the drive's limits, track the
plan with feedback linearization + feedforward (Eqs. 5.3-5.11). Pure, no rclpy.

The horizon. The reference node publishes, with the reference of cycle k, the desired torque of
cycles k .. k+H-1 on /jlo/reference/horizon (:func:`horizon_values`, the same compiled reference
function as /jlo/reference, so data[0] is the reference of cycle k). The controller is given it
through :meth:`Preview.set_horizon` before :meth:`Preview.update` of that cycle; offline the runner
calls the same function. A controller never invents the reference: without the horizon of the
cycle it runs as FL+FF on the reference alone and counts the cycle (``horizon_missing``).

The planner (an ASSUMPTION beyond the thesis, which has no preview controller). When the horizon
shows the reference departing from its current value within the next ``plan_lead_cycles``
cycles and no plan covers the cycle, the motor trajectory of cycles k+1 .. k+H-1 is optimized
(:func:`compute_plan`, from copies of cycle k's inputs, in a worker thread) and drives from cycle
k + ``plan_delay_cycles`` on: a plan costs several milliseconds, more than a 1 kHz cycle, so it is
spread over the lead cycles instead of stalling one. What the cycle k + D does when the worker is
not done yet is ``late_plan``: ``wait`` (the default; for lock-step and offline runs, where waiting
costs only wall time) takes the result, waiting for it; since the plan depends on its inputs alone,
lock-step and offline runs then apply the same plan at the same cycle (bit for bit). ``fall_back``
(for a plant on wall time: the realtime simulator, hardware) never waits: a plan that is not done
by cycle k + D is dropped, the cycles it would have covered run as FL+FF on the reference (no new
plan is made for them, so the whole pulse is FL+FF), and ``late_plans`` counts it. It is optimized as
the preview floor does (:mod:`.bounds`: Gauss-Newton over the limit-constrained banded QP, the
limits scaled by ``limit_margin`` to leave the drive's own lag, Eq. 3.4, some room), with the
controller's own model (Eq. 4.3 spring, Eq. 5.5 moment arm, Eq. 4.2/5.2 wearer) along a forecast of
the wearer's ankle angle (:mod:`.gait_forecast`, an ASSUMPTION: walking is close to periodic, so
the angle one measured stride ago predicts the next 0.25 s, averaged over ``forecast_smoothing_s``
so that the plan does not chase the encoder's counts; ``wearer_forecast: hold`` keeps the wearer at
its value when the plan is made; before a stride of history exists it holds too, or with
``forecast_prior: template`` continues a calibration walk's gait template, :mod:`.gait_prior`).
The plan, turned into a torque, tau_plan,k = r_k k (lambda x_plan,k)^p - tau_se,k, and its rate
replace [tau_des, d tau_des/dt]
as the reference of the FL+FF law for the cycles it covers (the law's feedforward then adds the
wearer's actual torque, Eq. 5.3), and the command gets the planned acceleration and jerk through
the drive's velocity loop inverted (Eq. 3.4: u = v + (a1 a + j) / a0; ``drive_lag_compensation``,
an ASSUMPTION: the controller knows the identified loop). So before the pulse the plan pre-loads the spring a little
(the error it costs is what the floor trades against the lag it saves), and with an empty or
flat horizon the controller is FL+FF exactly (bit for bit: the same compiled law on the same
inputs; with a quantized ankle encoder, on the estimated ankle angle below).

The ankle angle (an ASSUMPTION, :mod:`.ankle_estimate`). With ``ankle_encoder_counts_per_rev`` > 0
the angle that the tracker, the forecast's history and the plans use is estimated within the
encoder's count from the measured ankle velocity, finer than the 1.5 mrad counts of a 4096-count
encoder; a reading that is not a whole count (an exact one) passes unchanged.

The wearer between the pulses (an ASSUMPTION, like the planner). The wearer's own torque moves
fast too: with the wearer model held at its validity bound the unloading before push-off asks the
motor to unwind ~28 rad within ~0.1 s, at the drive's limits, which a causal law starts only once
the unloading has begun. So with ``wearer_plan_threshold_nm`` > 0 a plan is also made while the
whole horizon is flat (no pulse in it) and the wearer-torque forecast (the controller's model,
along the ankle angle of one stride ago, :mod:`.gait_forecast`) changes by more than the threshold
within the next ``plan_lead_cycles`` cycles; its target is the flat reference, so it only plans
how to follow the wearer within the limits. A pulse departing within the lead replaces a wearer
plan (the pulse's plan is made as without wearer plans). The stride lag for that test is
re-estimated every ``WEARER_LAG_EVERY`` cycles. Every plan uses the wearer ratio the FL+FF law
has fitted (:mod:`.feedback_linearizing`, point 6) instead of the model's. With ``fall_back`` a
late wearer plan is dropped and counted like a pulse's, but it does not keep a pulse's plan from
being made within the cycles it would have covered.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
from jlo_model.models import moment_arm_derivative_m_rad, moment_arm_m
from jlo_model.params import PlantParams
from numba import njit

from . import ankle_estimate as AE
from . import bounds
from . import gait_forecast as G
from . import gait_prior as GP
from . import preview_drive as PD
from .feedback_linearizing import (
    F_GEO_A,
    F_GEO_ALPHA,
    F_GEO_B,
    F_GEO_BETA,
    F_LOAD_RATIO,
    S_RATIO,
    FeedbackLinearizing,
    feedback_linearizing_law,
    load_torque_and_rate,
)
from .preview_params import PreviewParams
from .references import Reference

_PLANT = PlantParams()
WEARER_LAG_EVERY = 100  # cycles between the stride-lag estimates of the wearer-plan test


@njit(cache=True, nogil=True)
def wearer_along(theta_e: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r, tau_s,e) of the controller's model (Eqs. 5.5, 4.2/5.2, with the ratio ``p[F_LOAD_RATIO]``) along an
    ankle-angle trajectory."""
    n = theta_e.shape[0]
    r = np.empty(n)
    tse = np.empty(n)
    for i in range(n):
        r[i] = moment_arm_m(theta_e[i], p[F_GEO_A], p[F_GEO_B], p[F_GEO_ALPHA], p[F_GEO_BETA])
        dr = moment_arm_derivative_m_rad(theta_e[i], p[F_GEO_A], p[F_GEO_B], p[F_GEO_ALPHA], p[F_GEO_BETA])
        tse[i], _ = load_torque_and_rate(theta_e[i], 0.0, r[i], dr, p, p[F_LOAD_RATIO])
    return r, tse


def horizon_values(reference: Reference, first_cycle: int, n_cycles: int, control_period_ns: int) -> np.ndarray:
    """tau_des of cycles ``first_cycle .. first_cycle + n_cycles - 1``: what the reference node publishes
    on /jlo/reference/horizon with the reference of ``first_cycle`` (time-based shapes only)."""
    return np.ascontiguousarray(reference.sample(n_cycles, control_period_ns, first_cycle)[:, 0])


def horizon_label(stamp_ns: int) -> str:
    return f"stamp_ns={int(stamp_ns)}"


def parse_horizon_label(label: str) -> int | None:
    if not label.startswith("stamp_ns="):
        return None
    try:
        return int(label[len("stamp_ns="):])
    except ValueError:
        return None


# tau, dtau, du, first cycle, stride lag, the planned velocity by central differences (plan_space 'command':
# du + it = the planned command; empty for 'position')
_Plan = tuple[np.ndarray, np.ndarray, np.ndarray, int, int, np.ndarray]
# forecast_prior 'template': (the tabulated template, history the fit needs [cycles], largest RMS residual [rad])
Prior = tuple[np.ndarray, int, float]


@njit(cache=True, nogil=True)
def departs(h: np.ndarray, lead: int, threshold: float) -> bool:
    """Does the horizon depart from its first value within the next ``lead`` cycles?"""
    for j in range(1, min(lead + 1, h.shape[0])):
        if abs(h[j] - h[0]) > threshold:
            return True
    return False


def _wearer_now(pr: PreviewParams, p: np.ndarray, meas: np.ndarray) -> tuple[float, float]:
    r = moment_arm_m(meas[1], p[F_GEO_A], p[F_GEO_B], p[F_GEO_ALPHA], p[F_GEO_BETA])
    dr = moment_arm_derivative_m_rad(meas[1], p[F_GEO_A], p[F_GEO_B], p[F_GEO_ALPHA], p[F_GEO_BETA])
    tse = 0.0
    if pr.feedforward:
        tse, _ = load_torque_and_rate(meas[1], meas[3], r, dr, p, p[F_LOAD_RATIO])
    return float(r), float(tse)


def wearer_forecast(pr: PreviewParams, hist: np.ndarray, hist_n: int, fsize: tuple[int, int, int, float, int],
                    n: int, prior: Prior | None = None) -> tuple[np.ndarray, int]:
    """(the forecast ankle angle of the next ``n`` cycles, smoothed; the stride lag it used, 0: none): one
    stride ago (:mod:`.gait_forecast`), or before a stride is known the template of ``prior`` = (table,
    history needed [cycles], largest RMS residual [rad]) fitted to the history (:mod:`.gait_prior`,
    ``forecast_prior``), or held."""
    lag = 0
    if pr.wearer_forecast == "periodic":
        lag = G.stride_lag(hist, hist_n, fsize[0], fsize[1], fsize[2])
    theta = None
    if lag == 0 and prior is not None and pr.wearer_forecast == "periodic":
        table, min_cycles, max_rms = prior
        period, phi0, off, rms = GP.fit(hist, hist_n, table, fsize[0], fsize[1], min_cycles)
        if period > 0.0 and rms <= max_rms:
            theta = GP.forecast(hist, hist_n, table, period, phi0, off, n, fsize[3])
    if theta is None:
        theta = G.forecast(hist, hist_n, lag, n, fsize[3])
    return G.smooth(theta, fsize[4]), lag


def compute_plan(pr: PreviewParams, p: np.ndarray, cycle: int, dt: float, meas: np.ndarray, h: np.ndarray,
                 hist: np.ndarray, hist_n: int, fsize: tuple[int, int, int, float, int],
                 prior: Prior | None = None) -> _Plan | None:
    """The plan made at ``cycle`` (see the module docstring) from the measurement, the horizon and the
    ankle-angle history of that cycle (and the tabulated gait template ``prior``, :func:`wearer_forecast`);
    None when there is nothing to plan. Pure: reads only its arguments, so it gives the same plan in
    whichever thread it runs."""
    sm = pr.model.spring
    r0, tse0 = _wearer_now(pr, p, meas)
    if not (r0 > 1e-3) or h.shape[0] < 3:
        return None
    m = bounds.FloorModel(pr.velocity_limit_rad_s * pr.limit_margin, pr.acceleration_limit_rad_s2 * pr.limit_margin,
                          sm.power_law_k, sm.power_law_p, sm.screw_ratio_m_rad, dt)
    target = h[1:]
    n = target.shape[0]
    # the wearer over the plan: (r, tau_s,e) of the controller's model along the forecast ankle angle
    theta_f, lag = wearer_forecast(pr, hist, hist_n, fsize, n, prior)
    rr, tse = wearer_along(theta_f, p)
    if not pr.feedforward:
        tse = np.zeros(n)
    # where the motor is, in the planner's model: the position that gives the measured torque
    x1 = float(bounds.tracking_position(np.array([meas[5]]), np.array([r0]), np.array([tse0]), m)[0])
    v = max(-m.velocity_limit_rad_s, min(m.velocity_limit_rad_s, float(meas[2])))
    x2 = x1 - v * dt
    u_cmd = None
    v_plan = np.zeros(0)
    if pr.plan_space == "command":
        # the drive's commands through Eq. 3.4 (core/preview_drive.py), from the drive at steady state at the
        # measured velocity (ASSUMPTION: its integrator state x2 = (a1 - b1) v, i.e. zero acceleration)
        s0 = np.array([x1, v, (pr.drive_a1_per_s - PD.DRIVE_B1) * v])
        u_cmd, x, _ = PD.plan_commands(
            target, rr, tse, (sm.power_law_k, sm.power_law_p, sm.screw_ratio_m_rad), s0,
            (pr.drive_a1_per_s, pr.drive_a0_per_s2, dt, pr.drive_substeps),
            (m.velocity_limit_rad_s, m.acceleration_limit_rad_s2, pr.command_limit_rad_s * pr.limit_margin),
            max_iter=pr.plan_iterations)
    else:
        x, _ = bounds.solve_window(target, rr, tse, m, (x2, x1), max_iter=pr.plan_iterations, tol=1e-6,
                                   strict=False, qp_tol=1e-6)
    tau = bounds.torque(x, rr, tse, m)
    # its rate by central differences of the planned tau_s (the spring's and the forecast wearer's change)
    te = np.concatenate([[float(meas[5])], tau, [tau[-1]]])
    dtau = (te[2:] - te[:-2]) / (2.0 * dt)
    # the drive's velocity loop (Eq. 3.4, a0 / (s^2 + a1 s + a0)) inverted along the plan: the command
    # that makes the motor's velocity follow the planned one is v + (a1 a + j) / a0 (a, j: the planned
    # acceleration and jerk at the cycle, by differences of the planned positions)
    du = np.zeros(n)
    if u_cmd is not None:
        # the planned command of each cycle c = cycle + 1 + i is u_cmd[i + 1]; the FL+FF law tracking the plan
        # commands about the planned velocity by central differences, so the difference is added
        z = np.concatenate([[x1], x, [x[-1]]])
        v_plan = (z[2:] - z[:-2]) / (2.0 * dt)
        du[:-1] = u_cmd[1:] - v_plan[:-1]
        du[-1] = u_cmd[-1] - v_plan[-1]
    elif pr.drive_lag_compensation:
        z = np.concatenate([[x1], x, [x[-1], x[-1]]])  # z[j] = position of cycle `cycle` + j
        acc = (z[2:-1] - 2.0 * z[1:-2] + z[:-3]) / dt ** 2
        jerk = (z[3:] - 3.0 * z[2:-1] + 3.0 * z[1:-2] - z[:-3]) / dt ** 3
        du = (pr.drive_a1_per_s * acc + jerk) / pr.drive_a0_per_s2
    return tau, dtau, du, cycle + 1, lag, v_plan


class Preview(FeedbackLinearizing):
    """Planner + FL+FF tracker using /jlo/reference/horizon; see the module docstring."""

    name = "preview"
    Params = PreviewParams
    law = None  # type: ignore[assignment]  # stepped from Python (the plan is made outside the compiled law)
    uses_horizon = True

    def __init__(self, params: Any = None) -> None:
        super().__init__(params)
        self._fl = feedback_linearizing_law
        # the first stride's gait template (forecast_prior), tabulated once: a bad file fails here
        self._prior_table = GP.load_template(self.params.forecast_prior_csv) \
            if self.params.forecast_prior == "template" else None
        self._ref = np.zeros(2)
        self._pool: ThreadPoolExecutor | None = None
        self._h: np.ndarray | None = None
        self._h_stamp = -1
        self.reset(np.zeros(6))
        self.horizon_missing = 0  # cycles run without a horizon (FL+FF)
        self.plans = 0
        self.wearer_plans = 0  # plans made for the wearer between the pulses (wearer_plan_threshold_nm)
        self.late_plans = 0  # plans dropped because they were not done in time (late_plan: fall_back)

    def reset(self, measurement: np.ndarray) -> None:
        self.state[:] = 0.0
        self._plan_tau = np.zeros(0)
        self._plan_dtau = np.zeros(0)
        self._plan_du = np.zeros(0)
        self._plan_v = np.zeros(0)
        self._plan_first = -1  # cycle of _plan_tau[0]
        self._plan_apply = -1  # first cycle the plan drives
        self._pending: Future[_Plan | None] | None = None  # a plan being made in the worker thread
        self._pending_apply = -1
        self._pending_end = -1  # first cycle after those the pending plan would cover
        self._dropped: Future[_Plan | None] | None = None  # a late plan still running (fall_back)
        self._no_plan_until = -1  # fall_back: the cycles of a dropped plan get no new plan
        self._plan_wearer = False  # the plan that drives was made for the wearer (a pulse may replace it)
        self._pending_wearer = False
        self._wearer_lag = 0  # stride lag of the wearer-plan test [cycles] (0: none yet)
        self._ankle_q = AE.resolution_rad(self.params.ankle_encoder_counts_per_rev)
        self._ankle = math.nan  # the ankle-angle estimate of the previous cycle (ankle_encoder_counts_per_rev)
        self._setup_forecast(_PLANT.control_period_ns * 1e-9)

    def _setup_forecast(self, dt: float) -> None:
        """Size the ankle-angle history for control period ``dt`` (and clear it)."""
        pr = self.params
        self._f_dt = dt
        self._f_pmin = int(round(pr.forecast_period_min_s / dt))
        self._f_pmax = max(self._f_pmin, int(round(pr.forecast_period_max_s / dt)))
        self._f_win = max(1, int(round(pr.forecast_window_s / dt)))
        self._f_blend = pr.forecast_blend_s / dt
        self._f_smooth = 2 * int(round(pr.forecast_smoothing_s / dt / 2.0)) + 1  # odd, 1 = none
        self._hist = np.zeros(self._f_pmax + self._f_win + 1)  # measured theta_e, newest last (ring)
        self._hist_n = 0
        self._prior: Prior | None = None if self._prior_table is None else (
            self._prior_table, max(1, int(round(pr.forecast_prior_min_s / dt))),
            math.radians(pr.forecast_prior_max_rms_deg))
        self.stride_lag = 0  # the latest stride estimate [cycles] (0: none yet)
        # (the horizon is the cycle's input, like the reference: a reset keeps it)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the planner before the first cycle: the node calls it
        at configure, so no cycle of a run waits for the compiler."""
        h = np.zeros(12)
        h[6:] = 1.0
        self._plan(0, 1e-3, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), h)
        departs(h, 3, 1e-6)
        G.push(np.zeros(2), 0, 0.0)
        G.stride_lag(np.zeros(4), 0, 1, 1, 1)
        self.plans = 0
        self.wearer_plans = 0
        self.reset(np.zeros(6))
        self._fl(0.0, 1e-3, np.zeros(6), np.zeros(2), self.params_array, self.state)
        self.state[:] = 0.0

    def set_horizon(self, stamp_ns: int, values: np.ndarray | None) -> None:
        """The horizon published with the reference of the cycle at ``stamp_ns`` (None: none came)."""
        self._h_stamp = int(stamp_ns) if values is not None else -1
        self._h = None if values is None else np.asarray(values, dtype=np.float64)

    # ---- planning -----------------------------------------------------------------------------
    def _job(self, cycle: int, dt: float, meas: np.ndarray, h: np.ndarray) -> Callable[[], _Plan | None]:
        """The plan of cycle ``cycle`` as a job that reads only copies (it may run in the worker thread)."""
        hist = self._hist.copy()
        p = self.params_array.copy()
        p[F_LOAD_RATIO] += self.state[S_RATIO]  # the wearer ratio the law has fitted
        return functools.partial(compute_plan, self.params, p, cycle, dt, meas.copy(),
                                 h.copy(), hist, self._hist_n,
                                 (self._f_pmin, self._f_pmax, self._f_win, self._f_blend, self._f_smooth),
                                 self._prior)

    def _install(self, plan: _Plan | None, apply_from: int) -> None:
        if plan is None:
            return
        self._plan_tau, self._plan_dtau, self._plan_du, self._plan_first, self.stride_lag, self._plan_v = plan
        self._plan_apply = max(apply_from, self._plan_first)
        self.plans += 1

    def _wearer_changes(self, cycle: int, meas: np.ndarray) -> bool:
        """Does the wearer-torque forecast change by more than ``wearer_plan_threshold_nm`` within the lead?"""
        pr = self.params
        lead = pr.plan_lead_cycles
        lag = self._wearer_lag
        if lag <= lead + 1 or self._hist_n < lag + 1:
            return False
        p = self.params_array.copy()
        p[F_LOAD_RATIO] += self.state[S_RATIO]
        ahead = np.array([float(meas[1]), G.value_back(self._hist, self._hist_n, lag - lead - 1)])
        _, tse = wearer_along(ahead, p)
        return bool(abs(tse[1] - tse[0]) > pr.wearer_plan_threshold_nm)

    def _plan(self, cycle: int, dt: float, meas: np.ndarray, h: np.ndarray) -> None:
        """Plan at ``cycle`` in this thread and apply it from the next cycle (what warm_up compiles)."""
        self._install(self._job(cycle, dt, meas, h)(), cycle + 1)

    def update(self, t_s: float, dt_s: float, measurement: np.ndarray, reference: np.ndarray) -> float:
        cycle = int(round(t_s / dt_s))
        h = self._h if (self._h is not None and self._h_stamp >= 0
                        and int(round(self._h_stamp * 1e-9 / dt_s)) == cycle) else None
        if h is None:
            self.horizon_missing += 1
        if dt_s != self._f_dt:
            self._setup_forecast(dt_s)
        if self._ankle_q > 0.0:
            # the ankle angle within the encoder's count (core/ankle_estimate.py) for everything below
            self._ankle = AE.step(self._ankle, float(measurement[1]), float(measurement[3]), dt_s, self._ankle_q)
            if self._ankle != measurement[1]:
                measurement = measurement.copy()
                measurement[1] = self._ankle
        if math.isfinite(measurement[1]):
            self._hist_n = G.push(self._hist, self._hist_n, float(measurement[1]))
        if self.params.wearer_plan_threshold_nm > 0.0 and cycle % WEARER_LAG_EVERY == 0:
            self._wearer_lag = G.stride_lag(self._hist, self._hist_n, self._f_pmin, self._f_pmax, self._f_win)
        if self._pending is not None and cycle >= self._pending_apply:
            if self._pending.done() or self.params.late_plan == "wait":
                # the plan made D cycles ago: its result (waits only if the worker is not done yet; the
                # plan depends only on its inputs, so lock-step and offline runs apply the same plan)
                self._install(self._pending.result(), self._pending_apply)
                self._plan_wearer = self._pending_wearer
            else:
                # late, and this cycle must not wait (fall_back): FL+FF for the cycles it would cover (a
                # late wearer plan blocks nothing: a pulse coming within its cycles is planned as usual)
                self.late_plans += 1
                self._dropped = self._pending
                if not self._pending_wearer:
                    self._no_plan_until = self._pending_end
            self._pending = None
        if self._dropped is not None and self._dropped.done():
            self._dropped = None
        i = cycle - self._plan_first
        covered = self._plan_first >= 0 and self._plan_apply <= cycle and i < self._plan_tau.shape[0]
        d = self.params.plan_delay_cycles
        # plan when no plan drives, or when the one that drives ends before a new one could take over
        # (or is a wearer plan and a pulse is coming)
        ending = covered and d > 1 and self._plan_first + self._plan_tau.shape[0] - cycle <= d
        wearer = False
        go = False
        if (self._pending is None and h is not None and h.shape[0] > 1 and self._dropped is None
                and cycle >= self._no_plan_until and math.isfinite(measurement[5])):
            pr = self.params
            free = not covered or ending
            if departs(h, pr.plan_lead_cycles, pr.departure_threshold_nm):
                go = free or self._plan_wearer
            elif (free and pr.wearer_plan_threshold_nm > 0.0 and math.isfinite(measurement[1])
                  and not departs(h, h.shape[0] - 1, pr.departure_threshold_nm)):
                go = wearer = self._wearer_changes(cycle, measurement)
        if go and h is not None:
            self._pending_wearer = wearer
            if wearer:
                self.wearer_plans += 1
            job = self._job(cycle, dt_s, measurement, h)
            if d <= 1:
                self._install(job(), cycle + 1)
                self._plan_wearer = wearer
            else:
                if self._pool is None:
                    self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="preview-plan")
                self._pending = self._pool.submit(job)
                self._pending_apply = cycle + d
                self._pending_end = cycle + h.shape[0]
        if covered:
            self._ref[0] = self._plan_tau[i]
            self._ref[1] = self._plan_dtau[i]
            u = self._fl(t_s, dt_s, measurement, self._ref, self.params_array, self.state)
            if self._plan_du[i] != 0.0:
                lim = self.params.command_limit_rad_s
                u = max(-lim, min(lim, u + self._plan_du[i]))
            return u
        return self._fl(t_s, dt_s, measurement, reference, self.params_array, self.state)

    def counters(self) -> dict[str, int]:
        return {"plans": self.plans, "wearer_plans": self.wearer_plans, "late_plans": self.late_plans,
                "horizon_missing": self.horizon_missing}

    @property
    def compiled(self) -> bool:
        return False
