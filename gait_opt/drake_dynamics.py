"""The gait problem's dynamics residual from Drake's MultibodyPlant, with exact AutoDiff Jacobians.

A reference backend for :meth:`gait_opt.knot_functions.KnotFunctions.dynamics`: same inputs
(Pinocchio order and conventions), same residual rnea(q, v, a) − S u − Σ J_sᵀ w_s in Pinocchio's
generalized-force order, same Jacobian blocks, but computed by Drake's inverse dynamics on a
``MultibodyPlant<AutoDiffXd>`` instead of Pinocchio's derivative algorithms.

Conventions (see :mod:`exotools.conventions`): Pinocchio's base velocity [v_B; ω_B] is in the
base frame and its base acceleration [a_B; α_B] is d/dt of those components; Drake's floating
base uses [ω_W; v_W] in the world frame. With R the world-from-base rotation and Π the
permutation of :class:`~exotools.conventions.StateConverter` (base blocks swapped, joints
reordered):

    v_drake    = Π [R v_B; R ω_B; v_j]                     (= T(q) v)
    vdot_drake = Π [R (a_B + ω_B × v_B); R α_B; a_j]       (classical acceleration of the origin)
    τ_pin      = T(q)ᵀ τ_drake = [Rᵀ, Rᵀ, I] Πᵀ τ_drake

R, hence T, depends on q, so the configuration Jacobian goes through it as well.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.math import SpatialForce, SpatialForce_
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces, MultibodyForces_

from exotools.conventions import StateConverter
from exotools.model.loaders import make_plant


class DrakeDynamics:
    """Drake evaluation of the dynamics residual (the plants are the model, the contexts the data).

    Holds the float plant (values only) and its AutoDiffXd copy (values and Jacobians), one
    context each, and the index maps between Pinocchio's and Drake's coordinates.
    """

    def __init__(
        self, urdf: str, model: pin.Model, sole_frames: dict[str, str], base_body: str = "pelvis"
    ):
        """Build both plants from `urdf`; `sole_frames` names the sole frame of each side."""
        if model.joints[1].shortname() != "JointModelFreeFlyer" or model.nq - 7 != model.nv - 6:
            raise ValueError("expected a free-flyer root and one-dimensional vector-space joints")
        self.model = model
        self.nq, self.nv, self.nu = model.nq, model.nv, model.nv - 6
        self.plant: MultibodyPlant = make_plant(urdf)
        self.plant_ad = self.plant.ToAutoDiffXd()
        self.context = self.plant.CreateDefaultContext()
        self.context_ad = self.plant_ad.CreateDefaultContext()
        self.converter = StateConverter(self.plant, model, base_body)
        self._base = self.plant.GetBodyByName(base_body)
        self._base_ad = self.plant_ad.GetBodyByName(base_body)

        # q_drake = P q_pin (a permutation). At the identity base rotation T is the permutation Π:
        # Pinocchio velocity index i is Drake velocity index _to_drake_v[i].
        self._P = np.column_stack([self.converter.q_to_drake(e) for e in np.eye(self.nq)])
        Pi = self.converter.velocity_map(pin.neutral(model))
        self._to_drake_v = np.argmax(Pi, axis=0)
        if not np.array_equal(Pi[self._to_drake_v, np.arange(self.nv)], np.ones(self.nv)):
            raise ValueError("the velocity map at the identity rotation is not a permutation")

        # each sole: its body, the sole origin in the body frame and the body-from-sole rotation
        self.sole_frames = dict(sole_frames)
        self._soles = {}
        for side, name in self.sole_frames.items():
            frame = self.plant.GetFrameByName(name)
            X_BS = frame.GetFixedPoseInBodyFrame()
            self._soles[side] = (
                frame.body().index(),
                X_BS.translation().copy(),
                X_BS.rotation().matrix().copy(),
            )
        self._u_block = np.vstack([np.zeros((6, self.nu)), -np.eye(self.nu)])

    # ---------------------------------------------------------------- the configuration chart
    def integrate_coeffwise_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(q ⊕ ε)/dε at ε = 0, coefficient-wise (nq × nv), in Pinocchio's coordinates.

        What C++ ``pinocchio::integrateCoeffWiseJacobian`` gives (it has no Python binding in
        this Pinocchio). Free flyer: q ⊕ ε = (p, Q) · exp6(ε), so dp/dε_lin = R and
        dQ/dε_ang = ½ Q ⊗ (0, ·); the other joints are vector spaces (identity).
        """
        q = np.asarray(q, dtype=float)
        J = np.zeros((self.nq, self.nv))
        x, w = q[3:6], q[6]
        J[0:3, 0:3] = StateConverter.base_rotation(q)
        J[3:6, 3:6] = 0.5 * (w * np.eye(3) + pin.skew(x))
        J[6, 3:6] = -0.5 * x
        J[7:, 6:] = np.eye(self.nv - 6)
        return J

    # ---------------------------------------------------------------- the residual
    def _residual(
        self,
        plant: Any,
        context: Any,
        base: Any,
        q_drake: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        u: np.ndarray,
        wrenches: dict[str, np.ndarray],
        spatial_force: type,
        forces: Any,
    ) -> np.ndarray:
        """r in Pinocchio order, for either scalar type (float arrays or AutoDiffXd arrays)."""
        dtype = q_drake.dtype
        plant.SetPositions(context, q_drake)
        R = base.EvalPoseInWorld(context).rotation().matrix()
        v_lin, omega = v[0:3], v[3:6]

        def to_drake(lin: np.ndarray, ang: np.ndarray, joints: np.ndarray) -> np.ndarray:
            out = np.empty(self.nv, dtype=dtype)
            out[self._to_drake_v] = np.concatenate([R @ lin, R @ ang, joints])
            return out

        plant.SetVelocities(context, to_drake(v_lin, omega, v[6:]))
        vdot = to_drake(a[0:3] + np.cross(omega, v_lin), a[3:6], a[6:])

        # the ground's wrench on each sole at the sole origin, re-expressed in the body frame
        for side, w in wrenches.items():
            body_index, p_BS, R_BS = self._soles[side]
            body = plant.get_body(body_index)
            F = spatial_force(R_BS @ w[3:6], R_BS @ w[0:3])  # Drake order: [torque; force]
            body.AddInForce(context, p_BS.astype(dtype), F, body.body_frame(), forces)

        # M vdot + C v − Σ J_sᵀ F_s: `forces` holds only the contact wrenches, so neither gravity
        # nor joint damping (force-element contributions) enters; gravity is then subtracted as
        # in Pinocchio's rnea, and damping stays out as it is not part of rnea.
        tau = plant.CalcInverseDynamics(context, vdot, forces)
        tau = (tau - plant.CalcGravityGeneralizedForces(context))[self._to_drake_v]
        r = np.concatenate([R.T @ tau[0:3], R.T @ tau[3:6], tau[6:] - u])
        return r

    def dynamics(self, q, v, a, u, wrenches: dict[str, np.ndarray], jac: bool = True):
        """Residual rnea(q, v, a) − S u − Σ J_sᵀ w_s (nv) and its Jacobians, as KnotFunctions.

        Returns (r, {"q","v","a","u", side: ...}) with J["q"] in the tangent space at q, or
        (r, None) from the float plant when `jac` is False.
        """
        q, v, a, u = (np.asarray(x, dtype=float) for x in (q, v, a, u))
        wrenches = {s: np.asarray(w, dtype=float) for s, w in wrenches.items()}
        if not jac:
            r = self._residual(
                self.plant,
                self.context,
                self._base,
                self._P @ q,
                v,
                a,
                u,
                wrenches,
                SpatialForce,
                MultibodyForces(self.plant),
            )
            return r, None

        # one derivative vector [ε (nv), v (nv), a (nv), w_side (6) per side]; u enters linearly
        nv, sides = self.nv, list(wrenches)
        seed = np.eye(3 * nv + 6 * len(sides))
        grad_q = np.zeros((self.nq, seed.shape[0]))
        grad_q[:, :nv] = self._P @ self.integrate_coeffwise_jacobian(q)  # q_drake(q ⊕ ε)
        w_ad = {
            s: InitializeAutoDiff(wrenches[s], seed[3 * nv + 6 * i : 3 * nv + 6 * i + 6]).ravel()
            for i, s in enumerate(sides)
        }
        r_ad = self._residual(
            self.plant_ad,
            self.context_ad,
            self._base_ad,
            InitializeAutoDiff(self._P @ q, grad_q).ravel(),
            InitializeAutoDiff(v, seed[nv : 2 * nv]).ravel(),
            InitializeAutoDiff(a, seed[2 * nv : 3 * nv]).ravel(),
            u,
            w_ad,
            SpatialForce_[AutoDiffXd],
            MultibodyForces_[AutoDiffXd](self.plant_ad),
        )
        r, G = ExtractValue(r_ad).ravel(), ExtractGradient(r_ad)
        J = {"q": G[:, :nv], "v": G[:, nv : 2 * nv], "a": G[:, 2 * nv : 3 * nv]}
        J["u"] = self._u_block.copy()
        for i, s in enumerate(sides):
            J[s] = G[:, 3 * nv + 6 * i : 3 * nv + 6 * i + 6]
        return r, J
