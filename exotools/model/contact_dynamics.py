"""Inverse dynamics of a floating-base robot standing on flat soles."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def contact_inverse_dynamics(
    model: pin.Model,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    sole_frames: dict[str, int],
    prior: dict[str, np.ndarray] | None = None,
    prior_weight: float = 1e-8,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Joint torques u and sole wrenches w (sole frame) with rnea(q, v, a) = S u + Σ J_sᵀ w_s.

    The base rows must be balanced by the wrenches alone. With one sole that fixes its wrench;
    with two, among all splits take the least ||u||² + prior_weight ||w − prior||².
    """
    data = model.createData()
    tau = pin.rnea(model, data, q, v, a)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    sides = list(sole_frames)
    J = np.vstack([pin.getFrameJacobian(model, data, sole_frames[s], pin.LOCAL) for s in sides])
    Jt_base, Jt_joint = J.T[:6], J.T[6:]
    n = J.shape[0]
    w_prior = np.concatenate([prior[s] for s in sides]) if prior else np.zeros(n)
    H = Jt_joint.T @ Jt_joint + prior_weight * np.eye(n)
    kkt = np.block([[H, Jt_base.T], [Jt_base, np.zeros((6, 6))]])
    rhs = np.concatenate([Jt_joint.T @ tau[6:] + prior_weight * w_prior, tau[:6]])
    w = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n]
    u = tau[6:] - Jt_joint @ w
    return u, {s: w[6 * i : 6 * i + 6] for i, s in enumerate(sides)}
