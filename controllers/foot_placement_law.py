"""The foot-placement regulator's laws, as pure functions of numbers (controllers.foot_placement
moves them through Drake's ports and state). The equations are in that module's docstring.
"""

from __future__ import annotations

import numpy as np


def step_velocity(
    sums: np.ndarray, samples: float, last_means: np.ndarray, over_stride: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(measured, means) of a single support's mid-step window.

    `sums` are the window's sums of (v_x, v_y, v^d_x, v^d_y) over `samples` samples; `means`
    are their means, and `measured` is what the step uses: the means, or with `over_stride`
    the average of these and the last single support's (`last_means`), a whole stride's."""
    means = np.asarray(sums, dtype=float) / samples
    measured = 0.5 * (means + last_means) if over_stride else means
    return measured, means


def error_terms(
    v: np.ndarray, ref: np.ndarray, v_prev: np.ndarray, ref_prev: np.ndarray, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """(error, Δ) of step k: v^d[k] − v[k], and the change of v[k] relative to the gait's own
    change, (v[k] − v^d[k]) − (v[k−1] − v^d[k−1]) (the gait's lateral mid-step velocity
    alternates with the stance side); Δ is 0 before two steps are measured."""
    error = ref - v
    derivative = (v - ref) - (v_prev - ref_prev)
    if step < 2:
        derivative[:] = 0.0
    return error, derivative


def hip_offsets(
    error: np.ndarray,
    derivative: np.ndarray,
    psi: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    limit: float,
    active: np.ndarray,
) -> np.ndarray:
    """(δq_x, δq_y) = Kp error + Kd Δ + Ψ, each within ±`limit`, and 0 where not `active`."""
    delta = kp * error + kd * derivative + psi
    return np.where(active, np.clip(delta, -limit, limit), 0)


def speed_offset(
    offset: float,
    command_sum: float,
    velocity_sum: float,
    samples: float,
    gain: float,
    limit: float,
) -> float:
    """c[k] = c[k−1] + gain (v_cmd[k] − v̄[k]), within ±`limit`, from a whole step's sums of
    the command and of the forward velocity over `samples` samples."""
    error = (command_sum - velocity_sum) / samples
    return float(np.clip(offset + gain * error, -limit, limit))


def heading_offset(yaw: float, swing: float, gain: float, limit: float) -> float:
    """The swing hip's transverse offset −gain ψ, signed by its axis (+z on the left hip, −z
    on the right), within ±`limit`."""
    axis = 1.0 if swing > 0 else -1.0
    return float(np.clip(-gain * yaw / axis, -limit, limit))


def heading_velocity(v: np.ndarray, yaw: float) -> np.ndarray:
    """The pelvis velocity (x forward, y left) in the pelvis's heading frame, R_z(ψ)ᵀ v."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * v[0] + s * v[1], c * v[1] - s * v[0]])


def turn_ends(swing: float, last_swing: float, turn) -> tuple[tuple, tuple]:
    """Transverse offsets of the left and right hip at the start and at the end of a domain:
    in over the leg's swing, held through the double support after it, out over its stance."""
    start, end = [0.0, 0.0], [0.0, 0.0]
    for i, side in enumerate((1.0, -1.0)):
        if swing == side:
            end[i] = turn[i]
        elif last_swing == side:
            start[i] = turn[i]
            end[i] = 0.0 if swing == -side else turn[i]
    return tuple(start), tuple(end)
