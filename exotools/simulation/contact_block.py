"""A free block on the device's ground: one sphere per corner, as the soles touch it. The
ground alone, without a robot: the landing probe drops the robot's weight on it, and the
crosscheck slides and lands it beside Jiminy."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import HalfSpace, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from exotools.model.urdf import SOLE_SPHERE_RADIUS
from exotools.simulation.device import ground_properties
from exotools.simulation.plant_config import PlantConfig


def block_run(
    config: PlantConfig,
    *,
    mass: float,
    size,
    corners,
    friction: float,
    tilt_deg: float = 0.0,
    speed: float = 0.0,
    push: float = 0.0,
    push_from_s: float = 0.5,
    duration: float,
    time_step: float = 1e-3,
    clearance: float = 1e-6,
) -> dict:
    """A free block of `mass` and `size` on one device-ground sphere per corner (its lowest
    point at the corner, block frame), tilted `tilt_deg` about x with its lowest corner at the
    ground (`clearance` above it), moving down at `speed`, pushed along y by `push` N from `push_from_s`. Returns the
    logged base pose (x y z, quaternion x y z w), velocity and normal load."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=time_step, discrete_contact_approximation="sap", contact_model="point"
        ),
        builder,
    )
    body = plant.AddRigidBody(
        "block", SpatialInertia(mass, np.zeros(3), UnitInertia.SolidBox(*size))
    )
    props = ground_properties(config, friction)
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform(), HalfSpace(), "ground", props
    )
    for i, corner in enumerate(corners):
        centre = np.asarray(corner, float) + np.array([0.0, 0.0, SOLE_SPHERE_RADIUS])
        plant.RegisterCollisionGeometry(
            body,
            RigidTransform(centre),
            Sphere(SOLE_SPHERE_RADIUS),
            f"corner_{i}",
            ProximityProperties(props),
        )
    plant.Finalize()
    if push:
        force = ExternallyAppliedSpatialForce()
        force.body_index = body.index()
        force.F_Bq_W = SpatialForce(np.zeros(3), [0.0, push, 0.0])
        pusher = builder.AddSystem(_PushFrom(force, push_from_s))
        builder.Connect(pusher.get_output_port(), plant.get_applied_spatial_force_input_port())
    state_log = LogVectorOutput(plant.get_state_output_port(), builder, time_step)
    force_log = LogVectorOutput(
        plant.get_generalized_contact_forces_output_port(body.model_instance()), builder, time_step
    )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    tilt = math.radians(tilt_deg)
    lowest = min(
        (RollPitchYaw(tilt, 0, 0).ToRotationMatrix() @ np.asarray(c, float))[2] for c in corners
    )
    plant.SetFreeBodyPose(
        pc, body, RigidTransform(RollPitchYaw(tilt, 0, 0), [0, 0, -lowest + clearance])
    )
    plant.SetFreeBodySpatialVelocity(pc, body, SpatialVelocity(np.zeros(3), [0, 0, -speed]))
    simulator.AdvanceTo(duration)
    states = state_log.FindLog(context)
    forces = force_log.FindLog(context)
    x = np.asarray(states.data()).T  # q: w x y z, x y z; v: ω, v (world)
    base = np.column_stack([x[:, 4:7], x[:, 1:4], x[:, 0]])
    return {
        "t": np.asarray(states.sample_times()),
        "base": base,
        "base_velocity": np.column_stack([x[:, 10:13], x[:, 7:10]]),
        # the generalized contact force on the free body: [torque(3), force(3)], world frame
        "load": np.asarray(forces.data())[5],
    }


class _PushFrom(LeafSystem):
    """The applied forces: none before `at_s`, `force` (an ExternallyAppliedSpatialForce) from
    then on."""

    def __init__(self, force: ExternallyAppliedSpatialForce, at_s: float):
        super().__init__()
        self._force, self._at = force, at_s
        self.DeclareAbstractOutputPort(
            "forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc
        )

    def _calc(self, context, output) -> None:
        output.set_value([self._force] if context.get_time() >= self._at - 1e-12 else [])
