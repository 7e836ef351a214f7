"""Numbers of a run: did it fall, how well did it track the velocity."""

from __future__ import annotations

import itertools

import numpy as np


def _liftoffs(phase: np.ndarray) -> np.ndarray:
    """Indices of the samples where a single support starts (a lift-off)."""
    swing = phase[:, 3]
    return np.nonzero((swing[1:] != 0) & (swing[:-1] == 0))[0] + 1


def heading_frame(velocity: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World-frame horizontal velocities (N, 2) in the heading frames of the yaws (N)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack(
        [c * velocity[:, 0] + s * velocity[:, 1], c * velocity[:, 1] - s * velocity[:, 0]]
    )


def step_displacements(
    times: np.ndarray,
    pelvis: np.ndarray,
    phase: np.ndarray,
    frame: str = "heading",
    across: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per step (lift-off to lift-off): the pelvis's forward displacement, the step's duration
    and its end time. `frame` "heading": forward along the step's mean pelvis yaw (the
    pelvis's heading frame, what the regulators regulate); "world": along the world x axis.
    `across`: the displacement to the left of that direction instead."""
    liftoffs = _liftoffs(phase)
    if len(liftoffs) < 2:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    t = times[liftoffs]
    dx, dy = np.diff(pelvis[liftoffs, 0]), np.diff(pelvis[liftoffs, 1])
    if frame == "world":
        forward = dy if across else dx
    else:
        yaw = pelvis[:, 5]
        heading = np.array(
            [
                np.arctan2(np.mean(np.sin(yaw[a:b])), np.mean(np.cos(yaw[a:b])))
                for a, b in itertools.pairwise(liftoffs)
            ]
        )
        if across:
            forward = np.cos(heading) * dy - np.sin(heading) * dx
        else:
            forward = np.cos(heading) * dx + np.sin(heading) * dy
    return forward, np.diff(t), t[1:]


def step_velocities(
    times: np.ndarray, pelvis: np.ndarray, phase: np.ndarray, frame: str = "heading"
) -> tuple[np.ndarray, np.ndarray]:
    """Forward velocity averaged over each step (lift-off to lift-off), in `frame` (see
    :func:`step_displacements`), and the step end times."""
    forward, duration, end = step_displacements(times, pelvis, phase, frame)
    return forward / duration if len(forward) else forward, end


def _mean_last(times, pelvis, phase, frame: str, steps: int = 10, across=False) -> float:
    """Distance over time across the last (up to) `steps` steps."""
    forward, duration, _ = step_displacements(times, pelvis, phase, frame, across)
    if not len(forward):
        return float("nan")
    return float(np.sum(forward[-steps:]) / np.sum(duration[-steps:]))


def summarize(
    times: np.ndarray,
    pelvis: np.ndarray,
    phase: np.ndarray,
    target: float,
    fell_at: float | None,
    duration: float,
    wall_time: float,
    regulator_on_at: float | None = None,
) -> dict:
    """The run's summary (summary.json). Speeds are in the pelvis's heading frame (the
    regulators' frame); the `world_x_` keys give the same along the world x axis."""
    v_step, t_step = step_velocities(times, pelvis, phase)
    mean_last = _mean_last(times, pelvis, phase, "heading")
    world_last = _mean_last(times, pelvis, phase, "world")
    errors = target - v_step
    summary = {
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "duration_s": float(times[-1]) if len(times) else 0.0,
        "requested_duration_s": duration,
        "target_velocity": target,
        "mean_velocity_last_10_steps": mean_last,
        "steady_state_error": target - mean_last,
        "world_x_mean_velocity_last_10_steps": world_last,
        "world_x_steady_state_error": target - world_last,
        # the same steps' sideways velocity (to the left of each step's mean heading): drift
        "lateral_velocity_last_10_steps": _mean_last(times, pelvis, phase, "heading", across=True),
        "velocity_rms_error": float(np.sqrt(np.mean(errors**2))) if len(errors) else float("nan"),
        "steps": len(v_step),
        "wall_time_s": wall_time,
        "real_time_factor": (float(times[-1]) / wall_time) if wall_time > 0 and len(times) else 0.0,
        # where the walk went besides forward: pelvis yaw and sideways drift at the end
        "final_yaw_rad": float(pelvis[-1, 5]) if len(times) else 0.0,
        "lateral_drift_m": float(pelvis[-1, 1] - pelvis[0, 1]) if len(times) else 0.0,
    }
    if regulator_on_at is not None:
        summary["regulator_on_at_s"] = regulator_on_at
        after = errors[t_step >= regulator_on_at]
        summary["velocity_rms_error_after_regulator_on"] = (
            float(np.sqrt(np.mean(after**2))) if len(after) else float("nan")
        )
    return summary


def servo_summary(
    times: np.ndarray,
    joint_positions: np.ndarray,
    desired_positions: np.ndarray,
    torque: np.ndarray,
    effort_limit: np.ndarray,
    after_s: float = 1.0,
) -> dict:
    """How well the joint servo tracks its targets, blind to the walking speed: the RMS of
    q − q_d over every joint (and the largest joint's), and the share of samples in which some
    drive sits at its effort limit, from `after_s` on (columns in actuation order)."""
    late = times >= after_s
    if not np.any(late):
        return {}
    error = joint_positions[late] - desired_positions[late]
    per_joint = np.sqrt(np.mean(error**2, axis=0))
    saturated = np.any(np.abs(torque[late]) >= 0.999 * effort_limit, axis=1)
    return {
        "joint_tracking_rms_rad": float(np.sqrt(np.mean(error**2))),
        "joint_tracking_rms_worst_rad": float(per_joint.max()),
        "effort_saturation_fraction": float(np.mean(saturated)),
    }


def estimator_summary(
    times: np.ndarray,
    pelvis: np.ndarray,
    phase: np.ndarray,
    estimate: np.ndarray,
    rejected: np.ndarray,
) -> dict:
    """How well the estimate tracked the truth: instantaneous velocity RMSE (forward, lateral),
    step-averaged forward velocity error (what the regulators use), final position drift.
    Velocities are compared in each one's heading frame (the estimate rotated by its own yaw,
    the truth by the true one), as the regulators read them."""
    v_true = heading_frame(pelvis[:, 6:8], pelvis[:, 5])
    v_est = heading_frame(estimate[:, 3:5], estimate[:, 2])
    rmse = np.sqrt(np.mean((v_est - v_true) ** 2, axis=0))
    liftoffs = _liftoffs(phase)
    step_errors = [
        np.mean(v_est[a:b, 0]) - np.mean(v_true[a:b, 0]) for a, b in itertools.pairwise(liftoffs)
    ]
    return {
        "estimator_velocity_rmse": {"forward": float(rmse[0]), "lateral": float(rmse[1])},
        "estimator_step_velocity_error": float(np.sqrt(np.mean(np.square(step_errors))))
        if step_errors
        else float("nan"),
        "estimator_position_drift": float(np.linalg.norm(estimate[-1, 6:8] - pelvis[-1, 0:2])),
        "estimator_rejected_imu_samples": int(rejected[-1, 0]) if len(rejected) else 0,
    }
