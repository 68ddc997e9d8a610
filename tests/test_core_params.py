"""Plant core, parameters: defaults file, validation messages, and the seeded sensor model."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from jlo_model.params import PlantParams, load_plant_params
from jlo_msgs_py.config import ParameterError, dump_ros_params, flatten, read_yaml, strip_ros_params
from jlo_sim.core import kernel as K
from jlo_sim.core.closed_loop import run_open_loop
from jlo_sim.core.plant import DEFAULT_PARAMS_FILE, Plant


def test_default_file_equals_the_dataclass_defaults() -> None:
    # The file also carries the ROS node's own groups (node, drive), which jlo_sim.node splits off;
    # the plant's part must list every plant parameter with its default value.
    data = strip_ros_params(read_yaml(DEFAULT_PARAMS_FILE), "plant")
    plant_groups = {f.name for f in dataclasses.fields(PlantParams)}
    plant_part = {k: v for k, v in data.items() if k in plant_groups}
    assert set(plant_part) == plant_groups
    from_file = load_plant_params(plant_part)
    assert from_file == PlantParams()
    file_leaves = {k for k in flatten_mapping(plant_part)}
    assert file_leaves == set(flatten(PlantParams()))  # every parameter is written out


def flatten_mapping(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten_mapping(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def test_thesis_numbers_are_the_defaults() -> None:
    p = PlantParams()
    m = p.motor
    assert (m.tf_a1_per_s, m.tf_a0_per_s2) == (666.9, 3.993e5)  # Sec. 3.2
    assert (m.acceleration_limit_rad_s2, m.velocity_limit_rad_s) == (24678.0, 628.0)
    assert (m.position_min_rad, m.position_max_rad) == (-40.0, 90.0)
    assert (m.rotor_inertia_kg_m2, m.torque_constant_nm_a, m.torque_limit_nm) == (1.4e-4, 0.40, 2.85)
    assert m.screw_ratio_m_rad == pytest.approx(0.005 / (2 * math.pi))
    assert (p.spring.power_law_k, p.spring.power_law_p) == (4.9039e4, 1.6274)  # Sec. 4.2
    assert p.load.polynomial_k == (1.8620e4, 5.7695e6, 1.1860e9, 5.4640e10, 1.6704e9)  # Eq. 4.8
    f = p.friction
    assert (f.alpha0_n, f.alpha1_n, f.alpha2_n_s_m, f.stribeck_velocity_m_s) == (30.0, 29.0, 14.15, 0.54)  # Eq. B.9
    assert (p.physics_rate_hz, p.control_rate_hz, p.substeps, p.control_period_ns) == (4000.0, 1000.0, 4, 1_000_000)
    assert p.sensors.enabled is False


def test_ros_params_file_and_dotted_overrides(tmp_path) -> None:
    path = tmp_path / "plant.yaml"
    path.write_text(dump_ros_params(PlantParams(control_rate_hz=500.0), "plant"))
    p = load_plant_params(path, {"motor.model": "third_order", "gait.stride_period_s": 1.2})
    assert (p.control_rate_hz, p.motor.model, p.gait.stride_period_s, p.substeps) == (500.0, "third_order", 1.2, 8)


@pytest.mark.parametrize(
    ("override", "fragments"),
    [
        ({"motor": {"acceleration_limit_rad_s2": -5}}, ["'motor.acceleration_limit_rad_s2'", "-5", "(0.0, inf)"]),
        ({"motor.velocity_limit_rad_s": "fast"}, ["'motor.velocity_limit_rad_s'", "'fast'", "not a number"]),
        ({"motor": {"model": "fourth"}}, ["'motor.model'", "'fourth'", "'second_order', 'third_order'"]),
        ({"physics_rate_hz": 8000.0}, ["'physics_rate_hz'", "8000.0", "[1000.0, 4000.0]"]),
        ({"physics_rate_hz": 2500.0}, ["'physics_rate_hz'", "2500.0", "integer multiple", "'control_rate_hz'"]),
        ({"gait": {"stride_period_s": 0.0}}, ["'gait.stride_period_s'", "0.0", "[0.2, 5.0]"]),
        ({"spring": {"power_law_p": 7}}, ["'spring.power_law_p'", "7", "[1.0, 5.0]"]),
        ({"load": {"deflection_limit_m": 0}}, ["'load.deflection_limit_m'", "0", "(0.0, inf)"]),
        ({"motor": {"position_min_rad": 10.0, "position_max_rad": 5.0}}, ["'motor.position_min_rad'", "10.0",
                                                                          "'motor.position_max_rad'"]),
        ({"initial_motor_position_rad": 100.0}, ["'initial_motor_position_rad'", "100.0", "[-40.0, 90.0]"]),
        ({"geometry": {"alpha_rad": 0.3}}, ["'geometry.alpha_rad'", "'geometry.beta_rad'", "Eq. 5.5"]),
        ({"spring": {"polynomial_k": [1, 2]}}, ["'spring.polynomial_k'", "[1.0, 2.0]", "5 coefficients"]),
        ({"sensors": {"seed": -1}}, ["'sensors.seed'", "-1", "[0, 9007199254740991]"]),
        ({"motr": {"model": "x"}}, ["unknown parameter 'motr'"]),
        ({"motor": {"acceleration_limit_rad_s2": float("nan")}}, ["'motor.acceleration_limit_rad_s2'", "not finite"]),
    ],
)
def test_validation_names_parameter_value_and_range(override: dict, fragments: list[str]) -> None:
    with pytest.raises(ParameterError) as err:
        load_plant_params(override)
    message = str(err.value)
    for fragment in fragments:
        assert fragment in message, message
    assert "\n" not in message


def test_malformed_yaml_is_a_clear_error(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant:\n  ros__parameters:\n    motor: [unclosed\n")
    with pytest.raises(ParameterError, match="malformed YAML in .*bad.yaml"):
        load_plant_params(bad)
    with pytest.raises(ParameterError, match="cannot read parameter file"):
        load_plant_params(tmp_path / "missing.yaml")
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("42\n")
    with pytest.raises(ParameterError, match="mapping at the top level"):
        load_plant_params(scalar)


def _noisy_run(seed: int | None, n: int = 2000, **sensors: object) -> np.ndarray:
    groups: dict = {"initial_motor_position_rad": 10.0}
    if seed is not None:
        groups["sensors"] = {"enabled": True, "seed": seed, **sensors}
    return run_open_loop(Plant(load_plant_params(groups)), np.zeros(n)).outputs


def test_sensor_noise_is_off_by_default() -> None:
    y = _noisy_run(None, 200)
    np.testing.assert_array_equal(y[:, K.Y_TAU_S], y[:, K.Y_TAU_S_TRUE])
    np.testing.assert_array_equal(y[:, K.Y_THETA_M], y[:, K.Y_THETA_M_TRUE])
    np.testing.assert_array_equal(y[:, K.Y_THETA_E], y[:, K.Y_THETA_E_TRUE])


def test_sensor_noise_is_seeded() -> None:
    a, b, c = _noisy_run(1), _noisy_run(1), _noisy_run(2)
    np.testing.assert_array_equal(a, b)
    noise_a = a[:, K.Y_TAU_S] - a[:, K.Y_TAU_S_TRUE]
    noise_c = c[:, K.Y_TAU_S] - c[:, K.Y_TAU_S_TRUE]
    assert not np.any(noise_a == noise_c)
    np.testing.assert_array_equal(a[:, K.Y_TAU_S_TRUE], c[:, K.Y_TAU_S_TRUE])  # physics untouched
    for noise in (noise_a, noise_c):
        assert abs(noise.mean()) < 0.005 and noise.std() == pytest.approx(0.05, rel=0.1)
        assert abs(np.corrcoef(noise[1:], noise[:-1])[0, 1]) < 0.1  # white


def test_loadcell_offset_and_encoder_quantisation() -> None:
    y = _noisy_run(3, 500, loadcell_noise_std_nm=0.0, loadcell_offset_nm=0.2, motor_encoder_counts_per_rev=4096,
                   ankle_encoder_counts_per_rev=16384)
    np.testing.assert_allclose(y[:, K.Y_TAU_S] - y[:, K.Y_TAU_S_TRUE], 0.2, rtol=1e-12)
    for meas, true, counts in ((K.Y_THETA_M, K.Y_THETA_M_TRUE, 4096), (K.Y_THETA_E, K.Y_THETA_E_TRUE, 16384)):
        q = 2 * math.pi / counts
        err = y[:, true] - y[:, meas]
        assert np.all(err >= 0.0) and np.all(err < q)
        np.testing.assert_allclose(y[:, meas] / q, np.round(y[:, meas] / q), atol=1e-6)


def _velocity_run(sensors: dict | None, n: int = 1500) -> np.ndarray:
    groups: dict = {"initial_motor_position_rad": 10.0}
    if sensors is not None:
        groups["sensors"] = {"enabled": True, "seed": 3, **sensors}
    commands = 40.0 * np.sin(np.arange(n) * 0.01)
    return run_open_loop(Plant(load_plant_params(groups)), commands).outputs


def test_velocities_come_from_the_quantized_encoders_with_sensors_on() -> None:
    """With quantized encoders the velocities on /jlo/state are the drive's estimate (filtered
    count differences), not the exact state; without sensors they are exact, as before."""
    exact = _velocity_run(None)
    sensed = _velocity_run({"motor_encoder_counts_per_rev": 8192, "ankle_encoder_counts_per_rev": 4096})
    again = _velocity_run({"motor_encoder_counts_per_rev": 8192, "ankle_encoder_counts_per_rev": 4096})
    np.testing.assert_array_equal(sensed, again)  # seeded, deterministic
    np.testing.assert_array_equal(sensed[:, K.Y_THETA_M_TRUE], exact[:, K.Y_THETA_M_TRUE])  # physics untouched
    for col, counts, fc in ((K.Y_DTHETA_M, 8192, 500.0), (K.Y_DTHETA_E, 4096, 50.0)):
        err = sensed[1:, col] - exact[1:, col]
        assert np.any(err != 0.0)
        # A count difference per 1 ms cycle is one count / 1 ms; the low-pass adds its lag on top.
        q_rate = 2 * math.pi / counts / 1e-3
        lag = np.max(np.abs(np.diff(exact[:, col]))) / (1.0 - math.exp(-2 * math.pi * fc * 1e-3))
        assert np.max(np.abs(err)) < 2 * q_rate + lag
    # The reset starts the filter at the exact velocity (a drive already running).
    assert sensed[0, K.Y_DTHETA_E] == exact[0, K.Y_DTHETA_E]
    # Counts 0 = an ideal encoder: exact velocities even with the sensors on.
    noisy_only = _velocity_run({})
    np.testing.assert_array_equal(noisy_only[:, K.Y_DTHETA_M], exact[:, K.Y_DTHETA_M])
    np.testing.assert_array_equal(noisy_only[:, K.Y_DTHETA_E], exact[:, K.Y_DTHETA_E])


def test_realistic_sensor_file_loads_and_labels_every_value() -> None:
    from importlib.resources import files

    path = files("jlo_sim") / "config" / "sensors_realistic.yaml"
    pp = load_plant_params(str(path))
    assert pp.sensors.enabled and pp.sensors.motor_encoder_counts_per_rev > 0
    assert pp.sensors.ankle_encoder_counts_per_rev > 0
    text = path.read_text()
    for name in ("loadcell_noise_std_nm", "motor_encoder_counts_per_rev", "ankle_encoder_counts_per_rev",
                 "motor_velocity_filter_hz", "ankle_velocity_filter_hz"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(name))
        assert "assumption" in line
