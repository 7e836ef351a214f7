"""A standing configuration with both soles flat on the ground, and the torques that hold it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exotools.errors import ExotoolsError
from exotools.model.contact_dynamics import contact_inverse_dynamics

SOLE_FRAMES = {"left": "left_sole", "right": "right_sole"}


@dataclass(frozen=True)
class StandingPose:
    """Configuration q (Pinocchio), joint torques u and the wrench on each sole (sole frame)."""

    q: np.ndarray
    u: np.ndarray
    wrenches: dict[str, np.ndarray]


def _leg_length(model: pin.Model, data: pin.Data) -> tuple[float, float]:
    """Hip-to-sole height and hip lateral offset at the neutral configuration."""
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    sole = data.oMf[model.getFrameId(SOLE_FRAMES["left"])].translation
    return -float(sole[2]), float(sole[1])


def standing_configuration(
    model: pin.Model,
    pelvis_height: float | None = None,
    stance_half_width: float | None = None,
    tol: float = 1e-12,
    max_iterations: int = 50,
    check_limits: bool = True,
) -> np.ndarray:
    """Soles flat at z = 0 and side by side, pelvis upright above them, COM over their middle.

    Inverse kinematics by Gauss-Newton on the tangent space (18 equations, 18 unknowns):
    both sole placements (6 + 6), pelvis orientation (3) and height (1), COM x and y (2).
    The default pelvis height bends the knees slightly, away from the straight-leg singularity.
    """
    data = model.createData()
    leg, lateral = _leg_length(model, data)
    height = 0.99 * leg if pelvis_height is None else pelvis_height
    half_width = lateral if stance_half_width is None else stance_half_width
    frames = {s: model.getFrameId(f) for s, f in SOLE_FRAMES.items()}
    targets = {
        "left": pin.SE3(np.eye(3), np.array([0.0, half_width, 0.0])),
        "right": pin.SE3(np.eye(3), np.array([0.0, -half_width, 0.0])),
    }
    q = pin.neutral(model)
    q[2] = height
    q[model.joints[model.getJointId("left_knee")].idx_q] = 0.3
    q[model.joints[model.getJointId("right_knee")].idx_q] = 0.3
    for _ in range(max_iterations):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        com = pin.centerOfMass(model, data, q)
        Jcom = pin.jacobianCenterOfMass(model, data, q)
        res, jac = [], []
        for side, fid in frames.items():
            err = targets[side].actInv(data.oMf[fid])
            res.append(pin.log6(err).vector)
            jac.append(pin.Jlog6(err) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL))
        R = data.oMi[1].rotation
        res.append(pin.log3(R))
        jb = np.zeros((3, model.nv))
        jb[:, 3:6] = pin.Jlog3(R)
        jac.append(jb)
        jz = np.zeros((1, model.nv))
        jz[0, 0:3] = R[2, :]
        res.append([q[2] - height])
        jac.append(jz)
        res.append(com[:2])
        jac.append(Jcom[:2])
        r, J = np.concatenate(res), np.vstack(jac)
        if np.max(np.abs(r)) < tol and not check_limits:
            return q
        if np.max(np.abs(r)) < tol:
            lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
            if np.any(q[7:] < lo) or np.any(q[7:] > hi):
                bad = model.names[2 + int(np.argmax(np.maximum(lo - q[7:], q[7:] - hi)))]
                raise ExotoolsError(
                    f"standing at pelvis height {height:.3f} m puts {bad} beyond its limits"
                )
            return q
        q = pin.integrate(model, q, -np.linalg.lstsq(J, r, rcond=None)[0])
    raise ExotoolsError(
        f"standing inverse kinematics did not converge (residual {np.max(np.abs(r)):.2e})"
    )


def static_torques(model: pin.Model, q: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Joint torques and sole wrenches that hold q still in double support (least ||u||²)."""
    frames = {s: model.getFrameId(f) for s, f in SOLE_FRAMES.items()}
    zero = np.zeros(model.nv)
    return contact_inverse_dynamics(model, q, zero, zero, frames)


def standing_pose(model: pin.Model, **ik_options) -> StandingPose:
    """Standing configuration plus the static torques and wrenches that hold it."""
    q = standing_configuration(model, **ik_options)
    u, wrenches = static_torques(model, q)
    return StandingPose(q, u, wrenches)
