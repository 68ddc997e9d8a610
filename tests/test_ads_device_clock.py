"""The samples of a device on its own clock (the hardware bridge's jlo/device/cycle), without a
network: a PLC cycle read twice, PLC cycles never read and the bridge's own commands are taken
back to one sample per PLC cycle with the setpoint the PLC's drive held (jlo_ident.device_clock)."""

from __future__ import annotations

import numpy as np
import pytest
from jlo_ident.core.motor import identify_motor
from jlo_ident.device_clock import on_device_clock
from jlo_ident.errors import DataError
from jlo_ident.rundata import run_from_arrays
from jlo_model.params import PlantParams
from jlo_sim.core.plant import Plant

from jlo_msgs_py import topics

PERIOD = 1_000_000


def _plc_log(n: int) -> tuple[np.ndarray, np.ndarray]:
    """What a PLC does over n cycles: the setpoint u[c] it held from cycle c to c + 1, and the
    measurement of cycle c (the disconnected motor of the simulated plant's kernel)."""
    from jlo_sim.core import kernel as K

    plant = Plant(PlantParams(configuration="disconnected"))
    u = np.zeros(n)
    for i, a in enumerate(range(100, n - 600, 700)):
        u[a:a + 200] = (20.0, -50.0, 80.0)[i % 3]
    cols = [K.Y_THETA_M, K.Y_THETA_E, K.Y_DTHETA_M, K.Y_DTHETA_E, K.Y_TAU_M, K.Y_TAU_S]
    y = np.zeros((n, 6))
    for c in range(n):
        y[c] = plant.y[cols]
        plant.step(float(u[c]))
    return u, y


def _bridge_reads(n_plc: int, rng: np.random.Generator) -> np.ndarray:
    """The PLC cycle each bridge cycle reads: mostly the next one, sometimes the same again, sometimes
    one or two later (two unsynchronised 1 kHz clocks on a loaded machine)."""
    steps = rng.choice([0, 1, 2, 3], size=n_plc, p=[0.04, 0.91, 0.04, 0.01])
    reads = 5 + np.cumsum(steps)
    return reads[reads < n_plc]


def _since(u: np.ndarray) -> np.ndarray:
    """The first cycle of the setpoint held in each cycle (the PLC's nSetpointCycle)."""
    change = np.concatenate(([True], u[1:] != u[:-1]))
    return np.maximum.accumulate(np.where(change, np.arange(u.size), 0))


@pytest.mark.parametrize("seed", [3, 5])  # 5: a step's edge falls in a gap
def test_a_run_on_the_device_clock_is_the_plcs_own_record(seed) -> None:
    u, y = _plc_log(2200)
    reads = _bridge_reads(u.size, np.random.default_rng(seed))
    k = np.arange(reads.size)
    # bridge cycle k publishes the state of PLC cycle reads[k] and the setpoint held before it;
    # its command (which the PLC applied on its own clock) is not what the PLC held
    meas = y[reads]
    device = {"cycle": k.astype(float), "device_cycle": reads.astype(float),
              "device_setpoint_rad_s": u[reads - 1], "device_setpoint_cycle": _since(u)[reads - 1].astype(float)}
    run = run_from_arrays("t", k * PERIOD, meas, k * PERIOD, u[reads], device=device)
    assert topics.DEVICE_CYCLE_FIELDS == tuple(device)
    plc = on_device_clock(run)
    c0, c1 = int(reads[0]), int(reads[-1])
    assert np.array_equal(plc.stamp_ns, np.arange(c0, c1) * PERIOD)
    assert np.array_equal(plc.command, u[c0:c1])  # every cycle's setpoint, read or not
    read = np.isin(np.arange(c0, c1), reads)
    assert np.array_equal(plc.dtheta_m[read], y[c0:c1, 2][read])  # every cycle read: exactly the PLC's
    assert not read.all() and "read twice" in plc.notes[-1] and "never read" in plc.notes[-1]
    # a cycle never read: the velocity filled consistently with the position (within 1 rad/s of
    # the PLC's on the steps of 20-80 rad/s; a linear fill misses by up to 6)
    assert np.max(np.abs(plc.dtheta_m - y[c0:c1, 2])) < 1.0
    # the motor fit sees the PLC's own record within 1 %; the bridge's samples as they are, not
    own = identify_motor(u[c0:c1], y[c0:c1, 2], 1000.0).second
    fit = identify_motor(plc.command, plc.dtheta_m, 1000.0).second
    assert fit.omega_n == pytest.approx(own.omega_n, rel=0.01) and fit.zeta == pytest.approx(own.zeta, rel=0.01)
    try:
        raw = identify_motor(run.command, run.dtheta_m, 1000.0).second
        assert abs(raw.zeta / own.zeta - 1.0) > 0.02 or abs(raw.omega_n / own.omega_n - 1.0) > 0.02
    except DataError:  # or no fit at all
        pass


def test_too_few_device_cycles_is_a_data_error() -> None:
    k = np.arange(5)
    run = run_from_arrays("t", k * PERIOD, np.zeros((5, 6)), k * PERIOD, np.zeros(5),
                          device={"cycle": k.astype(float), "device_cycle": np.full(5, 7.0),
                                  "device_setpoint_rad_s": np.zeros(5), "device_setpoint_cycle": np.zeros(5)})
    with pytest.raises(DataError, match="device"):
        on_device_clock(run)


def test_a_step_with_a_long_run_of_cycles_never_read_is_left_out() -> None:
    """A recorder that stalled for 20 cycles inside a step: the fill there is no step response, the
    step is left out (and said so): the fit is the PLC's own record's without that step (with the
    fill it was 6 % / 8 % off)."""
    from jlo_ident.identify import IdentifyOptions, identify_run

    u, y = _plc_log(2900)
    reads = _bridge_reads(u.size, np.random.default_rng(3))
    reads = reads[(reads < 805) | (reads > 825)]  # inside the second step (rise at cycle 800)
    k = np.arange(reads.size)
    device = {"cycle": k.astype(float), "device_cycle": reads.astype(float),
              "device_setpoint_rad_s": u[reads - 1], "device_setpoint_cycle": _since(u)[reads - 1].astype(float)}
    run = run_from_arrays("t", k * PERIOD, y[reads], k * PERIOD, u[reads], device=device)
    res = identify_run(run, "motor", IdentifyOptions(validate=False))
    assert res.ok, res.error
    assert any("1 step(s) left out" in n for n in res.notes), res.notes
    second = next(r for r in res.results if r.name == "motor.second_order")
    c0, c1 = int(reads[0]), int(reads[-1])
    keep = np.ones(u.size, bool)
    keep[700:1300] = False  # that step's record: 0.1 s before its rise to 0.5 s after
    keep[:c0] = keep[c1:] = False
    own = identify_motor(u[keep], y[keep, 2], 1000.0).second
    assert second.params["natural_frequency_rad_s"] == pytest.approx(own.omega_n, rel=0.01)
    assert second.params["damping_ratio"] == pytest.approx(own.zeta, rel=0.01)
