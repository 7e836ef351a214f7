"""The one place where Drake's and Pinocchio's state conventions meet.

Pinocchio (and every exotools file): q = [x, y, z, qx, qy, qz, qw, joints], v = [base linear
velocity, base angular velocity] in the base frame (LOCAL), then joint rates.
Drake (quaternion floating joint): q = [qw, qx, qy, qz, x, y, z, ...], v = [angular, linear] in
the world frame, and joints in the plant's own order.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from pydrake.multibody.plant import MultibodyPlant


class StateConverter:
    """Maps states, velocities and generalized forces between one Drake plant and Pinocchio.

    Built once from a finalized plant and the Pinocchio model of the same URDF.
    """

    def __init__(self, plant: MultibodyPlant, model: pin.Model, base_body: str = "pelvis"):
        """Index maps for the floating base and every actuated joint, matched by name."""
        self.nq, self.nv = model.nq, model.nv
        if plant.num_positions() != self.nq or plant.num_velocities() != self.nv:
            raise ValueError("plant and Pinocchio model have different sizes")
        body = plant.GetBodyByName(base_body)
        self._bq = body.floating_positions_start()
        self._bv = body.floating_velocities_start_in_v()
        self.joint_names = list(model.names[2:])
        pin_q, pin_v, drake_q, drake_v = [], [], [], []
        for name in self.joint_names:
            pj = model.joints[model.getJointId(name)]
            dj = plant.GetJointByName(name)
            pin_q.append(pj.idx_q)
            pin_v.append(pj.idx_v)
            drake_q.append(dj.position_start())
            drake_v.append(dj.velocity_start())
        self._pin_q, self._pin_v = np.array(pin_q), np.array(pin_v)
        self._drake_q, self._drake_v = np.array(drake_q), np.array(drake_v)
        self._actuation_order = np.array(
            [
                self.joint_names.index(plant.get_joint_actuator(i).joint().name())
                for i in plant.GetJointActuatorIndices()
            ],
            dtype=int,
        )

    # -- configurations --
    def q_to_drake(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration -> Drake positions."""
        out = np.empty(self.nq)
        b = self._bq
        out[b] = q[6]
        out[b + 1 : b + 4] = q[3:6]
        out[b + 4 : b + 7] = q[0:3]
        out[self._drake_q] = q[self._pin_q]
        return out

    def q_from_drake(self, q: np.ndarray) -> np.ndarray:
        """Drake positions -> Pinocchio configuration (quaternion normalised)."""
        out = np.empty(self.nq)
        b = self._bq
        quat = np.asarray(q[b : b + 4], dtype=float)
        quat = quat / np.linalg.norm(quat)
        out[0:3] = q[b + 4 : b + 7]
        out[3:6] = quat[1:4]
        out[6] = quat[0]
        out[self._pin_q] = q[self._drake_q]
        return out

    # -- velocities --
    @staticmethod
    def base_rotation(q: np.ndarray) -> np.ndarray:
        """World-from-base rotation of a Pinocchio configuration."""
        return pin.Quaternion(np.asarray(q[3:7], dtype=float)).normalized().toRotationMatrix()

    def v_to_drake(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pinocchio velocity at configuration q (Pinocchio order) -> Drake velocities."""
        R = self.base_rotation(q)
        out = np.empty(self.nv)
        b = self._bv
        out[b : b + 3] = R @ v[3:6]
        out[b + 3 : b + 6] = R @ v[0:3]
        out[self._drake_v] = v[self._pin_v]
        return out

    def v_from_drake(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Drake velocities -> Pinocchio velocity, q being the Pinocchio configuration."""
        R = self.base_rotation(q)
        out = np.empty(self.nv)
        b = self._bv
        out[0:3] = R.T @ v[b + 3 : b + 6]
        out[3:6] = R.T @ v[b : b + 3]
        out[self._pin_v] = v[self._drake_v]
        return out

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """T(q) with v_drake = T v_pin. Generalized forces map back as tau_pin = T^T tau_drake."""
        return np.column_stack([self.v_to_drake(q, e) for e in np.eye(self.nv)])

    def joint_state_indices(self) -> np.ndarray:
        """Where the joint angles, then the joint rates (file joint order), sit in a Drake
        state vector: `x[indices]` is the encoders' reading without a full conversion."""
        order = np.argsort(self._pin_q)
        return np.concatenate([self._drake_q[order], self.nq + self._drake_v[order]])

    # -- the floating base straight from a Drake state (no full conversion) --
    def base_world_velocity(self, x: np.ndarray) -> np.ndarray:
        """Linear velocity of the base origin in the world frame, from a Drake state."""
        b = self.nq + self._bv
        return np.asarray(x[b + 3 : b + 6], dtype=float)

    def base_quaternion_xyzw(self, x: np.ndarray) -> np.ndarray:
        """Base orientation quaternion [x, y, z, w] (normalised), from a Drake state."""
        quat = np.asarray(x[self._bq : self._bq + 4], dtype=float)
        return np.append(quat[1:4], quat[0]) / np.linalg.norm(quat)

    # -- whole states --
    def x_to_drake(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pinocchio (q, v) -> Drake state [q; v]."""
        return np.concatenate([self.q_to_drake(q), self.v_to_drake(q, v)])

    def x_from_drake(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Drake state [q; v] -> Pinocchio (q, v)."""
        q = self.q_from_drake(x[: self.nq])
        return q, self.v_from_drake(q, x[self.nq :])

    @property
    def actuation_order(self) -> np.ndarray:
        """Indices: u_drake = u_pinocchio[actuation_order]."""
        return self._actuation_order.copy()

    def actuation_to_drake(self, u: np.ndarray) -> np.ndarray:
        """Joint torques in Pinocchio joint order -> the plant's actuation-input order."""
        return np.asarray(u)[self._actuation_order]
