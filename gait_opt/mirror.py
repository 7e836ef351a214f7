"""The left/right mirror of a biped about its sagittal (x–z) plane.

Reflecting the world through y = 0 maps the left leg onto the right one. On the free-flyer it
is the group automorphism M ↦ S M S (S = diag(1, −1, 1)), so a base tangent vector
[v; ω] (LOCAL) maps to [S v; −S ω]; each leg joint maps onto its partner, its sign kept when
the partner's axis is the mirrored (pseudo-vector) axis and flipped otherwise. A walking
cycle's second step is then the mirror of its first, shifted forward by one step, which lets
the optimizer transcribe half the cycle.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

SWAP = {"left": "right", "right": "left"}
S = np.diag([1.0, -1.0, 1.0])
BASE_TANGENT = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
WRENCH = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # [f; τ] in a sole frame


class Mirror:
    """Index and sign maps of the mirror for one model (names `left_*` / `right_*`)."""

    def __init__(self, model: pin.Model):
        """Pair each joint with its partner and find the sign from the joint axes.

        Raises ValueError when a joint has no partner or the axes are not mirror images.
        """
        names = list(model.names[2:])
        data = model.createData()
        # world-frame joint Jacobians at the neutral pose: each column's angular part is the
        # joint's axis in the world
        J = pin.computeJointJacobians(model, data, pin.neutral(model))
        axes = {}
        for name in names:
            joint = model.joints[model.getJointId(name)]
            if joint.nv != 1:
                raise ValueError(f"joint {name!r} is not one-dimensional")
            axes[name] = np.array(J[3:, joint.idx_v])
        self.perm = np.empty(len(names), dtype=int)
        self.sign = np.empty(len(names))
        for i, name in enumerate(names):
            side, _, role = name.partition("_")
            if side not in SWAP:
                raise ValueError(f"joint {name!r} belongs to neither leg")
            partner = f"{SWAP[side]}_{role}"
            if partner not in names:
                raise ValueError(f"joint {name!r} has no partner {partner!r}")
            mirrored = -S @ axes[name]  # an axis is a pseudo-vector
            a = axes[partner]
            if np.allclose(a, mirrored, atol=1e-9):
                self.sign[i] = 1.0
            elif np.allclose(a, -mirrored, atol=1e-9):
                self.sign[i] = -1.0
            else:
                raise ValueError(f"joints {name!r} and {partner!r} are not mirror images")
            self.perm[i] = names.index(partner)
        self.model = model

    # the joints: joint i of the mirror image is sign_i × joint perm_i of the original
    def joints(self, x: np.ndarray) -> np.ndarray:
        """Joint-space vector (angles, rates or torques), mirrored."""
        return self.sign * np.asarray(x)[..., self.perm]

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Configuration q (Pinocchio order), mirrored through y = 0."""
        out = np.empty_like(q)
        out[:3] = S @ q[:3]
        out[3:7] = [-q[3], q[4], -q[5], q[6]]  # quaternion of S R S
        out[7:] = self.joints(q[7:])
        return out

    def tangent(self, v: np.ndarray) -> np.ndarray:
        """Velocity, acceleration or generalized force (Pinocchio order), mirrored."""
        v = np.asarray(v)
        return np.concatenate([BASE_TANGENT * v[..., :6], self.joints(v[..., 6:])], axis=-1)

    def tangent_matrix(self) -> np.ndarray:
        """The mirror of tangent vectors as a (constant) matrix."""
        return np.column_stack([self.tangent(e) for e in np.eye(self.model.nv)])

    @staticmethod
    def wrench(w: np.ndarray) -> np.ndarray:
        """A sole wrench [f; τ] in its sole frame, seen on the other sole."""
        return WRENCH * np.asarray(w)

    def holds(self, sole_frames: dict[str, int], rng: np.random.Generator, tol=1e-9) -> bool:
        """Whether the model is its own mirror: kinematics of the soles and the dynamics."""
        model, data = self.model, self.model.createData()
        for _ in range(3):
            quaternion = rng.normal(size=4)
            q = np.concatenate(
                [
                    rng.uniform(-1.0, 1.0, 3),
                    quaternion / np.linalg.norm(quaternion),
                    rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:]),
                ]
            )
            v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
            tau = pin.rnea(model, data, q, v, a).copy()
            pin.framesForwardKinematics(model, data, q)
            soles = {s: data.oMf[f].copy() for s, f in sole_frames.items()}
            qm = self.configuration(q)
            tau_m = pin.rnea(model, data, qm, self.tangent(v), self.tangent(a))
            if np.max(np.abs(tau_m - self.tangent(tau))) > tol * max(1.0, np.max(np.abs(tau))):
                return False
            pin.framesForwardKinematics(model, data, qm)
            for side, frame in sole_frames.items():
                image = data.oMf[frame]
                original = soles[SWAP[side]]
                if not np.allclose(image.translation, S @ original.translation, atol=tol):
                    return False
                if not np.allclose(image.rotation, S @ original.rotation @ S, atol=tol):
                    return False
        return True
