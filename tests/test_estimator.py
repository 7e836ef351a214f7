"""The contact-aided invariant EKF: standing still, a synthetic trajectory, consistency, bad
samples, and contact switching in the closed loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from controllers import lie_group as lg
from controllers.config import load_estimator_config
from controllers.invariant_ekf import GRAVITY, NE, P_SL, InvariantEKF
from exotools.model.params import joint_names
from exotools.model.standing import standing_configuration

DT = 1e-3
STD = {
    "orientation": 0.01,
    "velocity": 0.05,
    "position": 0.01,
    "gyro_bias": 0.01,
    "accel_bias": 0.1,
}


def _filter(pin_model, initial, noise=None, kinematics=None):
    noise = noise or load_estimator_config()["filter"]
    return InvariantEKF(pin_model, joint_names(), noise, DT, initial, STD, kinematics=kinematics)


def test_standing_robot_keeps_its_position_and_learns_its_biases(pin_model):
    """A Drake diagram: constant biased IMU readings, the standing pose, both soles down."""
    q = standing_configuration(pin_model)
    R = pin.Quaternion(q[3:7]).toRotationMatrix()
    bias = np.array([0.004, -0.003, 0.002, 0.0, 0.0, 0.08])
    imu = np.concatenate([np.zeros(3), R.T @ -GRAVITY]) + bias
    builder = DiagramBuilder()
    ekf = builder.AddSystem(_filter(pin_model, (R, np.zeros(3), q[:3].copy())))
    for port, value in (
        (ekf.imu_port, imu),
        (ekf.joint_state_port, np.concatenate([q[7:], np.zeros(12)])),
        (ekf.contact_port, np.ones(2)),
    ):
        builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(), port)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(20.0)
    estimate = ekf.estimate_port.Eval(ekf.GetMyContextFromRoot(simulator.get_context()))
    np.testing.assert_allclose(estimate[6:9], q[:3], atol=0.01)  # position kept
    np.testing.assert_allclose(estimate[3:6], 0.0, atol=0.005)  # velocity ~ 0
    # Standing still, the roll/pitch gyro biases (through gravity) and the vertical
    # accelerometer bias are observable; the yaw-rate bias only weakly (through the contacts,
    # whose process noise lets them turn with the drift), the horizontal accelerometer bias
    # trades off against tilt.
    np.testing.assert_allclose(estimate[9:11], bias[:2], atol=3e-4)
    assert 0.0 < estimate[11] < bias[2]  # on its way
    assert estimate[14] == pytest.approx(bias[5], abs=0.01)


def _synthetic(t):
    """Pelvis pose, world velocity and acceleration, body rate of a smooth 3-D motion."""
    p = np.array([0.3 * np.sin(t), 0.2 * np.cos(0.7 * t), 0.9 + 0.05 * np.sin(2 * t)])
    v = np.array([0.3 * np.cos(t), -0.14 * np.sin(0.7 * t), 0.1 * np.cos(2 * t)])
    a = np.array([-0.3 * np.sin(t), -0.098 * np.cos(0.7 * t), -0.2 * np.sin(2 * t)])
    w = np.array([0.2, -0.1, 0.3])
    return pin.exp3(w * t), p, v, a, w


def _run_synthetic(pin_model, seconds, noise_scale=0.0, seed=0):
    """Drive the filter's own steps with analytic IMU signals and a sole fixed at the origin."""
    rng = np.random.default_rng(seed)
    noise = load_estimator_config()["filter"]
    contact = np.array([0.1, 0.05, 0.0])
    ekf = _filter(
        pin_model,
        _synthetic(0.0)[:3],
        noise,
        kinematics=lambda s: [s[:3], s[3:6]],
    )
    X = np.eye(7)
    X[:3, :3], X[:3, 3], X[:3, 4] = (lambda r: (r[0], r[2], r[1]))(_synthetic(0.0))
    b = np.zeros(6)
    P = np.diag(
        np.concatenate(
            [
                [STD["orientation"] ** 2] * 3,
                [STD["velocity"] ** 2] * 3,
                [STD["position"] ** 2] * 3,
                [1.0] * 6,
                [STD["gyro_bias"] ** 2] * 3,
                [STD["accel_bias"] ** 2] * 3,
            ]
        )
    )
    active = np.zeros(2)
    sigma = noise_scale * np.concatenate([[noise["gyro"]] * 3, [noise["accel"]] * 3]) / np.sqrt(DT)
    errors, nees = [], []
    for k in range(int(seconds / DT)):
        t = k * DT
        R, p, v, a, w = _synthetic(t)
        imu = np.concatenate([w, R.T @ (a - GRAVITY)]) + sigma * rng.normal(size=6)
        X, P = ekf.propagate(X, b, P, imu, active)
        R1, p1, v1, _, _ = _synthetic(t + DT)
        s = R1.T @ (contact - p1) + noise_scale * noise["kinematics"] * rng.normal(size=3)
        joints = np.concatenate([s, np.zeros(9)])
        positions = ekf.sole_positions(joints)
        X, P, active = ekf.set_contacts(X, P, active, np.array([1.0, 0.0]), positions)
        X, b, P = ekf.correct(X, b, P, active, positions)
        truth = np.eye(7)
        truth[:3, :3], truth[:3, 3], truth[:3, 4], truth[:3, 5] = R1, v1, p1, contact
        xi = lg.log(X @ lg.inverse(truth))[:12]  # right-invariant error of R, v, p, d_left
        errors.append(np.concatenate([X[:3, 3] - v1, X[:3, 4] - p1]))
        if k > 500:
            nees.append(xi @ np.linalg.solve(P[:12, :12], xi))
    return np.array(errors), np.array(nees)


def test_synthetic_trajectory_with_a_fixed_contact_is_tracked(pin_model):
    errors, _ = _run_synthetic(pin_model, 5.0)
    assert np.max(np.abs(errors[:, :3])) < 0.01  # velocity, m/s
    assert np.max(np.abs(errors[:, 3:])) < 0.005  # position, m


def test_filter_is_consistent_on_noise_it_models(pin_model):
    """Average normalised estimation error squared over the run within its chi-square band."""
    _, nees = _run_synthetic(pin_model, 6.0, noise_scale=1.0, seed=4)
    mean = float(np.mean(nees))
    # 12 degrees of freedom; a two-sided 99 % band for one sample is [3.1, 28.3]
    assert 3.1 < mean < 28.3, mean


def test_bad_imu_samples_are_rejected_not_propagated(pin_model):
    q = standing_configuration(pin_model)
    R = pin.Quaternion(q[3:7]).toRotationMatrix()
    ekf = _filter(pin_model, (R, np.zeros(3), q[:3].copy()))
    context = ekf.CreateDefaultContext()
    good = np.concatenate([np.zeros(3), R.T @ -GRAVITY])
    ekf.joint_state_port.FixValue(context, np.concatenate([q[7:], np.zeros(12)]))
    ekf.contact_port.FixValue(context, np.ones(2))
    state = ekf.AllocateDiscreteVariables()
    spike_accel = good + np.r_[0, 0, 0, 900.0, 0, 0]
    spike_gyro = good + np.r_[0, 0, 80.0, 0, 0, 0]
    for sample in (good, np.full(6, np.nan), spike_accel, spike_gyro):
        ekf.imu_port.FixValue(context, sample)
        ekf._update(context, state)
        context.get_mutable_discrete_state().SetFrom(state)
    values = context.get_discrete_state(0).get_value()
    assert np.all(np.isfinite(values))
    assert ekf.rejected_port.Eval(context)[0] == 3
    np.testing.assert_allclose(ekf.estimate_port.Eval(context)[3:6], 0.0, atol=1e-2)
    assert np.all(np.linalg.eigvalsh(values[P_SL].reshape(NE, NE)) > 0)
