"""Sensors read off the plant: joint encoders, ground-truth pelvis state, sole contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from exotools.conventions import StateConverter


class JointEncoders(LeafSystem):
    """Joint angles and rates (file joint order) from the plant state: output `joint_state`."""

    def __init__(self, converter: StateConverter):
        """One input, `plant_state`; one output, `joint_state` (q then q̇, 12 + 12)."""
        super().__init__()
        self._conv = converter
        self.plant_state_port = self.DeclareVectorInputPort(
            "plant_state", converter.nq + converter.nv
        )
        n = converter.nv - 6
        self.joint_state_port = self.DeclareVectorOutputPort("joint_state", 2 * n, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        q, v = self._conv.x_from_drake(self.plant_state_port.Eval(context))
        output.SetFromVector(np.concatenate([q[7:], v[6:]]))


class PelvisTruth(LeafSystem):
    """Ground-truth pelvis state: output `pelvis` = [p (world), rpy, v (world), ω (world)], and
    behind the estimator's port names `velocity`, `torso` (roll, pitch) and `yaw`."""

    def __init__(self, converter: StateConverter):
        """One input, `plant_state`."""
        super().__init__()
        self._conv = converter
        self.plant_state_port = self.DeclareVectorInputPort(
            "plant_state", converter.nq + converter.nv
        )
        self.pelvis_port = self.DeclareVectorOutputPort("pelvis", 12, self._calc)
        self.velocity_port = self.DeclareVectorOutputPort("velocity", 3, self._calc_velocity)
        self.torso_port = self.DeclareVectorOutputPort("torso", 2, self._calc_torso)
        self.yaw_port = self.DeclareVectorOutputPort("yaw", 1, self._calc_yaw)

    def _calc(self, context, output: BasicVector) -> None:
        q, v = self._conv.x_from_drake(self.plant_state_port.Eval(context))
        R = StateConverter.base_rotation(q)
        output.SetFromVector(np.concatenate([q[:3], pin.rpy.matrixToRpy(R), R @ v[:3], R @ v[3:6]]))

    def _calc_torso(self, context, output: BasicVector) -> None:
        quat = self._conv.base_quaternion_xyzw(self.plant_state_port.Eval(context))
        output.SetFromVector(pin.rpy.matrixToRpy(pin.Quaternion(quat).toRotationMatrix())[:2])

    def _calc_yaw(self, context, output: BasicVector) -> None:
        quat = self._conv.base_quaternion_xyzw(self.plant_state_port.Eval(context))
        output.SetFromVector(pin.rpy.matrixToRpy(pin.Quaternion(quat).toRotationMatrix())[2:])

    def _calc_velocity(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._conv.base_world_velocity(self.plant_state_port.Eval(context)))


class SoleContactSensor(LeafSystem):
    """Normal force of each sole from the plant's contact results, and a contact flag per sole
    with hysteresis (on above `on_force`, off below `off_force`), held in discrete state."""

    def __init__(
        self,
        plant: MultibodyPlant,
        foot_bodies: dict[str, str],
        on_force: float,
        off_force: float,
        period: float,
    ):
        """Input `contact_results`; outputs `normal_force` (left, right) and `contact`."""
        super().__init__()
        self._bodies = [plant.GetBodyByName(foot_bodies[s]).index() for s in ("left", "right")]
        self._on, self._off = on_force, off_force
        self.contact_results_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._flags = self.DeclareDiscreteState(2)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.normal_force_port = self.DeclareVectorOutputPort("normal_force", 2, self._calc_force)
        self.contact_port = self.DeclareVectorOutputPort(
            "contact",
            2,
            self._calc_contact,
            prerequisites_of_calc={self.discrete_state_ticket(self._flags)},
        )

    @property
    def thresholds(self) -> tuple[float, float]:
        """(on, off) normal-force thresholds of the contact flags (N)."""
        return self._on, self._off

    def normal_forces(self, context) -> np.ndarray:
        """Vertical ground force on each foot (N)."""
        results = self.contact_results_port.Eval(context)
        force = np.zeros(2)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            fz = info.contact_force()[2]
            for k, body in enumerate(self._bodies):
                if info.bodyB_index() == body:
                    force[k] += fz
                elif info.bodyA_index() == body:
                    force[k] -= fz
        return force

    def _update(self, context, discrete_state) -> EventStatus:
        force = self.normal_forces(context)
        flags = context.get_discrete_state(self._flags).get_value().copy()
        flags[force > self._on] = 1.0
        flags[force < self._off] = 0.0
        discrete_state.get_mutable_vector(self._flags).SetFromVector(flags)
        return EventStatus.Succeeded()

    def _calc_force(self, context, output: BasicVector) -> None:
        output.SetFromVector(self.normal_forces(context))

    def _calc_contact(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._flags).get_value())
