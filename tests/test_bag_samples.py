"""The committed sample bags (bags/, made by bags/make_samples.sh from real runs of the ROS graph).

They are committed, so nothing here is skipped: a missing or unreadable sample fails. Checked:
layout and size, readable by the reader API, rosbags' AnyReader and the ``mcap`` reader with
identical bytes, the contract's columns, and that every per-cycle message equals what the offline
core computes for the same run today (the ROS plant runs in lock-step, so a recording is
deterministic; a failure here after a model change means: re-run ``bash bags/make_samples.sh``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from jlo_msgs_py.bag import BagReader
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from jlo_msgs_py import topics

BAGS = Path(__file__).resolve().parents[1] / "bags"
PULSES = BAGS / "pulses_pd_star" / "bag"
MOTOR = BAGS / "motor_steps" / "bag"
MAX_BYTES = 4 * 1024 * 1024
REGENERATE = "re-run `bash bags/make_samples.sh` if the plant, controller or scenario changed on purpose"


def _unique_by_stamp(arr, *columns: str) -> tuple[np.ndarray, ...]:
    """Stamps and columns with re-sent duplicates dropped, after checking that every duplicate
    holds the same values as the first message with its stamp (a re-send is the message again)."""
    stamps, first, inverse = np.unique(arr.stamp_ns, return_index=True, return_inverse=True)
    out = [stamps]
    for c in columns:
        col = arr[c]
        np.testing.assert_array_equal(col, col[first][inverse], err_msg=f"{arr.topic} {c}: a duplicate differs")
        out.append(col[first])
    return tuple(out)


@pytest.mark.parametrize("path", [PULSES, MOTOR], ids=["pulses", "motor_steps"])
def test_sample_bag_layout_and_third_party_readers(path: Path) -> None:
    assert (path / "metadata.yaml").is_file(), f"{path} is missing: {REGENERATE}"
    mcaps = sorted(path.glob("*.mcap"))
    assert [m.name for m in mcaps] == ["bag.mcap"]
    assert sum(f.stat().st_size for f in path.iterdir()) < MAX_BYTES
    with BagReader(path) as bag:
        assert bag.health.closed_cleanly, bag.health.summary()
        assert bag.custom_data["jlo.received_messages"] == bag.custom_data["jlo.written_messages"] == \
            str(bag.message_count)
        ours = [(m.topic, m.log_time_ns, m.data) for m in bag.messages()]
        types = {n: t.msgtype for n, t in bag.topics.items()}
    for name, msgtype in types.items():
        assert topics.spec(name).type == msgtype, name
    with AnyReader([path]) as r:
        theirs = [(c.topic, t, bytes(d)) for c, t, d in r.messages()]
        # rosbags' deserializer is strict (it refuses trailing bytes): every message must pass
        decoded_by_rosbags = [(c.topic, r.deserialize(d, c.msgtype)) for c, _t, d in r.messages()]
    assert sorted(theirs) == sorted(ours)
    state = topics.resolve(topics.STATE)
    n_state = sum(1 for t, m in decoded_by_rosbags if t == state and m.name == ["motor", "ankle"])
    with mcaps[0].open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = [(c.topic, m.log_time, m.data) for _s, c, m, _d in reader.iter_decoded_messages()]
    assert sorted(decoded) == sorted(ours)
    assert n_state == sum(1 for t, _l, _d in ours if t == state) > 3000


def test_pulse_sample_through_the_reader_api() -> None:
    with BagReader(PULSES) as bag:
        assert all(t in bag.topics for t in (topics.STATE, topics.COMMAND, topics.REFERENCE, topics.GAIT_PHASE,
                                             topics.PLANT_INTERNALS, topics.DRIVE_STATUS, topics.DIAGNOSTICS))
        state = bag.topic_arrays(topics.STATE)
        cmd = bag.topic_arrays(topics.COMMAND)
        ref = bag.topic_arrays(topics.REFERENCE)
        internals = bag.topic_arrays(topics.PLANT_INTERNALS)
        drive = bag.topic_arrays(topics.DRIVE_STATUS)
        # several topics in one pass over the file: the same columns as one topic at a time
        together = bag.arrays(topics.STATE, topics.COMMAND, topics.PLANT_INTERNALS, topics.DRIVE_STATUS)
    for name, alone in ((topics.STATE, state), (topics.COMMAND, cmd), (topics.PLANT_INTERNALS, internals),
                        (topics.DRIVE_STATUS, drive)):
        both = together[name]
        assert both.names == alone.names and len(both) == len(alone) > 0
        np.testing.assert_array_equal(both.log_time_ns, alone.log_time_ns)
        for field in alone.names:
            np.testing.assert_array_equal(both[field], alone[field])
    stamps, tau_s = _unique_by_stamp(state, "tau_s_nm")
    # 3 s scored plus the runner's unscored tail: every cycle the plant ran (params/plant.yaml)
    plant_yaml = yaml.safe_load((PULSES.parent / "params" / "plant.yaml").read_text())
    n = int(plant_yaml["plant"]["ros__parameters"]["node"]["max_cycles"]) + 1
    assert n > 3001
    np.testing.assert_array_equal(stamps, np.arange(n) * 1_000_000)
    assert state["measurement"].shape == (len(state), 6)
    # the controller answered every state but the last, once (the commands carry the state's stamp)
    np.testing.assert_array_equal(np.unique(cmd.stamp_ns), stamps[: len(np.unique(cmd.stamp_ns))])
    assert len(np.unique(cmd.stamp_ns)) >= 3000
    # the 10 Nm pulses (first at 0.5 s, 0.1 s long, every 0.975 s) and the loadcell following them
    rs, tau_des = _unique_by_stamp(ref, "tau_des_nm")
    assert tau_des.max() == pytest.approx(10.0) and tau_des[rs < 500_000_000].max() == 0.0
    in_pulse = (rs >= 540_000_000) & (rs < 580_000_000)
    assert np.all(tau_des[in_pulse] == 10.0)
    k = np.searchsorted(stamps, 600_000_000)
    assert tau_s[k] > 5.0 and abs(tau_s[np.searchsorted(stamps, 400_000_000)]) < 5.0
    assert set(internals.names) >= set(topics.INTERNALS_FIELDS)
    np.testing.assert_array_equal(np.unique(internals["cycle"]), np.arange(n))
    assert "enabled" in set(drive["message"])


def test_motor_sample_through_the_reader_api() -> None:
    with BagReader(MOTOR) as bag:
        marker = json.loads(bag.topic_arrays(topics.IDENT_EXPERIMENT)["data"][0])
        state = bag.topic_arrays(topics.STATE)
        cmd = bag.topic_arrays(topics.COMMAND)
    assert marker["experiment"] == "motor" and marker["settings"]["levels_rpm"] == [100, 500, 1000, 3000, 7000]
    assert marker["plant_setup"] == {"configuration": "disconnected"}
    stamps, u = _unique_by_stamp(cmd, "motor_velocity_command_rad_s")
    levels = np.array([100, 500, 1000, 3000, 7000]) * 2 * np.pi / 60
    used = np.unique(u[u != 0])
    np.testing.assert_allclose(used, levels)
    _s, dtheta = _unique_by_stamp(state, "dtheta_m_rad_s")
    assert dtheta.max() > 300.0  # the motor followed the steps


def test_samples_equal_the_offline_core_today() -> None:
    """Lock-step recordings are deterministic: every per-cycle value in the samples is what the
    offline path computes now, bit for bit."""
    from jlo_controller.experiments.offline import run_controller
    from jlo_controller.experiments.scenario import load_scenario
    from jlo_ident.core import excitation

    from jlo_ident import offline as ident_offline

    scenario = load_scenario("pulses").shortened()
    trace = run_controller(scenario, scenario.controller("PD*"))
    with BagReader(PULSES) as bag:
        stamps, *meas = _unique_by_stamp(bag.topic_arrays(topics.STATE), "theta_m_rad", "theta_e_rad",
                                         "dtheta_m_rad_s", "tau_s_nm")
        cs, u = _unique_by_stamp(bag.topic_arrays(topics.COMMAND), "motor_velocity_command_rad_s")
    n = min(len(stamps), len(trace.stamp_ns))
    np.testing.assert_array_equal(stamps[:n], trace.stamp_ns[:n])
    for got, want, name in zip(meas, (trace.theta_m, trace.theta_e, trace.dtheta_m, trace.tau_s),
                               ("theta_m", "theta_e", "dtheta_m", "tau_s"), strict=True):
        np.testing.assert_array_equal(got[:n], want[:n], err_msg=f"pulses {name}: {REGENERATE}")
    m = min(len(cs), len(trace.command))
    np.testing.assert_array_equal(u[:m], trace.command[:m], err_msg=f"pulses command: {REGENERATE}")

    exc = excitation.motor_steps(levels_rpm=[100, 500, 1000, 3000, 7000])
    _params, res = ident_offline.simulate(exc, {"gait": {"mode": "locked"}})  # as make_samples.sh runs the plant
    with BagReader(MOTOR) as bag:
        stamps, meas = _unique_by_stamp(bag.topic_arrays(topics.STATE), "measurement")
        cs, u = _unique_by_stamp(bag.topic_arrays(topics.COMMAND), "motor_velocity_command_rad_s")
    np.testing.assert_array_equal(stamps, np.arange(len(stamps)) * 1_000_000)
    n = min(len(meas), res.outputs.shape[0])
    assert n > 3000
    np.testing.assert_array_equal(meas[:n], res.outputs[:n, :6], err_msg=f"motor steps: {REGENERATE}")
    np.testing.assert_array_equal(u[: len(res.commands)], res.commands, err_msg=f"motor steps: {REGENERATE}")
