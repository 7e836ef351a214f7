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


def wrap_angle(angle: float) -> float:
    """`angle` in [−π, π)."""
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


def step_mean_velocity(
    sum_u: np.ndarray, sum_sin: float, sum_cos: float, samples: float
) -> np.ndarray:
    """(forward, lateral) of one step: its mean pelvis velocity along and across the step's
    mean heading, the quantity exotools.simulation.summary measures (the step's displacement
    projected on its mean yaw, over its duration).

    The sums are taken relative to the yaw ψ0 at the step's start, so they do not depend on
    where the robot faces: `sum_u` of the velocity in ψ0's frame, R_z(ψ0)ᵀ v, and `sum_sin`,
    `sum_cos` of ψ − ψ0. The mean heading relative to ψ0 is their circular mean ψ̄ − ψ0, and
    the step's velocity in ψ̄'s frame is R_z(ψ̄ − ψ0)ᵀ (sum_u / samples)."""
    turn = np.arctan2(sum_sin, sum_cos)
    return heading_velocity(np.asarray(sum_u, dtype=float) / samples, float(turn))


def measured_step(
    step: np.ndarray,
    samples: float,
    last_step: np.ndarray,
    last_samples: float,
    steps: float,
    forward_steps: int,
) -> np.ndarray:
    """v[k] = (v_x[k], v_y[k]) from the velocity of the step just ended (`step`, over
    `samples` samples) and of the one before (`last_step`, `last_samples`), `steps` steps
    measured so far including this one.

    Forward: that step's (`forward_steps` 1), or the last two steps' together (2). Lateral: the
    last two steps' together, a stride: a single step's lateral mean alternates with the
    stance side by construction (the pelvis sways toward each stance foot); a stride's is zero
    exactly when the walk does not drift. Two steps together are their displacement over their
    duration, each step weighted by its length in time: the left and right steps of a walk can
    last 1.39 and 1.31 s, and the plain mean of their velocities then misses a 2.8 mm/s drift.
    The lateral part is 0 (no error) until two steps are measured."""
    if steps < 2:
        return np.array([step[0], 0.0])
    stride = (samples * step + last_samples * last_step) / (samples + last_samples)
    return np.array([step[0] if forward_steps == 1 else stride[0], stride[1]])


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


def speed_offset(offset: float, error: float, gain: float, limit: float) -> float:
    """c[k] = c[k−1] + gain (v_cmd[k] − v̄[k]), within ±`limit`, from the error of a whole
    step, `error` = v_cmd[k] − v̄[k]."""
    return float(np.clip(offset + gain * error, -limit, limit))


def delta_rule(
    weights: np.ndarray, hidden: np.ndarray, error: float, rate: float, leakage: float
) -> np.ndarray:
    """Ŵ after one step of the paper's delta rule, ΔŴ = −γ (E h + σ Ŵ) (σ = `leakage`, 0 in
    the paper): at E = 0 and σ = 0 it learns nothing."""
    leak = rate * leakage * weights
    return weights - rate * error * hidden - leak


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
