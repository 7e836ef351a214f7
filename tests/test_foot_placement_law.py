"""The foot-placement regulator's laws on their own, on numbers worked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from controllers import foot_placement_law as law


def test_a_step_measures_its_window_and_with_two_steps_the_stride():
    sums = np.array([1.2, -0.3, 1.5, 0.0])  # 10 samples of v_x, v_y, v^d_x, v^d_y
    measured, means = law.step_velocity(sums, 10.0, np.zeros(4), over_stride=False)
    np.testing.assert_allclose(means, [0.12, -0.03, 0.15, 0.0])
    np.testing.assert_array_equal(measured, means)
    last = np.array([0.10, 0.03, 0.15, 0.0])  # the other side's step: the lateral sway cancels
    measured, _ = law.step_velocity(sums, 10.0, last, over_stride=True)
    np.testing.assert_allclose(measured, [0.11, 0.0, 0.15, 0.0])


def test_the_error_is_the_gaits_minus_the_measured_and_its_change_waits_for_two_steps():
    v, ref = np.array([0.12, 0.02]), np.array([0.15, 0.05])
    v_prev, ref_prev = np.array([0.14, -0.04]), np.array([0.15, -0.05])
    error, change = law.error_terms(v, ref, v_prev, ref_prev, step=2)
    np.testing.assert_allclose(error, [0.03, 0.03])  # slower and less to the left than the gait
    # the gait's own lateral alternation (−0.05 → +0.05) is no change of the error
    np.testing.assert_allclose(change, [(0.12 - 0.15) - (0.14 - 0.15), (0.02 - 0.05) - 0.01])
    _, early = law.error_terms(v, ref, v_prev, ref_prev, step=1)
    np.testing.assert_array_equal(early, [0.0, 0.0])


def test_the_hip_offsets_are_pd_plus_the_correction_bounded_and_off_until_switched_on():
    error, change, psi = np.array([0.1, -0.2]), np.array([0.05, 0.0]), np.array([0.01, 0.0])
    kp, kd = np.array([0.5, 0.4]), np.array([0.2, 0.1])
    delta = law.hip_offsets(error, change, psi, kp, kd, 1.0, np.array([True, True]))
    np.testing.assert_allclose(delta, [0.05 + 0.01 + 0.01, -0.08])
    bounded = law.hip_offsets(10 * error, change, psi, kp, kd, 0.1, np.array([True, True]))
    np.testing.assert_allclose(bounded, [0.1, -0.1])
    off = law.hip_offsets(error, change, psi, kp, kd, 1.0, np.array([False, True]))
    np.testing.assert_allclose(off, [0.0, -0.08])


def test_the_speed_offset_integrates_the_shortfall_within_its_limit():
    # commanded 0.15 m/s, walked 0.12 m/s
    assert law.speed_offset(0.0, 0.03, 0.5, 0.1) == pytest.approx(0.015)
    assert law.speed_offset(0.095, 0.03, 0.5, 0.1) == pytest.approx(0.1)


def _turning_walk(samples: int = 400, dt: float = 0.01):
    """A pelvis walking 0.15 m/s forward with a ±0.05 m/s sway and a yaw that oscillates by
    0.08 rad about 0.6 rad in phase with the sway (one step: the whole sample range)."""
    t = np.arange(samples + 1) * dt
    w = 2 * np.pi / (samples * dt)
    yaw = 0.6 + 0.08 * np.sin(w * t)
    local = np.column_stack([0.15 + 0.02 * np.cos(2 * w * t), 0.05 * np.sin(w * t)])
    c, s = np.cos(yaw), np.sin(yaw)
    world = np.column_stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]])
    position = np.vstack([np.zeros(2), np.cumsum(world[:-1] * dt, axis=0)])
    return t, yaw, world, position


def test_a_steps_velocity_is_its_displacement_on_its_mean_heading_as_the_summary_measures():
    from exotools.simulation.summary import step_displacements

    t, yaw, world, position = _turning_walk()
    yaw0 = yaw[0]
    u = np.array([law.heading_velocity(v, yaw0) for v in world[:-1]])
    step = law.step_mean_velocity(
        u.sum(axis=0), np.sin(yaw[:-1] - yaw0).sum(), np.cos(yaw[:-1] - yaw0).sum(), len(u)
    )
    # the summary's step: lift-off at the first and the last sample
    phase = np.zeros((len(t), 5))
    phase[[0, -1], 3] = 1.0
    phase = np.vstack([np.zeros(5), phase])
    pelvis = np.zeros((len(t) + 1, 6))
    pelvis[1:, :2], pelvis[1:, 5] = position, yaw
    forward, duration, _ = step_displacements(np.concatenate([[-0.01], t]), pelvis, phase)
    assert step[0] == pytest.approx(forward[0] / duration[0], abs=1e-12)
    # the instantaneous heading-frame mean is another quantity: it misses by about 2 mm/s here
    instantaneous = np.mean(
        [law.heading_velocity(v, a)[0] for v, a in zip(world, yaw, strict=True)]
    )
    assert abs(instantaneous - step[0]) > 1e-3


def test_the_lateral_measure_is_a_strides_and_reads_no_drift_as_zero():
    left, right = np.array([0.15, 0.04]), np.array([0.14, -0.04])
    np.testing.assert_allclose(law.measured_step(right, 100, left, 100, 3, 1), [0.14, 0.0])
    np.testing.assert_allclose(law.measured_step(right, 100, left, 100, 3, 2), [0.145, 0.0])
    np.testing.assert_allclose(law.measured_step(right, 100, left, 100, 1, 2), [0.14, 0.0])
    drifting = np.array([0.15, 0.05])
    np.testing.assert_allclose(law.measured_step(drifting, 100, right, 100, 3, 1), [0.15, 0.005])
    # a longer left step: the same sway displacements, ±0.12 m over 1.39 and 1.31 s, are no
    # drift in the plain mean of the velocities but 2.8 mm/s in the stride's, as the summary
    # measures it (displacement over duration)
    left, right = np.array([0.15, 0.12 / 1.39]), np.array([0.15, -0.12 / 1.31])
    assert law.measured_step(right, 131, left, 139, 3, 1)[1] == pytest.approx(0.0)
    left = np.array([0.15, 0.1255 / 1.39])
    right = np.array([0.15, -0.1181 / 1.31])
    v = law.measured_step(right, 131, left, 139, 3, 1)[1]
    assert v == pytest.approx((0.1255 - 0.1181) / 2.70)
    assert abs(v - 0.5 * (left[1] + right[1])) > 2e-3


def _regulate_toy_plant(kp: float, k: float, a: float, b: float, steps: int, target=0.15):
    """A step-to-step plant, speed[k] = a + b δq_x[k], under the regulator's laws: the error
    v^d − v[k] of each step, the PD offset, and (k ≠ 0) the paper's network Ψ = k Ŵᵀh learning
    by the delta rule. Returns the errors and the weights' changes, per step."""
    from controllers.adaptive import sigmoid

    rng = np.random.default_rng(2021)
    V = rng.normal(size=(4, 1000))
    W = np.zeros(1000)
    speed, speed_prev, errors, changes = a, a, [], []
    for step in range(steps):
        error, change = law.error_terms(
            np.array([speed]), np.array([target]), np.array([speed_prev]), np.array([target]), step
        )
        h = sigmoid(np.array([speed / 0.3, 0.0, error[0] / 0.05, 1.0]) @ V)
        psi = 0.0
        if k:
            new = law.delta_rule(W, h, error[0], 1e-4, 0.0)
            changes.append(float(np.max(np.abs(new - W))))
            W = new
            psi = k * W @ h
        delta = law.hip_offsets(error, change, np.array([psi]), kp, -0.4 * kp, 0.15, True)
        speed_prev, speed = speed, a + b * delta[0]
        errors.append(error[0])
    return np.array(errors), np.array(changes)


def test_on_a_toy_plant_each_regulators_fixed_point_is_zero_error_and_learning_stops_there():
    b = -0.07  # m/s per rad of sagittal offset (flexion speeds the device up)
    # a plant that walks the command with no offset: both stay at zero error, learning nothing
    errors, changes = _regulate_toy_plant(kp=-0.9, k=0.0, a=0.15, b=b, steps=50)
    np.testing.assert_allclose(errors, 0.0, atol=1e-15)
    errors, changes = _regulate_toy_plant(kp=-0.9, k=40.0, a=0.15, b=b, steps=50)
    np.testing.assert_allclose(errors, 0.0, atol=1e-15)
    assert np.max(changes) == 0.0
    # a deficit of 0.01 m/s: the PD keeps the proportional part, (v^d − a) / (1 + b Kp)
    errors, _ = _regulate_toy_plant(kp=-0.9, k=0.0, a=0.14, b=b, steps=60)
    assert errors[-1] == pytest.approx(0.01 / (1 + b * -0.9), rel=1e-6)
    # the network integrates it away (k of the sign opposite to b), and its learning stops
    errors, changes = _regulate_toy_plant(kp=-0.9, k=40.0, a=0.14, b=b, steps=400)
    assert abs(errors[-1]) < 1e-5 < abs(errors[0])
    assert changes[-1] < 1e-6 * changes[0]
    # of the wrong sign it runs away to the offset's clip and never reaches zero
    errors, _ = _regulate_toy_plant(kp=-0.9, k=-40.0, a=0.14, b=b, steps=400)
    assert abs(errors[-1]) > 0.005


def test_the_heading_offset_turns_the_swing_foot_back_toward_the_x_axis():
    # yawed left (+ψ): the left hip turns its foot right (its +z axis: negative), the right hip
    # (its axis −z) by a positive angle, the same turn in the world
    assert law.heading_offset(0.1, +1.0, 0.5, 1.0) == pytest.approx(-0.05)
    assert law.heading_offset(0.1, -1.0, 0.5, 1.0) == pytest.approx(0.05)
    assert law.heading_offset(3.0, +1.0, 0.5, 0.2) == pytest.approx(-0.2)


def test_the_heading_velocity_rotates_by_minus_the_yaw():
    v = law.heading_velocity(np.array([0.0, 0.15, 0.0]), np.pi / 2)  # walking along +y, yawed 90°
    np.testing.assert_allclose(v, [0.15, 0.0], atol=1e-15)


def test_a_turn_goes_in_over_the_swing_holds_then_goes_out_over_the_stance():
    turn = (0.1, -0.2)
    assert law.turn_ends(+1.0, -1.0, turn) == ((0.0, -0.2), (0.1, 0.0))  # left swings
    assert law.turn_ends(0.0, +1.0, turn) == ((0.1, 0.0), (0.1, 0.0))  # double support after it
    assert law.turn_ends(-1.0, +1.0, turn) == ((0.1, 0.0), (0.0, -0.2))  # left's stance
