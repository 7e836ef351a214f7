"""The simulated device built into Drake: what the gait optimizer's rigid model lacks
(docs/simulation.md, "The simulated device"), from its settings (exotools.simulation.plant_config).

Everything is built from
Drake's own elements: joint damping (implicit in SAP), actuator rotor inertia (in the mass
matrix), proximity properties, and a saturated ramp of primitives for the dry friction; no
Python runs per step.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import ProximityProperties, Role, RoleAssign
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import MatrixGain, Saturation

from exotools.simulation.plant_config import PlantConfig


def configure_plant(plant: MultibodyPlant, config: PlantConfig) -> None:
    """Before Finalize: each actuated joint's viscous damping (implicit in SAP) and its drive's
    reflected inertia (gear ratio 1, the inertia at the joint: it enters the mass matrix)."""
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        name = actuator.joint().name()
        actuator.joint().set_default_damping(config.joints.viscous_damping.of_joint(name))
        actuator.set_default_gear_ratio(1.0)
        actuator.set_default_rotor_inertia(config.drives.reflected_inertia.of_joint(name))


def _half_pair(config: PlantConfig) -> tuple[float, float]:
    """The stiffness and relaxation time each side of a ground-sole pair carries: Drake
    combines stiffnesses in series, k1 k2 / (k1 + k2), and adds relaxation times, so 2k and
    τ/2 on both sides give the pair k and τ = c / k."""
    k, c = config.contact.stiffness_n_m, config.contact.damping_n_s_m
    return 2.0 * k, 0.5 * c / k


def ground_properties(config: PlantConfig, mu: float) -> ProximityProperties:
    """The ground's proximity properties: friction `mu` and, with a spring-damper contact, its
    half of each pair's stiffness and relaxation time."""
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    if config.contact.model == "spring_damper":
        stiffness, relaxation = _half_pair(config)
        props.AddProperty("material", "point_contact_stiffness", stiffness)
        props.AddProperty("material", "relaxation_time", relaxation)
    return props


def point_frictions(count: int, mu: float, spread: float, seed: int) -> np.ndarray:
    """Each contact point's friction coefficient: `mu` times a seeded U[1 − spread, 1 + spread]
    draw (its own stream of the run's seed)."""
    rng = np.random.default_rng([seed, 0x504C414E54])  # "PLANT"
    return mu * rng.uniform(1.0 - spread, 1.0 + spread, size=count)


def set_sole_contact(
    plant: MultibodyPlant, scene_graph, config: PlantConfig, mu: float, seed: int
) -> dict[str, float]:
    """After Finalize: every sole point's friction (so that the pair with the ground has its
    drawn coefficient) and, with a spring-damper contact, its stiffness and relaxation time.
    Returns each point's pair friction coefficient, by geometry name."""
    inspector = scene_graph.model_inspector()
    ids = [
        gid
        for gid in inspector.GetAllGeometryIds(Role.kProximity)
        if inspector.GetFrameId(gid) != scene_graph.world_frame_id()
    ]
    ids.sort(key=inspector.GetName)
    pair_mu = point_frictions(len(ids), mu, config.contact.friction_spread, seed)
    drawn = {}
    for gid, target in zip(ids, pair_mu, strict=True):
        # Drake combines two coefficients as 2 μ1 μ2 / (μ1 + μ2): the point's own μ that gives
        # the pair `target` against the ground's `mu`
        own = mu if target == mu else target * mu / (2.0 * mu - target)
        props = ProximityProperties(inspector.GetProximityProperties(gid))
        _set(props, "coulomb_friction", CoulombFriction(own, own))
        if config.contact.model == "spring_damper":
            stiffness, relaxation = _half_pair(config)
            _set(props, "point_contact_stiffness", stiffness)
            _set(props, "relaxation_time", relaxation)
        scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)
        drawn[inspector.GetName(gid)] = float(target)
    return drawn


def remove_proximity(plant: MultibodyPlant, scene_graph) -> None:
    """After Finalize: every geometry of the plant loses its proximity role, so that Drake
    computes no contact (the paper's ground computes its own)."""
    inspector = scene_graph.model_inspector()
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        scene_graph.RemoveRole(plant.get_source_id(), gid, Role.kProximity)


def _set(props: ProximityProperties, name: str, value) -> None:
    if props.HasProperty("material", name):
        props.UpdateProperty("material", name, value)
    else:
        props.AddProperty("material", name, value)


def add_joint_friction(
    builder: DiagramBuilder, plant: MultibodyPlant, config: PlantConfig
) -> OutputPort | None:
    """The drives' Coulomb friction, −τ_c sat(q̇ / ω_ε), as generalized forces from Drake
    primitives (a gain, a saturation, a gain) on the plant's state; None without friction.

    It enters the plant's applied generalized forces, not its actuation: Drake clamps the
    actuation input together with the PD servo's output at the effort limit, while a drive's
    friction acts after its motor's torque limit.
    """
    friction = np.array(
        [
            config.joints.coulomb_friction.of_joint(plant.get_joint_actuator(i).joint().name())
            for i in plant.GetJointActuatorIndices()
        ]
    )
    if not np.any(friction > 0.0):
        return None
    nq, nv = plant.num_positions(), plant.num_velocities()
    velocity_index = [
        plant.get_joint_actuator(i).joint().velocity_start()
        for i in plant.GetJointActuatorIndices()
    ]
    n = len(velocity_index)
    rate = np.zeros((n, nq + nv))
    to_forces = np.zeros((nv, n))
    for k, j in enumerate(velocity_index):
        rate[k, nq + j] = 1.0 / config.joints.coulomb_velocity_rad_s
        to_forces[j, k] = -friction[k]
    ramp = builder.AddNamedSystem("joint_friction_rate", MatrixGain(rate))
    saturate = builder.AddNamedSystem(
        "joint_friction_saturation", Saturation(-np.ones(n), np.ones(n))
    )
    forces = builder.AddNamedSystem("joint_friction", MatrixGain(to_forces))
    builder.Connect(plant.get_state_output_port(), ramp.get_input_port())
    builder.Connect(ramp.get_output_port(), saturate.get_input_port())
    builder.Connect(saturate.get_output_port(), forces.get_input_port())
    return forces.get_output_port()
