"""The sensors as the device has them: encoders, sole force sensors, the IMU built from Drake
systems, the estimator's perturbed start, and the checked estimator settings."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from controllers.config import load_estimator_config, scale_imu
from controllers.imu import add_pelvis_imu
from controllers.sensing import JointEncoders
from exotools.conventions import StateConverter
from exotools.errors import ExotoolsError
from exotools.model.loaders import add_to_plant, load_pinocchio
from exotools.simulation.closed_loop import initial_state, run_simulation
from tests.conftest import user_run


def _floating_plant(urdf, time_step=1e-3):
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=time_step), builder)
    add_to_plant(plant, urdf)
    plant.Finalize()
    return builder, plant, StateConverter(plant, load_pinocchio(urdf))


def test_joint_state_indices_pick_the_encoders_reading_out_of_a_drake_state(library):
    builder, plant, converter = _floating_plant(library.model["urdf"])
    q, v = initial_state(library, 0.15)
    x = converter.x_to_drake(q, v)
    np.testing.assert_array_equal(
        x[converter.joint_state_indices()], np.concatenate([q[7:], v[6:]])
    )


def test_encoders_quantize_the_angles_and_add_their_noise(library):
    builder, plant, converter = _floating_plant(library.model["urdf"])
    resolution = 2 * np.pi / 2**12  # coarse, to see it
    encoders = JointEncoders(converter, angle_std=0.0, resolution=resolution, rate_std=0.5)
    context = encoders.CreateDefaultContext()
    q, v = initial_state(library, 0.15)
    encoders.plant_state_port.FixValue(context, converter.x_to_drake(q, v))
    white = np.linspace(-1.0, 1.0, 24)
    encoders.white_port.FixValue(context, white)
    reading = encoders.joint_state_port.Eval(context)
    angles = reading[:12]
    np.testing.assert_allclose(angles / resolution, np.round(angles / resolution), atol=1e-9)
    assert np.max(np.abs(angles - q[7:])) <= resolution / 2 + 1e-12
    np.testing.assert_allclose(reading[12:], v[6:] + 0.5 * white[12:])
    # with angle noise: the nearest step to the noisy angle, as np.round has it
    noisy = JointEncoders(converter, angle_std=0.01, resolution=resolution, rate_std=0.5)
    context = noisy.CreateDefaultContext()
    noisy.plant_state_port.FixValue(context, converter.x_to_drake(q, v))
    noisy.white_port.FixValue(context, white)
    expected = np.round((q[7:] + 0.01 * white[:12]) / resolution) * resolution
    np.testing.assert_allclose(noisy.joint_state_port.Eval(context)[:12], expected, atol=1e-12)
    with pytest.raises(ValueError, match="angle_std"):
        JointEncoders(converter, angle_std=float("nan"))


def test_the_imu_reads_gravity_and_its_bias_walks_as_configured(library):
    """The robot at rest with gravity off: the ideal readings are zero, so the IMU reads its
    bias (which starts where it was set and walks slowly) plus white noise of the configured
    spread."""
    builder, plant, converter = _floating_plant(library.model["urdf"])
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    settings = load_estimator_config().imu
    bias = np.array([0.01, -0.02, 0.03, 0.1, -0.2, 0.3])
    imu = add_pelvis_imu(builder, plant, settings, 1e-3, bias)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(12)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    from pydrake.systems.primitives import LogVectorOutput

    log = LogVectorOutput(imu.imu_port, builder, 1e-3)
    bias_log = LogVectorOutput(imu.bias_port, builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    from pydrake.common import RandomGenerator

    diagram.SetRandomContext(simulator.get_mutable_context(), RandomGenerator(3))
    simulator.AdvanceTo(4.0)
    samples = log.FindLog(simulator.get_context()).data().T[1:]
    biases = bias_log.FindLog(simulator.get_context()).data().T
    np.testing.assert_allclose(biases[0], bias)
    noise = samples - biases[1:]  # at rest with no gravity the ideal reading is zero
    std = noise.std(axis=0)
    expected = np.r_[[settings.gyro_std] * 3, [settings.accel_std] * 3]
    np.testing.assert_allclose(std, expected, rtol=0.1)
    # the bias walk over 4 s: its spread ~ walk * sqrt(4 s), far below the white noise
    drift = np.abs(biases[-1] - bias)
    walk = np.r_[[settings.gyro_bias_walk] * 3, [settings.accel_bias_walk] * 3]
    assert np.all(drift < 5 * walk * 2.0) and np.any(drift > 0.0)


def test_the_estimator_converges_from_a_perturbed_start(library_file, tmp_path):
    """Started 0.3 m/s and 5 cm off (and tilted), the invariant EKF finds the true pelvis
    velocity within a second and then tracks it."""
    settings = tmp_path / "estimator.toml"
    settings.write_text(
        "[initial_std]\norientation = 0.05\nvelocity = 0.3\nposition = 0.05\n"
        "[start]\nperturbed = true\n"
    )
    resolved = user_run(
        library_file,
        velocity=0.15,
        start="orbit",
        duration_s=4.0,
        regulator="none",
        estimator_file=str(settings),
        seed=5,
    )
    logs = run_simulation(resolved).logs
    times, pelvis = logs["pelvis"]
    _, estimate = logs["estimate"]
    error = np.linalg.norm(estimate[:, 3:6] - pelvis[:, 6:9], axis=1)
    assert error[0] > 0.1  # it did start off
    late = times > 1.0
    assert np.sqrt(np.mean(error[late] ** 2)) < 0.03
    tilt_error = np.abs(estimate[late, :2] - pelvis[late, 3:5])
    assert np.max(tilt_error) < 0.01


def test_estimator_settings_are_checked_and_overlaid(tmp_path):
    defaults = load_estimator_config()
    assert defaults.start.perturbed is True
    good = tmp_path / "good.toml"
    good.write_text("[encoders]\nangle_std_rad = 0.001\n")
    merged = load_estimator_config(good)
    assert merged.encoders.angle_std_rad == 0.001
    assert merged.encoders.resolution_rad == defaults.encoders.resolution_rad
    for text, message in (
        ("[imu]\ngyro_std = nan\n", "imu.gyro_std"),
        ("[imu]\ngyro_std = -1.0\n", "imu.gyro_std"),
        ("[imu]\ngyro_sd = 0.1\n", "unknown key 'imu.gyro_sd'"),
        ("[gyro]\nstd = 0.1\n", r"unknown table \[gyro\]"),
        ("[start]\nperturbed = 1\n", "true or false"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ExotoolsError, match=message):
            load_estimator_config(bad)


def test_the_imu_scales_move_the_sensor_and_the_filter_together():
    base = load_estimator_config()
    scaled = scale_imu(base, noise=4.0, bias=10.0)
    assert scaled.imu.gyro_std == 4.0 * base.imu.gyro_std
    assert scaled.filter.accel == 4.0 * base.filter.accel
    assert scaled.imu.accel_bias_walk == 10.0 * base.imu.accel_bias_walk
    assert scaled.initial_std.gyro_bias == 10.0 * base.initial_std.gyro_bias
    assert scaled.filter.kinematics == base.filter.kinematics
    assert base.imu.gyro_std == load_estimator_config().imu.gyro_std  # unchanged
    with pytest.raises(ExotoolsError, match="noise scale"):
        scale_imu(base, noise=float("inf"))
