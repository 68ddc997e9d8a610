"""Controller cores (PD*, feedback linearization) on the plant core, without ROS."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from jlo_controller.core import (
    FLILC,
    FeedbackLinearizing,
    FeedbackLinearizingParams,
    ModelParams,
    PDStar,
    PDStarILC,
    PDStarParams,
    make_reference,
    simulate,
)
from jlo_controller.core.feedback_linearizing import POINTS
from jlo_controller.core.preview import Preview
from jlo_model.models import moment_arm_m, polynomial_force_n
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import ParameterError, to_dict
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant

CONFIG = Path(__file__).resolve().parents[1] / "jlo_controller/jlo_controller/config"
NO_WEARER = {"load": {"model": "none"}, "gait": {"mode": "locked"}}


def _rise_time_s(t: np.ndarray, y: np.ndarray, t0: float, amplitude: float) -> float:
    sel = t >= t0
    tt, yy = t[sel], y[sel]
    return float(tt[np.argmax(yy >= 0.9 * amplitude)] - tt[np.argmax(yy >= 0.1 * amplitude)])


def test_fl_step_rise_time_matches_eq_5_13() -> None:
    """Fig. 5.6: 1 Nm step without the wearer; Eq. 5.13 gives 2.2 / k_p = 35 ms (thesis: ~39 ms)."""
    ctrl = FeedbackLinearizing(FeedbackLinearizingParams(feedforward=False))
    run = simulate(Plant(load_plant_params(NO_WEARER)), ctrl, make_reference("step", amplitude_nm=1.0, time_s=0.1),
                   600)
    rise = _rise_time_s(run.t_s, run.tau_s, 0.1, 1.0)
    assert 2.2 / 62.83 == pytest.approx(0.035, abs=5e-4)
    assert 0.030 <= rise <= 0.045, rise
    assert run.tau_s.max() < 1.05  # first-order error dynamics (Eq. 5.10): no overshoot to speak of
    assert run.tau_s[-1] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("point", POINTS)
def test_fl_rise_time_follows_kp(point: str) -> None:
    """A slower k_p (where the motor limits do not interfere) gives the first-order 2.2 / k_p."""
    kp = 15.0
    ctrl = FeedbackLinearizing(FeedbackLinearizingParams(kp_per_s=kp, feedforward=False, linearization_point=point))
    plant = Plant(load_plant_params(NO_WEARER))
    # Start from a loaded cable (2 Nm) so that the linearization is exact (no slack on the way).
    simulate(plant, ctrl, np.tile([2.0, 0.0], (1500, 1)))
    run = simulate(plant, ctrl, np.tile([3.0, 0.0], (1000, 1)))
    y = run.tau_s - 2.0
    rise = _rise_time_s(run.t_s, y, run.t_s[0], 1.0)
    assert rise == pytest.approx(2.2 / kp, rel=0.06)


def _sine_rmse(ctrl, cycles: int = 6000) -> float:
    ref = make_reference("sine", amplitude_nm=3.0, frequency_hz=0.5, offset_nm=5.0, phase_rad=-math.pi / 2)
    run = simulate(Plant(load_plant_params(NO_WEARER)), ctrl, ref, cycles)
    e = run.references[2000:, 0] - run.tau_s[2000:-1]
    return float(np.sqrt(np.mean(e * e)))


def test_pd_star_and_fl_track_a_slow_sine() -> None:
    assert _sine_rmse(PDStar()) < 0.15 * 3.0
    assert _sine_rmse(FeedbackLinearizing()) < 0.01 * 3.0
    assert _sine_rmse(FeedbackLinearizing()) < _sine_rmse(PDStar())


def test_pd_star_law_and_its_sign_convention() -> None:
    meas = np.array([3.0, 0.1, 50.0, 0.0, 0.2, 4.0])
    ref = np.array([6.0, 0.0])
    damping = PDStar(PDStarParams(derivative_sign="damping"))
    assert damping.update(0.0, 1e-3, meas, ref) == pytest.approx(100.0 * 2.0 - 0.8 * 50.0)
    printed = PDStar()  # the default: Eq. 5.12 as printed
    assert printed.update(0.0, 1e-3, meas, ref) == pytest.approx(100.0 * 2.0 + 0.8 * 50.0)  # Eq. 5.12 as printed
    assert PDStar(PDStarParams(kp_rad_s_per_nm=1e6)).update(0.0, 1e-3, meas, ref) == 628.0  # drive limit
    with pytest.raises(ParameterError, match="'kd' = 1.2"):
        PDStar.load_params({"derivative_sign": "as_printed", "kd": 1.2})
    # The printed sign is positive velocity feedback: the loop gain is k_p / (1 - k_d), hence the
    # larger overshoot the thesis saw (Sec. 5.4); the damping sign does not overshoot.
    pp = load_plant_params(NO_WEARER)
    step = make_reference("step", amplitude_nm=5.0, time_s=0.1)
    peak_printed = simulate(Plant(pp), printed, step, 800).tau_s.max()
    peak_damping = simulate(Plant(pp), damping, step, 800).tau_s.max()
    assert peak_printed > 6.0 > 5.01 > peak_damping


def _fl_reference_formula(meas: np.ndarray, ref: np.ndarray, prm: FeedbackLinearizingParams) -> float:
    """Eqs. 5.3-5.8 computed independently (numerical derivatives), for a taut cable."""
    m = prm.model
    k, p, lam = m.spring.power_law_k, m.spring.power_law_p, m.spring.screw_ratio_m_rad
    g_ = m.geometry
    th_e, dth_e, tau_s = meas[1], meas[3], meas[5]
    r = lambda th: moment_arm_m(th, g_.a_m, g_.b_m, g_.alpha_rad, g_.beta_rad)  # noqa: E731

    def tau_se(th: float) -> float:
        x = min(m.load.transmission_ratio * r(th) * th, m.load.deflection_limit_m)
        return r(th) * polynomial_force_n(x, *m.load.polynomial_k)

    h = 1e-7
    tse = tau_se(th_e)
    dtse = (tau_se(th_e + h * dth_e) - tau_se(th_e - h * dth_e)) / (2 * h)
    tau_des_plus = ref[0] + tse
    tau_plus = tau_s + tse
    tau_op = max(tau_des_plus, tau_plus)
    theta_op = (tau_op / (r(th_e) * k)) ** (1 / p) / lam  # Eq. 5.3 inverted
    motor_side = lambda th_m, th: r(th) * k * (lam * th_m) ** p  # noqa: E731  (Eq. 5.3)
    g = (motor_side(theta_op + 1e-6, th_e) - motor_side(theta_op - 1e-6, th_e)) / 2e-6
    f = (motor_side(theta_op, th_e + h * dth_e) - motor_side(theta_op, th_e - h * dth_e)) / (2 * h)
    v = ref[1] + dtse + prm.kp_per_s * (tau_des_plus - tau_plus)  # Eq. 5.8
    return (v - f) / g  # Eq. 5.6


def test_fl_law_equals_eqs_5_3_to_5_8() -> None:
    rng = np.random.default_rng(1)
    # the law as printed: the model's wearer (the online fit of its ratio would learn from these random states)
    prm = FeedbackLinearizingParams(command_limit_rad_s=1e9, wearer_fit_time_constant_s=0.0)
    ctrl = FeedbackLinearizing(prm)
    for _ in range(200):
        th_e = rng.uniform(-0.3, 0.3)
        meas = np.array([rng.uniform(5, 60), th_e, rng.uniform(-50, 50), rng.uniform(-3, 3), 0.0,
                         rng.uniform(0.5, 15.0)])
        ref = np.array([rng.uniform(0.5, 15.0), rng.uniform(-300, 300)])
        u = ctrl.update(0.0, 1e-3, meas, ref)
        assert u == pytest.approx(_fl_reference_formula(meas, ref, prm), rel=2e-5, abs=1e-6)


def test_fl_feedforward_improves_tracking_under_the_wearer_disturbance() -> None:
    """Fig. 5.8: the Eq. 5.3 feedforward reduces the error with the walking wearer."""
    ref = make_reference("trapezoid_pulses", first_pulse_start_s=0.2)
    rmse, rmse_between_pulses = {}, {}
    for ff in (True, False):
        run = simulate(Plant(PlantParams()), FeedbackLinearizing(FeedbackLinearizingParams(feedforward=ff)), ref, 5000)
        tau_des = run.references[:, 0]
        e = tau_des - run.tau_s[:-1]
        rmse[ff] = float(np.sqrt(np.mean(e * e)))
        # Between pulses (0.15 s after a pulse ends on) the wearer is the only source of error: the
        # feedforward's whole effect. During a pulse both variants are limited by the motor's
        # acceleration and velocity limits (Fig. 5.5) alike.
        busy = np.convolve((tau_des != 0.0).astype(float), np.ones(150))[:tau_des.size] > 0.0
        rmse_between_pulses[ff] = float(np.sqrt(np.mean(e[~busy] ** 2)))
    assert rmse[True] < rmse[False]
    assert rmse_between_pulses[True] < 0.3 * rmse_between_pulses[False]


def _random_inputs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    meas = np.column_stack([rng.uniform(-60, 120, n), rng.uniform(-3.5, 3.5, n), rng.uniform(-1e3, 1e3, n),
                            rng.uniform(-50, 50, n), rng.uniform(-10, 10, n), rng.uniform(-40, 60, n)])
    refs = np.column_stack([rng.uniform(-20, 40, n), rng.uniform(-1e5, 1e5, n)])
    # The corners: a slack cable, exactly zero torques, the taut point, tiny and huge values.
    specials = [0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324]
    for col in range(6):
        idx = rng.integers(0, n, n // 10)
        meas[idx, col] = rng.choice(specials, idx.size)
    for col in range(2):
        idx = rng.integers(0, n, n // 10)
        refs[idx, col] = rng.choice(specials, idx.size)
    for col, bad in ((5, math.nan), (1, math.inf), (3, -math.inf), (2, math.nan)):
        meas[rng.integers(0, n, n // 50), col] = bad
    refs[rng.integers(0, n, n // 50), 0] = math.nan
    refs[rng.integers(0, n, n // 50), 1] = math.inf
    return meas, refs


@pytest.mark.parametrize("make", [
    lambda rng: PDStar(),
    lambda rng: PDStar(PDStarParams(derivative_sign="damping")),
    lambda rng: FeedbackLinearizing(),
    lambda rng: FeedbackLinearizing(FeedbackLinearizingParams(
        linearization_point=str(rng.choice(POINTS)), feedforward=bool(rng.integers(2)),
        torque_floor_nm=float(rng.uniform(1e-6, 1.0)), kp_per_s=float(rng.uniform(1, 500)),
        model=FeedbackLinearizing.load_params({"model": {"spring": {"power_law_p": float(rng.uniform(1.0, 5.0)),
                                                                     "power_law_k": float(rng.uniform(1e2, 1e8))},
                                                          "load": {"model": str(rng.choice(
                                                              ["polynomial", "power_law", "none"]))}}}).model)),
], ids=["pd_star", "pd_star_printed", "fl", "fl_random_params"])
def test_no_nan_or_inf_command_over_randomized_states(make) -> None:
    rng = np.random.default_rng(20240607)
    for _ in range(5):
        ctrl = make(rng)
        meas, refs = _random_inputs(rng, 4000)
        limit = ctrl.params.command_limit_rad_s
        for m, r in zip(meas, refs, strict=True):
            u = ctrl.update(1.0, 1e-3, m, r)
            assert math.isfinite(u) and abs(u) <= limit, (m, r, u)
        if not np.all(np.isfinite(meas)):
            assert ctrl.state[1] > 0  # non-finite inputs are counted (and answered with 0)


def test_fl_handles_the_slack_region_explicitly() -> None:
    prm = FeedbackLinearizingParams()
    ctrl = FeedbackLinearizing(prm)
    slack = np.array([-5.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # cable slack, no torque
    # Zero desired torque on a cable just taut: nothing to do (Eq. 5.6 alone would be 0/0).
    assert ctrl.update(0.0, 1e-3, np.zeros(6), np.array([0.0, 0.0])) == 0.0
    # Zero desired torque 5 rad deep in the slack: the position loop brings the motor back to the
    # taut point, k_p * 5 rad, instead of leaving it there (the next pulse would start late).
    assert ctrl.update(0.0, 1e-3, slack, np.array([0.0, 0.0])) == pytest.approx(prm.kp_per_s * 5.0, rel=1e-12)
    # A torque request takes the slack up, at the bounded velocity.
    assert ctrl.update(0.0, 1e-3, slack, np.array([10.0, 400.0])) == prm.slack_velocity_limit_rad_s
    assert ctrl.state[3] == 3  # all three cycles counted as slack
    # Below the floor because of an unmodelled wearer load (feedforward off): Eq. 5.6 keeps pulling.
    no_ff = FeedbackLinearizing(FeedbackLinearizingParams(feedforward=False))
    loaded = np.array([2.0, 0.1, 0.0, 0.0, 0.0, -8.0])
    assert no_ff.update(0.0, 1e-3, loaded, np.array([0.0, 0.0])) == prm.slack_velocity_limit_rad_s
    # A vanishing moment arm (ankle far outside its range) gives 0, not a division by ~0.
    assert ctrl.update(0.0, 1e-3, np.array([10.0, 1.5707963, 0.0, 0.0, 0.0, 1.0]), np.array([5.0, 0.0])) == 0.0


def test_controller_model_is_its_own_copy() -> None:
    assert FeedbackLinearizingParams().model == ModelParams.from_plant(PlantParams())  # defaults = the plant's
    wrong = FeedbackLinearizing.load_params({"model": {"spring": {"power_law_k": 4.0e4}}})
    assert wrong.model.spring.power_law_k == 4.0e4 and PlantParams().spring.power_law_k == 4.9039e4
    good = simulate(Plant(load_plant_params(NO_WEARER)), FeedbackLinearizing(), make_reference("step"), 300)
    bad = simulate(Plant(load_plant_params(NO_WEARER)), FeedbackLinearizing(wrong), make_reference("step"), 300)
    assert not np.array_equal(good.tau_s, bad.tau_s)
    assert bad.tau_s[-1] == pytest.approx(1.0, abs=0.01)  # the feedback still converges
    with pytest.raises(ParameterError, match="model.spring.power_law_p"):
        FeedbackLinearizing.load_params({"model": {"spring": {"power_law_p": 0.5}}})


@pytest.mark.parametrize("name, cls", [("pd_star", PDStar), ("feedback_linearizing", FeedbackLinearizing),
                                       ("pd_star_ilc", PDStarILC), ("fl_ilc", FLILC),
                                       ("preview", Preview)])
def test_checked_in_yaml_equals_the_defaults(name: str, cls) -> None:
    data = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())[f"/**/{name}"]["ros__parameters"]
    data.pop("node")
    defaults = to_dict(cls.Params())
    defaults.pop("model", None)  # the model's defaults are the plant's (not repeated in the file)
    assert data == defaults
    assert cls.load_params(data) == cls.Params()


@pytest.mark.parametrize("ctrl", [PDStar(), FeedbackLinearizing()], ids=["pd_star", "fl"])
def test_compiled_loop_equals_per_cycle_calls_bit_for_bit(ctrl) -> None:
    """The offline loop and the node's per-cycle update() give the same numbers (ROS == offline)."""
    ref = make_reference("trapezoid_pulses", first_pulse_start_s=0.05)
    fast = simulate(Plant(PlantParams()), ctrl, ref, 1500)
    plant = Plant(PlantParams())
    ctrl.reset(plant.y[:K.N_MEAS].copy())
    refs = ref.sample(1500, plant.params.control_period_ns)
    y = [plant.y.copy()]
    for k in range(1500):
        u = ctrl.update(k * plant.params.control_period_ns * 1e-9, 1e-3, y[-1][:K.N_MEAS].copy(), refs[k])
        assert u == fast.commands[k]
        y.append(plant.step(u).y)
    assert np.array_equal(np.array(y), fast.outputs)
