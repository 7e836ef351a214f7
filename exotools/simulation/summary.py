"""Numbers of a run: did it fall, how well did it track the velocity."""

from __future__ import annotations

import itertools

import numpy as np


def step_velocities(
    times: np.ndarray, pelvis: np.ndarray, phase: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Forward velocity averaged over each step (lift-off to lift-off) and the step end times."""
    swing = phase[:, 3]
    liftoffs = np.nonzero((swing[1:] != 0) & (swing[:-1] == 0))[0] + 1
    if len(liftoffs) < 2:
        return np.zeros(0), np.zeros(0)
    t, x = times[liftoffs], pelvis[liftoffs, 0]
    return np.diff(x) / np.diff(t), t[1:]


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
    """The run's summary (summary.json)."""
    v_step, t_step = step_velocities(times, pelvis, phase)
    last = v_step[-10:]
    if len(v_step) >= 1:
        # distance over time across the last (up to) 10 steps
        swing = phase[:, 3]
        liftoffs = np.nonzero((swing[1:] != 0) & (swing[:-1] == 0))[0] + 1
        first = liftoffs[max(0, len(liftoffs) - 1 - len(last))]
        end = liftoffs[-1]
        mean_last = float((pelvis[end, 0] - pelvis[first, 0]) / (times[end] - times[first]))
    else:
        mean_last = float("nan")
    errors = target - v_step
    summary = {
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "duration_s": float(times[-1]) if len(times) else 0.0,
        "requested_duration_s": duration,
        "target_velocity": target,
        "mean_velocity_last_10_steps": mean_last,
        "steady_state_error": target - mean_last,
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


def estimator_summary(
    times: np.ndarray,
    pelvis: np.ndarray,
    phase: np.ndarray,
    estimate: np.ndarray,
    rejected: np.ndarray,
) -> dict:
    """How well the estimate tracked the truth: instantaneous velocity RMSE (forward, lateral),
    step-averaged forward velocity error (what the regulators use), final position drift."""
    v_true, v_est = pelvis[:, 6:8], estimate[:, 3:5]
    rmse = np.sqrt(np.mean((v_est - v_true) ** 2, axis=0))
    swing = phase[:, 3]
    liftoffs = np.nonzero((swing[1:] != 0) & (swing[:-1] == 0))[0] + 1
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
