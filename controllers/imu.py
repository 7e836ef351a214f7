"""A MEMS-like IMU on the pelvis, built from Drake systems only (no Python per tick).

Drake's Gyroscope and Accelerometer give the ideal readings; a seeded RandomSource drives white
noise (a Gain) and a bias random walk (a discrete LinearSystem x⁺ = x + σ_walk √dt w); an Adder
sums ideal + bias + noise. Each sample is read as the plant steps, at the RandomSource's rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    Adder,
    Demultiplexer,
    LinearSystem,
    MatrixGain,
    Multiplexer,
    RandomSource,
)
from pydrake.systems.sensors import Accelerometer, Gyroscope

from controllers.config import ImuSettings

#: the sample period the white-noise levels of `ImuSettings` are given for
IMU_RATE_PERIOD_S = 1e-3


@dataclass(frozen=True)
class PelvisImu:
    """The IMU's output ports: `imu` = [ω, a] (sensor frame, noisy) and `bias` (its biases)."""

    imu_port: OutputPort
    bias_port: OutputPort


def add_pelvis_imu(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    noise: ImuSettings,
    period: float,
    initial_bias: np.ndarray,
) -> PelvisImu:
    """Wire the gyroscope and accelerometer to the plant's body ports (their AddToDiagram is
    not bound in Python) and the seeded noise behind them.

    noise: standard deviations per sample at 1 kHz (`gyro_std`, `accel_std`; at another
    `period` scaled by √(1 ms / period), the same noise density) and per √s (`gyro_bias_walk`,
    `accel_bias_walk`); `initial_bias` (6) is the biases' value at t = 0.
    """
    body = plant.GetBodyByName("pelvis")
    gravity = plant.gravity_field().gravity_vector()
    gyro = builder.AddNamedSystem("gyroscope", Gyroscope(body, RigidTransform()))
    accel = builder.AddNamedSystem("accelerometer", Accelerometer(body, RigidTransform(), gravity))
    for sensor in (gyro, accel):
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(), sensor.get_body_velocities_input_port()
        )
    builder.Connect(
        plant.get_body_spatial_accelerations_output_port(),
        accel.get_body_accelerations_input_port(),
    )
    ideal = builder.AddNamedSystem("imu_ideal", Multiplexer([3, 3]))
    builder.Connect(gyro.get_measurement_output_port(), ideal.get_input_port(0))
    builder.Connect(accel.get_measurement_output_port(), ideal.get_input_port(1))

    white = builder.AddNamedSystem(
        "imu_white_noise", RandomSource(RandomDistribution.kGaussian, 12, period)
    )
    split = builder.AddNamedSystem("imu_noise_split", Demultiplexer([6, 6]))
    builder.Connect(white.get_output_port(), split.get_input_port())
    # the levels are per sample at 1 kHz: another period keeps the noise density
    per_sample = np.sqrt(IMU_RATE_PERIOD_S / period)
    sigma = np.concatenate([np.full(3, noise.gyro_std), np.full(3, noise.accel_std)]) * per_sample
    walk = np.concatenate(
        [np.full(3, noise.gyro_bias_walk), np.full(3, noise.accel_bias_walk)]
    ) * np.sqrt(period)
    sample_noise = builder.AddNamedSystem("imu_sample_noise", MatrixGain(np.diag(sigma)))
    bias = LinearSystem(
        A=np.eye(6), B=np.diag(walk), C=np.eye(6), D=np.zeros((6, 6)), time_period=period
    )
    bias.configure_default_state(np.asarray(initial_bias, dtype=float))
    bias = builder.AddNamedSystem("imu_bias", bias)
    builder.Connect(split.get_output_port(0), sample_noise.get_input_port())
    builder.Connect(split.get_output_port(1), bias.get_input_port())
    reading = builder.AddNamedSystem("imu", Adder(3, 6))
    builder.Connect(ideal.get_output_port(), reading.get_input_port(0))
    builder.Connect(bias.get_output_port(), reading.get_input_port(1))
    builder.Connect(sample_noise.get_output_port(), reading.get_input_port(2))
    return PelvisImu(reading.get_output_port(), bias.get_output_port())
