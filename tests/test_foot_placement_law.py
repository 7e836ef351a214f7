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
    # commanded 0.15 m/s, walked 0.12 m/s over 50 samples
    assert law.speed_offset(0.0, 50 * 0.15, 50 * 0.12, 50, 0.5, 0.1) == pytest.approx(0.015)
    assert law.speed_offset(0.095, 50 * 0.15, 50 * 0.12, 50, 0.5, 0.1) == pytest.approx(0.1)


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
