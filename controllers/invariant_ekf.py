"""Contact-aided right-invariant EKF (Hartley et al., IJRR 2020) on SE_{2+K}(3) with IMU biases.

State X = (R, v, p, d_left, d_right) ∈ SE_4(3): pelvis orientation, world velocity and position,
and the world position of each sole while it is in contact; plus gyro and accelerometer biases.
Error state ξ ∈ R^21 = [φ, v, p, d_left, d_right, b_g, b_a] (right-invariant SE part).

- Propagation with each IMU sample: exact SE_2(3) integration of the mean; first-order
  discretisation of the linear error dynamics for the covariance.
- Contacts are added at touchdown (the sole's world position from the current estimate and leg
  kinematics, its error a copy of the position error) and removed at lift-off.
- Correction with the leg kinematics of every sole in contact: the sole's position in the pelvis
  frame, from Pinocchio forward kinematics of the measured joint angles; Joseph-form update.
- An IMU sample that is not finite or beyond the sensor's range is rejected: the filter
  propagates with the last valid sample and counts the rejection.

All of it lives in one discrete-state vector updated at the IMU rate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from controllers import lie_group as lg

GRAVITY = np.array([0.0, 0.0, -9.81])
SIDES = ("left", "right")
NX = 7  # SE_4(3) matrix size
NE = 21  # error-state dimension
# slices of the flat discrete state
X_SL = slice(0, NX * NX)
B_SL = slice(X_SL.stop, X_SL.stop + 6)
P_SL = slice(B_SL.stop, B_SL.stop + NE * NE)
C_SL = slice(P_SL.stop, P_SL.stop + 2)  # active contact flags
IMU_SL = slice(C_SL.stop, C_SL.stop + 6)  # last valid IMU sample
REJ = IMU_SL.stop  # rejected-sample counter
STATE_SIZE = REJ + 1
PHI, VEL, POS, BG, BA = slice(0, 3), slice(3, 6), slice(6, 9), slice(15, 18), slice(18, 21)
_I3, _INE = np.eye(3), np.eye(NE)


def _d(i: int) -> slice:
    return slice(9 + 3 * i, 12 + 3 * i)


def gamma2(phi: np.ndarray) -> np.ndarray:
    """Σ [φ]×^n / (n+2)!, the second integral of the rotation (closed form)."""
    angle = np.linalg.norm(phi)
    S = lg.skew(phi)
    if angle < 1e-6:
        return 0.5 * np.eye(3) + S / 6.0 + S @ S / 24.0
    return (
        0.5 * np.eye(3)
        + (angle - np.sin(angle)) / angle**3 * S
        + (angle**2 + 2 * np.cos(angle) - 2) / (2 * angle**4) * S @ S
    )


class InvariantEKF(LeafSystem):
    """Pelvis state estimate from the pelvis IMU, the joint encoders and the sole contacts.

    Input ports: `imu` ([ω, a], pelvis frame), `joint_state` (q, q̇; file joint order),
    `contact` (left, right flags). Output ports: `estimate` = [rpy, v (world), p (world),
    b_g, b_a], `velocity` (world), `torso` (roll, pitch), `covariance` (diagonal, 21),
    `contacts` (the contacts in the filter's state), `rejected` (rejected IMU samples).
    """

    def __init__(
        self,
        model: pin.Model,
        joint_names: list[str],
        noise: dict,
        period: float,
        initial: tuple[np.ndarray, np.ndarray, np.ndarray],
        initial_std: dict,
        imu_range: tuple[float, float] = (35.0, 160.0),
        kinematics: Callable[[np.ndarray], list[np.ndarray]] | None = None,
    ):
        """model: Pinocchio model (for leg kinematics); initial: (R, v_world, p_world).

        `kinematics` replaces the leg forward kinematics (joint angles -> sole positions in the
        pelvis frame), e.g. for synthetic tests.
        """
        super().__init__()
        self._model, self._data = model, model.createData()
        self._qi = np.array([model.joints[model.getJointId(n)].idx_q for n in joint_names])
        self._frames = [model.getFrameId(f"{s}_sole") for s in SIDES]
        self._kinematics = kinematics
        self._dt = period
        self._n = len(joint_names)
        qc = np.zeros(NE)
        qc[PHI] = noise["gyro"] ** 2
        qc[VEL] = noise["accel"] ** 2
        qc[_d(0)] = qc[_d(1)] = noise["contact"] ** 2
        qc[BG] = noise["gyro_bias"] ** 2
        qc[BA] = noise["accel_bias"] ** 2
        self._Qc = np.diag(qc)
        self._N = np.eye(3) * noise["kinematics"] ** 2
        self._range = imu_range
        X = np.eye(NX)
        X[:3, :3], X[:3, 3], X[:3, 4] = initial
        p0 = np.zeros(NE)
        p0[PHI] = initial_std["orientation"] ** 2
        p0[VEL] = initial_std["velocity"] ** 2
        p0[POS] = initial_std["position"] ** 2
        p0[_d(0)] = p0[_d(1)] = 1.0
        p0[BG] = initial_std["gyro_bias"] ** 2
        p0[BA] = initial_std["accel_bias"] ** 2
        s = np.zeros(STATE_SIZE)
        s[X_SL] = X.ravel()
        s[P_SL] = np.diag(p0).ravel()
        s[IMU_SL] = np.concatenate([np.zeros(3), -initial[0].T @ GRAVITY])
        self.imu_port = self.DeclareVectorInputPort("imu", 6)
        self.joint_state_port = self.DeclareVectorInputPort("joint_state", 2 * self._n)
        self.contact_port = self.DeclareVectorInputPort("contact", 2)
        self._state = self.DeclareDiscreteState(s)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        only_state = {self.discrete_state_ticket(self._state)}
        self.estimate_port = self.DeclareVectorOutputPort(
            "estimate", 15, self._calc_estimate, prerequisites_of_calc=only_state
        )
        self.velocity_port = self.DeclareVectorOutputPort(
            "velocity", 3, self._calc_velocity, prerequisites_of_calc=only_state
        )
        self.torso_port = self.DeclareVectorOutputPort(
            "torso", 2, self._calc_torso, prerequisites_of_calc=only_state
        )
        self.yaw_port = self.DeclareVectorOutputPort(
            "yaw", 1, self._calc_yaw, prerequisites_of_calc=only_state
        )
        self.covariance_port = self.DeclareVectorOutputPort(
            "covariance", NE, self._calc_cov, prerequisites_of_calc=only_state
        )
        self.contacts_port = self.DeclareVectorOutputPort(
            "contacts", 2, self._calc_contacts, prerequisites_of_calc=only_state
        )
        self.rejected_port = self.DeclareVectorOutputPort(
            "rejected", 1, self._calc_rejected, prerequisites_of_calc=only_state
        )

    # ------------------------------------------------------------------ filter steps
    def sole_positions(self, joint_angles: np.ndarray) -> list[np.ndarray]:
        """Each sole's position in the pelvis frame, from the joint angles."""
        if self._kinematics is not None:
            return self._kinematics(joint_angles)
        q = pin.neutral(self._model)
        q[self._qi] = joint_angles
        pin.framesForwardKinematics(self._model, self._data, q)
        return [self._data.oMf[f].translation.copy() for f in self._frames]

    def _valid(self, imu: np.ndarray) -> bool:
        return bool(
            np.all(np.isfinite(imu))
            and np.linalg.norm(imu[:3]) < self._range[0]
            and np.linalg.norm(imu[3:]) < self._range[1]
        )

    def propagate(
        self, X: np.ndarray, b: np.ndarray, P: np.ndarray, imu: np.ndarray, active: np.ndarray
    ):
        """One IMU step of mean and covariance."""
        dt = self._dt
        R, v, p = X[:3, :3], X[:3, 3], X[:3, 4]
        w = imu[:3] - b[:3]
        a = imu[3:] - b[3:]
        phi = w * dt
        Xn = X.copy()
        Xn[:3, :3] = R @ pin.exp3(phi)
        Xn[:3, 3] = v + R @ lg.so3_left_jacobian(phi) @ a * dt + GRAVITY * dt
        Xn[:3, 4] = p + v * dt + R @ gamma2(phi) @ a * dt**2 + 0.5 * GRAVITY * dt**2
        A = np.zeros((NE, NE))
        A[VEL, PHI] = lg.skew(GRAVITY)
        A[POS, VEL] = _I3
        A[PHI, BG] = -R
        A[VEL, BG] = -lg.skew(v) @ R
        A[VEL, BA] = -R
        A[POS, BG] = -lg.skew(p) @ R
        for i in range(2):
            if active[i]:
                A[_d(i), BG] = -lg.skew(X[:3, 5 + i]) @ R
        Phi = _INE + A * dt  # first order: at 1 kHz the second-order term is ~1e-6 of it
        Ad = _INE.copy()
        Ad[:15, :15] = lg.adjoint(X)
        Qc = self._Qc.copy()
        for i in range(2):
            if not active[i]:  # an unused contact slot only drifts
                Qc[_d(i), _d(i)] = _I3
        PhiAd = Phi @ Ad
        return Xn, Phi @ P @ Phi.T + (PhiAd * np.diag(Qc)) @ PhiAd.T * dt

    def set_contacts(self, X, P, active, contact, positions):
        """Add a sole that touched down (at its estimated position), drop one that lifted.

        `positions`: each sole's measured position in the pelvis frame.
        """
        active = active.copy()
        for i in range(2):
            if contact[i] > 0.5 and not active[i]:
                X[:3, 5 + i] = X[:3, 4] + X[:3, :3] @ positions[i]
                # the new contact's error is the position error (right-invariant): copy its rows
                d = _d(i)
                P[d, :] = P[POS, :]
                P[:, d] = P[:, POS]
                P[d, d] = P[POS, POS] + self._N
                active[i] = 1.0
            elif contact[i] < 0.5 and active[i]:
                d = _d(i)
                P[d, :] = 0.0
                P[:, d] = 0.0
                P[d, d] = np.eye(3)
                active[i] = 0.0
        return X, P, active

    def correct(self, X, b, P, active, positions):
        """Leg-kinematics update with every sole in contact (Joseph form)."""
        idx = [i for i in range(2) if active[i]]
        if not idx:
            return X, b, P
        R, p = X[:3, :3], X[:3, 4]
        H = np.zeros((3 * len(idx), NE))
        z = np.zeros(3 * len(idx))
        N = np.zeros((3 * len(idx), 3 * len(idx)))
        for j, i in enumerate(idx):
            rows = slice(3 * j, 3 * j + 3)
            H[rows, POS] = -_I3
            H[rows, _d(i)] = _I3
            z[rows] = R @ positions[i] - (X[:3, 5 + i] - p)
            N[rows, rows] = R @ self._N @ R.T
        S = H @ P @ H.T + N
        K = np.linalg.solve(S, H @ P).T
        delta = K @ z
        X = lg.exp(delta[:15]) @ X
        b = b + delta[15:]
        I_KH = _INE - K @ H
        P = I_KH @ P @ I_KH.T + K @ N @ K.T
        return X, b, 0.5 * (P + P.T)

    def _update(self, context, discrete_state) -> EventStatus:
        s = context.get_discrete_state(self._state).get_value().copy()
        X = s[X_SL].reshape(NX, NX)
        b, P = s[B_SL], s[P_SL].reshape(NE, NE)
        active = s[C_SL]
        imu = np.asarray(self.imu_port.Eval(context), dtype=float)
        if self._valid(imu):
            s[IMU_SL] = imu
        else:
            s[REJ] += 1.0
        X, P = self.propagate(X, b, P, s[IMU_SL], active)
        contact = self.contact_port.Eval(context)
        if np.any(contact > 0.5) or np.any(active):
            positions = self.sole_positions(self.joint_state_port.Eval(context)[: self._n])
            X, P, active = self.set_contacts(X, P, active, contact, positions)
            X, b, P = self.correct(X, b, P, active, positions)
        s[X_SL], s[B_SL], s[P_SL], s[C_SL] = X.ravel(), b, P.ravel(), active
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
        return EventStatus.Succeeded()

    # ------------------------------------------------------------------ outputs
    def _matrix(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()[X_SL].reshape(NX, NX)

    def _calc_estimate(self, context, output: BasicVector) -> None:
        s = context.get_discrete_state(self._state).get_value()
        X = s[X_SL].reshape(NX, NX)
        output.SetFromVector(
            np.concatenate([pin.rpy.matrixToRpy(X[:3, :3]), X[:3, 3], X[:3, 4], s[B_SL]])
        )

    def _calc_velocity(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._matrix(context)[:3, 3])

    def _calc_torso(self, context, output: BasicVector) -> None:
        output.SetFromVector(pin.rpy.matrixToRpy(self._matrix(context)[:3, :3])[:2])

    def _calc_yaw(self, context, output: BasicVector) -> None:
        output.SetFromVector(pin.rpy.matrixToRpy(self._matrix(context)[:3, :3])[2:])

    def _calc_cov(self, context, output: BasicVector) -> None:
        P = context.get_discrete_state(self._state).get_value()[P_SL].reshape(NE, NE)
        output.SetFromVector(np.diag(P))

    def _calc_contacts(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[C_SL])

    def _calc_rejected(self, context, output: BasicVector) -> None:
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[REJ]])
