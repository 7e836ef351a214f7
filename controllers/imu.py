"""A MEMS-like IMU on the pelvis: Drake's Gyroscope and Accelerometer plus white noise and a
bias random walk, driven by a seeded Drake RandomSource."""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import RandomSource
from pydrake.systems.sensors import Accelerometer, Gyroscope

GYRO, ACCEL, BIAS_G, BIAS_A = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)


class ImuNoise(LeafSystem):
    """Adds white noise and a bias random walk to ideal gyro and accelerometer readings.

    Inputs: `gyro`, `accel` (ideal, sensor frame) and `white` (12 unit Gaussian samples per
    tick). The noisy sample and the biases are discrete state, updated once per period, so
    the output `imu` = [ω, a] holds the last sample (no direct feedthrough).
    """

    def __init__(self, noise: dict, period: float, initial_bias: np.ndarray):
        """noise: standard deviations per sample (gyro, accel) and per √s (bias walks)."""
        super().__init__()
        self._sigma = np.concatenate(
            [np.full(3, noise["gyro_std"]), np.full(3, noise["accel_std"])]
        )
        self._walk = np.concatenate(
            [np.full(3, noise["gyro_bias_walk"]), np.full(3, noise["accel_bias_walk"])]
        ) * np.sqrt(period)
        self.gyro_port = self.DeclareVectorInputPort("gyro", 3)
        self.accel_port = self.DeclareVectorInputPort("accel", 3)
        self.white_port = self.DeclareVectorInputPort("white", 12)
        initial = np.zeros(12)
        initial[6:] = initial_bias
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.imu_port = self.DeclareVectorOutputPort(
            "imu", 6, self._calc, prerequisites_of_calc={self.discrete_state_ticket(self._state)}
        )
        self.bias_port = self.DeclareVectorOutputPort(
            "bias",
            6,
            self._calc_bias,
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )

    def _update(self, context, discrete_state) -> EventStatus:
        s = context.get_discrete_state(self._state).get_value().copy()
        white = self.white_port.Eval(context)
        s[6:] += self._walk * white[6:]
        ideal = np.concatenate([self.gyro_port.Eval(context), self.accel_port.Eval(context)])
        s[:6] = ideal + s[6:] + self._sigma * white[:6]
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
        return EventStatus.Succeeded()

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:6])

    def _calc_bias(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[6:])


def add_pelvis_imu(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    noise: dict,
    period: float,
    initial_bias: np.ndarray,
) -> ImuNoise:
    """Wire Drake's Gyroscope and Accelerometer to the plant's body ports (their AddToDiagram is
    not bound in Python), and the seeded noise behind them. Returns the noise system."""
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
    white = builder.AddNamedSystem(
        "imu_white_noise", RandomSource(RandomDistribution.kGaussian, 12, period)
    )
    imu = builder.AddNamedSystem("imu_noise", ImuNoise(noise, period, initial_bias))
    builder.Connect(gyro.get_measurement_output_port(), imu.gyro_port)
    builder.Connect(accel.get_measurement_output_port(), imu.accel_port)
    builder.Connect(white.get_output_port(), imu.white_port)
    return imu
