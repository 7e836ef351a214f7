"""The paper's ground in a Drake diagram: Jiminy's `spring_damper` law
(exotools.simulation.paper_ground_law) at each sole-corner point, applied to the plant as one
spatial force per foot.

Drake's own contact cannot stand in for it: SAP's friction is Coulomb's (the block sticks),
TAMSI ignores PD-controlled actuators and the continuous plant's Stribeck law is flat at zero
slip (docs/simulation.md, "The paper's simulator"). So the plant keeps SAP for its joints and
servo, its ground carries no proximity geometry, and this system computes the law from the
plant's state at the start of each step: explicit, as a force the step holds.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.framework import LeafSystem, ValueProducer

from exotools.simulation.paper_ground_law import SpringDamperLaw, point_forces


class PaperGround(LeafSystem):
    """Input `plant_state`; outputs `spatial_forces` (for the plant's applied spatial force
    input) and `normal_force` (each body's total normal force, N, in the order of `points`:
    what the soles' force sensors read).

    `points` maps each contact body's name to its contact points (an (n, 3) array, body frame).
    """

    def __init__(self, plant: MultibodyPlant, points: dict[str, np.ndarray], law: SpringDamperLaw):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._law = law
        self._bodies = [plant.GetBodyByName(name) for name in points]
        self._points = [np.asarray(p, dtype=float).reshape(-1, 3) for p in points.values()]
        self._starts = np.cumsum([0] + [len(p) for p in self._points[:-1]])
        self._nx = plant.num_positions() + plant.num_velocities()
        self.plant_state_port = self.DeclareVectorInputPort("plant_state", self._nx)
        # both outputs are functions of the plant's state alone, computed once per state
        empty = np.zeros((len(self._bodies), 6))
        self._wrenches = self.DeclareCacheEntry(
            "foot_wrenches",
            ValueProducer(lambda: AbstractValue.Make(empty.copy()), self._calc_wrenches),
            {self.plant_state_port.ticket()},
        )
        self.spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self._wrenches.ticket()},
        )
        self.normal_force_port = self.DeclareVectorOutputPort(
            "normal_force",
            len(self._bodies),
            self._calc_normal_force,
            prerequisites_of_calc={self._wrenches.ticket()},
        )

    def foot_wrenches(self, state: np.ndarray) -> np.ndarray:
        """Per body, the ground's torque about the body's origin and its force (world frame):
        rows [τ (3), f (3)]; f_z is the body's normal force, blending included, as Jiminy's."""
        plant, context = self._plant, self._context
        plant.SetPositionsAndVelocities(context, state)
        offsets, positions, velocities = [], [], []
        for body, points in zip(self._bodies, self._points, strict=True):
            pose = plant.EvalBodyPoseInWorld(context, body)
            velocity = plant.EvalBodySpatialVelocityInWorld(context, body)
            r = points @ pose.rotation().matrix().T
            offsets.append(r)
            positions.append(pose.translation() + r)
            velocities.append(velocity.translational() + _cross(velocity.rotational(), r))
        positions = np.concatenate(positions)
        out = np.zeros((len(self._bodies), 6))
        if np.all(positions[:, 2] >= 0.0):
            return out
        offsets = np.concatenate(offsets)
        forces = point_forces(self._law, positions, np.concatenate(velocities))
        torques = _cross(offsets, forces)
        out[:, :3] = np.add.reduceat(torques, self._starts)
        out[:, 3:] = np.add.reduceat(forces, self._starts)
        return out

    def _calc_wrenches(self, context, value) -> None:
        value.set_value(self.foot_wrenches(self.plant_state_port.Eval(context)))

    def _calc_spatial_forces(self, context, output) -> None:
        wrenches = self._wrenches.Eval(context)
        forces = []
        for body, row in zip(self._bodies, wrenches, strict=True):
            force = ExternallyAppliedSpatialForce()
            force.body_index = body.index()
            force.p_BoBq_B = np.zeros(3)
            force.F_Bq_W = SpatialForce(row[:3], row[3:])
            forces.append(force)
        output.set_value(forces)

    def _calc_normal_force(self, context, output) -> None:
        output.SetFromVector(self._wrenches.Eval(context)[:, 5])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b row by row, for (n, 3) arrays or a 3-vector and an (n, 3) array (numpy's `cross`
    costs several times this on arrays this small)."""
    return a[..., _NEXT] * b[:, _LAST] - a[..., _LAST] * b[:, _NEXT]


_NEXT, _LAST = [1, 2, 0], [2, 0, 1]
