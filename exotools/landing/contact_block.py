"""A free block on the device's ground (one sphere per corner, as the soles touch it) or on the
paper's (one contact point per corner). The ground alone, without a robot: the landing probe
drops the robot's weight on it, and the crosscheck slides and lands it beside Jiminy."""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import HalfSpace, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from exotools.model.urdf import SOLE_SPHERE_RADIUS
from exotools.simulation.device import ground_properties
from exotools.simulation.paper_ground import PaperGround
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
    """A free block of `mass` and `size` with one contact at each of `corners` (block frame):
    a device-ground sphere of Coulomb coefficient `friction` whose lowest point is the corner,
    or on the paper's ground a point of its law (which carries its own coefficient). Tilted
    `tilt_deg` about x with its lowest corner at the ground (`clearance` above it), moving
    down at `speed`, pushed along y by `push` N from `push_from_s`. Returns the logged base
    pose (x y z, quaternion x y z w), velocity and normal load."""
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
    paper_ground = not config.contact.in_drake
    if not paper_ground:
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
        # the free body's generalized force is [torque, force] in the world frame
        push_force = np.array([0.0, 0.0, 0.0, 0.0, push, 0.0])
        hold = PiecewisePolynomial.ZeroOrderHold(
            [0.0, push_from_s, push_from_s + duration],
            np.column_stack([np.zeros(6), push_force, push_force]),
        )
        pusher = builder.AddSystem(TrajectorySource(hold))
        builder.Connect(pusher.get_output_port(), plant.get_applied_generalized_force_input_port())
    if paper_ground:
        ground = builder.AddSystem(
            PaperGround(plant, {"block": np.asarray(corners, float)}, config.contact.law())
        )
        builder.Connect(plant.get_state_output_port(), ground.plant_state_port)
        builder.Connect(ground.spatial_forces_port, plant.get_applied_spatial_force_input_port())
        load_port = ground.normal_force_port
    else:
        load_port = plant.get_generalized_contact_forces_output_port(body.model_instance())
    state_log = LogVectorOutput(plant.get_state_output_port(), builder, time_step)
    force_log = LogVectorOutput(load_port, builder, time_step)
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
        # the ground's normal force on the block: the paper ground's own, or the z row of the
        # generalized contact force on the free body ([torque(3), force(3)], world frame)
        "load": np.asarray(forces.data())[0 if paper_ground else 5],
    }
