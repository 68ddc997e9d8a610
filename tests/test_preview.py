"""The preview controller and /jlo/reference/horizon."""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import numpy as np
from controller_util import CycleRecorder, overrides, plant_node, running
from jlo_controller.controller_node import ControllerNode
from jlo_controller.core import FeedbackLinearizing, create, make_reference, simulate
from jlo_controller.core.preview import Preview, PreviewParams, horizon_values
from jlo_controller.reference_node import ReferenceNode
from jlo_model.params import PlantParams
from jlo_sim.core import kernel as K
from jlo_sim.core.plant import Plant
from rosutil import spin_until

from jlo_msgs_py import topics

N = 900
H = 250
FIRST = 0.2  # first pulse start [s]
PERIOD_NS = PlantParams().control_period_ns


def _reference():
    return make_reference("trapezoid_pulses", first_pulse_start_s=FIRST)


def _horizon(ref, n: int = N, h: int = H):
    ahead = horizon_values(ref, 0, n + h, PERIOD_NS)
    return lambda k: ahead[k:k + h]


@contextmanager
def busy_planner(ctrl: Preview):
    """The planner's one worker thread busy until the block ends: every plan the controller submits
    meanwhile queues behind it and is late when its cycle comes, whatever the machine's load (the
    controller's own lazily made pool, a real single-thread executor, taken by a task first)."""
    gate = threading.Event()
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="preview-plan")
    pool.submit(gate.wait)
    ctrl._pool = pool
    try:
        yield
    finally:
        gate.set()
        pool.shutdown(wait=True)


def _sse(run) -> float:
    e = run.tau_s[:-1] - run.references[:, 0]
    return float(e @ e)


def test_preview_without_horizon_is_fl_ff_bit_for_bit() -> None:
    ref = _reference()
    fl = simulate(Plant(PlantParams()), FeedbackLinearizing(), ref, N)
    no_topic = simulate(Plant(PlantParams()), Preview(), ref, N)  # no horizon at all
    flat = simulate(Plant(PlantParams()), Preview(), ref, N,  # a horizon that shows nothing coming
                    horizon=lambda k: np.zeros(H))
    empty = simulate(Plant(PlantParams()), Preview(), ref, N, horizon=lambda k: np.zeros(0))  # H = 0
    for run in (no_topic, flat, empty):
        assert np.array_equal(run.outputs, fl.outputs) and np.array_equal(run.commands, fl.commands)


def test_preview_plans_ahead_and_beats_fl_ff_on_a_pulse() -> None:
    ref = _reference()
    ctrl = create("preview")
    fl = simulate(Plant(PlantParams()), FeedbackLinearizing(), ref, N)
    pv = simulate(Plant(PlantParams()), ctrl, ref, N, horizon=_horizon(ref))
    assert ctrl.plans == 1 and ctrl.horizon_missing == 0
    k0 = int(FIRST * 1000)
    assert np.array_equal(pv.commands[:k0 - 81], fl.commands[:k0 - 81])  # identical until the plan
    assert pv.outputs[k0, K.Y_THETA_M] > fl.outputs[k0, K.Y_THETA_M] + 1.0  # moving before the pulse
    assert _sse(pv) < 0.5 * _sse(fl)


def _lockstep(ctx, horizon_cycles: int, params: dict | None = None, extra=(), until=None, busy=False,
              plant_params: dict | None = None):
    plant = plant_node(ctx, {"node.max_cycles": N, **(plant_params or {})})
    ref = ReferenceNode(context=ctx, parameter_overrides=overrides(
        {"pulses.first_pulse_start_s": FIRST, "node.horizon_cycles": horizon_cycles}))
    ctrl = ControllerNode("preview", context=ctx, parameter_overrides=overrides(params or {}))
    rec = CycleRecorder(ctx)
    assert ctrl.autostart()
    with running(ctx, plant, ref, ctrl, rec.node, *extra) as run, \
            (busy_planner(ctrl.core) if busy else contextlib.nullcontext()):
        assert spin_until(run.ex, lambda: plant.finished, 120.0), f"plant stopped at cycle {plant.plant.cycle}"
        assert spin_until(run.ex, lambda: rec.has_cycles(N), 20.0), "the recorder missed the last cycles"
        ctrl.trigger_deactivate()  # publishes the final counters
        if until is not None:
            assert spin_until(run.ex, until, 10.0), "the node's final /diagnostics did not come"
    sources, commands = rec.single_commands(N)
    return ctrl, rec, commands


def test_preview_through_ros_equals_offline_bit_for_bit(ros_context) -> None:
    ctrl, rec, commands = _lockstep(ros_context, H)
    ref = _reference()
    core = Preview()
    offline = simulate(Plant(PlantParams()), core, ref, N, horizon=_horizon(ref))
    assert core.plans == 1
    assert np.array_equal(rec.state_array(N + 1), offline.outputs[:, :K.N_MEAS])
    assert np.array_equal(commands, offline.commands)
    assert ctrl.horizon_missing == 0


def test_preview_with_a_quantized_ankle_encoder_through_ros_equals_offline_bit_for_bit(ros_context) -> None:
    # the ankle angle estimated within the encoder's count (core/ankle_estimate.py) on both paths
    sensors = {"enabled": True, "seed": 3, "ankle_encoder_counts_per_rev": 4096}
    ctrl, rec, commands = _lockstep(ros_context, H, plant_params={f"sensors.{k}": v for k, v in sensors.items()})
    ref = _reference()
    pp = PlantParams()
    pp = dataclasses.replace(pp, sensors=dataclasses.replace(pp.sensors, **sensors))
    offline = simulate(Plant(pp), Preview(), ref, N, horizon=_horizon(ref))
    assert np.array_equal(rec.state_array(N + 1), offline.outputs[:, :K.N_MEAS])
    assert np.array_equal(commands, offline.commands)
    raw = simulate(Plant(pp), Preview(PreviewParams(ankle_encoder_counts_per_rev=0)), ref, N, horizon=_horizon(ref))
    assert not np.array_equal(raw.commands, offline.commands)  # the estimate is what drove


def test_preview_without_the_horizon_topic_warns_and_runs_as_fl_ff(ros_context, capfd) -> None:
    ctrl, rec, commands = _lockstep(ros_context, 0)
    fl = simulate(Plant(PlantParams()), FeedbackLinearizing(), _reference(), N)
    assert np.array_equal(commands, fl.commands)
    assert ctrl.horizon_missing >= N
    err = capfd.readouterr().err
    assert f"no {topics.REFERENCE_HORIZON} publisher" in err, err[-2000:]


def test_a_plan_made_in_the_worker_thread_drives_exactly_plan_delay_cycles_later() -> None:
    ref = _reference()
    ahead = horizon_values(ref, 0, N + H, PERIOD_NS)
    kd = int(np.flatnonzero(ahead != ahead[0])[0])  # first cycle whose reference departs
    fl = simulate(Plant(PlantParams()), FeedbackLinearizing(), ref, N)
    runs = []
    for _ in range(2):
        ctrl = Preview()
        runs.append(simulate(Plant(PlantParams()), ctrl, ref, N, horizon=_horizon(ref)))
        assert ctrl.plans == 1
    p = ctrl.params
    assert p.plan_delay_cycles > 1  # the default plans in the worker thread
    k_apply = kd - p.plan_lead_cycles + p.plan_delay_cycles  # planned at kd - lead, drives from + D
    diff = np.flatnonzero(runs[0].commands != fl.commands)
    assert diff[0] == k_apply
    assert np.array_equal(runs[0].commands, runs[1].commands)  # the thread changes nothing
    sync = Preview(type(p)(plan_delay_cycles=1, plan_lead_cycles=p.plan_lead_cycles - p.plan_delay_cycles + 1))
    rs = simulate(Plant(PlantParams()), sync, ref, N, horizon=_horizon(ref))
    assert np.flatnonzero(rs.commands != fl.commands)[0] == kd - sync.params.plan_lead_cycles + 1


def test_inverting_the_drives_velocity_loop_along_the_plan_tracks_it_better() -> None:
    # Eq. 3.4 inverted along the planned positions (drive_lag_compensation, plan_space position; the
    # command plan plans the commands themselves): the motor's velocity
    # follows the plan's instead of lagging it at every change of acceleration
    ref = _reference()
    sse = {}
    for comp in (True, False):
        ctrl = Preview(PreviewParams(plan_space="position", drive_lag_compensation=comp))
        sse[comp] = _sse(simulate(Plant(PlantParams()), ctrl, ref, N, horizon=_horizon(ref)))
        assert ctrl.plans == 1
    assert sse[True] < 0.95 * sse[False], sse


def test_a_reference_that_keeps_departing_is_planned_back_to_back() -> None:
    # the next plan is made plan_delay_cycles before the driving one ends, so it takes over at once
    ref = make_reference("sine", amplitude_nm=2.0, frequency_hz=2.0)
    n = 1500
    ahead = horizon_values(ref, 0, n + H, PERIOD_NS)
    ctrl = Preview()
    simulate(Plant(PlantParams()), ctrl, ref, n, horizon=lambda k: ahead[k:k + H])
    d = ctrl.params.plan_delay_cycles
    span = H - 1 - d  # a plan made at k drives k + D .. k + H - 1; the next is made at k + H - 1 - D
    assert ctrl.plans == len(range(0, n - d, span))


def test_a_late_plan_falls_back_to_fl_ff_and_is_counted_instead_of_blocking_the_cycle() -> None:
    # late_plan: fall_back (a plant on wall time). The planner's thread is busy for the whole run,
    # so the first pulse's plan is late at the cycle it should drive from and is dropped without
    # waiting for it; while the dropped plan still runs no other is started: every pulse runs as
    # FL+FF, bit for bit (the wait default of the same loop applies every plan: the test below)
    ref = _reference()
    n = 2200  # pulses at 0.2, 1.175 and 2.15 s
    ahead = horizon_values(ref, 0, n + H, PERIOD_NS)
    ctrl = Preview(PreviewParams(late_plan="fall_back"))
    with busy_planner(ctrl):
        pv = simulate(Plant(PlantParams()), ctrl, ref, n, horizon=lambda k: ahead[k:k + H])
    fl = simulate(Plant(PlantParams()), FeedbackLinearizing(), ref, n)
    assert ctrl.late_plans == 1 and ctrl.plans == 0  # the first pulse's, never applied
    assert ctrl.counters()["late_plans"] == ctrl.late_plans
    assert np.array_equal(pv.commands, fl.commands)
    waited = Preview()
    simulate(Plant(PlantParams()), waited, ref, n, horizon=lambda k: ahead[k:k + H])
    assert waited.late_plans == 0 and waited.plans >= 3


def test_the_node_counts_late_plans_on_diagnostics_and_does_not_wait_for_them(ros_context) -> None:
    # plan_delay_cycles = 2 and the planner's thread busy for the whole run: every plan is late at
    # its cycle; with late_plan fall_back the node drops it instead of waiting, the pulse runs as
    # FL+FF bit for bit, and /diagnostics says so
    from diagnostic_msgs.msg import DiagnosticArray
    from jlo_controller.ros_common import qos_profile
    from rclpy.node import Node

    seen: list[dict[str, str]] = []
    watcher = Node("diag_watcher", context=ros_context)
    watcher.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: seen.extend(
        {kv.key: kv.value for kv in st.values} for st in m.status if st.name == "jlo_controller/preview"),
        qos_profile(topics.spec(topics.DIAGNOSTICS).qos))
    ctrl, rec, commands = _lockstep(ros_context, H, {"late_plan": "fall_back", "plan_delay_cycles": 2},
                                    extra=(watcher,), until=lambda: any(int(v["commands_sent"]) == N for v in seen),
                                    busy=True)
    assert seen and int(seen[-1]["late_plans"]) == 1 and int(seen[-1]["plans"]) == 0, seen
    assert int(seen[-1]["commands_sent"]) == N
    fl = simulate(Plant(PlantParams()), FeedbackLinearizing(), _reference(), N)
    assert np.array_equal(commands, fl.commands)
