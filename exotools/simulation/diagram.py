"""Assemble the closed-loop Drake diagram: plant, sensors, controller, regulator, pushes, logs."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, HalfSpace, ProximityProperties, Role, RoleAssign
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, VectorLogSink

from controllers.config import load_gains
from controllers.foot_placement import FootPlacementRegulator
from controllers.push import PelvisPush, Push
from controllers.sensing import JointEncoders, PelvisTruth, SoleContactSensor
from controllers.virtual_constraint import VirtualConstraintController
from exotools.conventions import StateConverter
from exotools.gait_library import GaitLibrary
from exotools.model.loaders import add_to_plant, load_pinocchio

REGULATORS = ("none", "foot-placement", "adaptive")
ESTIMATORS = ("inekf", "ground-truth")


@dataclass
class SimulationConfig:
    """Everything that defines one closed-loop run."""

    velocity: float
    regulator: str = "foot-placement"
    duration: float = 60.0
    time_step: float = 1e-3
    pushes: list[Push] = field(default_factory=list)
    seed: int = 0
    record: bool = False
    gains_file: str | None = None
    log_period: float = 0.01
    estimator: str = "inekf"
    estimator_file: str | None = None
    initial_state: tuple[np.ndarray, np.ndarray] | None = None  # (q, v), for the estimator
    adaptive_weights: np.ndarray | None = None  # (2, neurons), learned in an earlier run


@dataclass
class Simulation:
    """The built diagram and the handles a run needs."""

    diagram: Diagram
    plant: MultibodyPlant
    converter: StateConverter
    controller: VirtualConstraintController
    regulator: FootPlacementRegulator | None
    estimator: object | None
    logs: dict[str, VectorLogSink]
    meshcat: object | None
    visualizer: object | None
    gains: dict


def _set_sole_friction(plant: MultibodyPlant, scene_graph, mu: float) -> None:
    """Give every collision geometry of the plant the friction coefficient `mu`."""
    inspector = scene_graph.model_inspector()
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        if inspector.GetFrameId(gid) == scene_graph.world_frame_id():
            continue
        props = ProximityProperties(inspector.GetProximityProperties(gid))
        if props.HasProperty("material", "coulomb_friction"):
            props.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
        else:
            props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
        scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


def build_simulation(library: GaitLibrary, urdf: str, config: SimulationConfig) -> Simulation:
    """The closed loop for `config`, on the model `urdf`, walking the library's gaits."""
    if config.regulator not in REGULATORS:
        raise ValueError(f"unknown regulator {config.regulator!r}")
    gains = load_gains(config.gains_file)
    mu = float(library.contact["friction"])
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step, discrete_contact_approximation="sap", contact_model="point"
        ),
        builder,
    )
    instance = add_to_plant(plant, urdf)
    plant_servo = gains["pd"]["servo"] == "plant"
    if plant_servo:
        _set_servo_gains(plant, gains)
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform(), HalfSpace(), "ground", CoulombFriction(mu, mu)
    )
    plant.RegisterVisualGeometry(
        plant.world_body(),
        RigidTransform([0, 0, -0.005]),
        Box(60, 6, 0.01),
        "ground_visual",
        np.array([0.78, 0.78, 0.75, 1.0]),
    )
    plant.Finalize()
    _set_sole_friction(plant, scene_graph, mu)
    model = load_pinocchio(urdf)
    converter = StateConverter(plant, model)
    joint_names = library.joint_names
    if joint_names != converter.joint_names:
        raise ValueError("the simulated model's joints differ from the library's")
    dt = config.time_step
    weight = plant.CalcTotalMass(plant.CreateDefaultContext()) * 9.81

    encoders = builder.AddNamedSystem("encoders", JointEncoders(converter))
    truth = builder.AddNamedSystem("pelvis_truth", PelvisTruth(converter))
    contact = builder.AddNamedSystem(
        "contact_sensor",
        SoleContactSensor(
            plant,
            {"left": "left_foot", "right": "right_foot"},
            gains["contact"]["on_fraction"] * weight,
            gains["contact"]["off_fraction"] * weight,
            dt,
        ),
    )
    roles = [n.split("_", 1)[1] for n in joint_names]
    kp = np.array([gains["pd"]["kp"][r] for r in roles])
    kd = np.array([gains["pd"]["kd"][r] for r in roles])
    effort = np.array(
        [model.effortLimit[model.joints[model.getJointId(n)].idx_v] for n in joint_names]
    )
    controller = builder.AddNamedSystem(
        "controller",
        VirtualConstraintController(
            library.at(config.velocity),
            kp,
            kd,
            effort,
            converter.actuation_order,
            dt,
            gains["scheduling"]["early_touchdown_after_tau"],
            gains["pd"]["feedforward"],
            joint_names,
            gains["balance"]["torso_gain"],
            gains["balance"]["swing_foot_gain"],
            plant_servo,
        ),
    )
    if plant_servo:
        builder.Connect(controller.desired_state_port, plant.get_desired_state_input_port(instance))
    for src, dst in (
        (plant.get_state_output_port(), encoders.plant_state_port),
        (plant.get_state_output_port(), truth.plant_state_port),
        (plant.get_contact_results_output_port(), contact.contact_results_port),
        (encoders.joint_state_port, controller.joint_state_port),
        (contact.contact_port, controller.contact_port),
        (controller.torque_port, plant.get_actuation_input_port()),
    ):
        builder.Connect(src, dst)
    # what the controller and the regulator believe about the pelvis
    estimator = None
    velocity_source, torso_source = truth.velocity_port, truth.torso_port
    if config.estimator == "inekf":
        estimator, imu = _add_estimator(builder, plant, model, joint_names, config, dt)
        builder.Connect(encoders.joint_state_port, estimator.joint_state_port)
        builder.Connect(contact.contact_port, estimator.contact_port)
        velocity_source, torso_source = estimator.velocity_port, estimator.torso_port
    elif config.estimator != "ground-truth":
        raise ValueError(f"unknown estimator {config.estimator!r}")
    builder.Connect(torso_source, controller.pelvis_orientation_port)

    regulator = None
    if config.regulator == "none":
        zero = builder.AddNamedSystem(
            "no_regulator", ConstantVectorSource(np.zeros(len(joint_names)))
        )
        builder.Connect(zero.get_output_port(), controller.offsets_port)
    else:
        regulator = builder.AddNamedSystem(
            "regulator",
            _make_regulator(config, joint_names, gains, dt),
        )
        builder.Connect(controller.phase_port, regulator.phase_port)
        builder.Connect(velocity_source, regulator.velocity_port)
        builder.Connect(torso_source, regulator.torso_port)
        builder.Connect(regulator.offsets_port, controller.offsets_port)

    push = builder.AddNamedSystem("push", PelvisPush(plant, config.pushes))
    builder.Connect(push.spatial_forces_port, plant.get_applied_spatial_force_input_port())

    period = config.log_period
    logs = {
        "plant_state": LogVectorOutput(plant.get_state_output_port(), builder, period),
        "pelvis": LogVectorOutput(truth.pelvis_port, builder, period),
        "torque": LogVectorOutput(plant.get_net_actuation_output_port(), builder, period),
        "phase": LogVectorOutput(controller.phase_port, builder, period),
        "normal_force": LogVectorOutput(contact.normal_force_port, builder, period),
        "contact": LogVectorOutput(contact.contact_port, builder, period),
    }
    if estimator is not None:
        logs["estimate"] = LogVectorOutput(estimator.estimate_port, builder, period)
        logs["covariance"] = LogVectorOutput(estimator.covariance_port, builder, period)
        logs["rejected"] = LogVectorOutput(estimator.rejected_port, builder, period)
        logs["estimator_contacts"] = LogVectorOutput(estimator.contacts_port, builder, period)
        logs["imu"] = LogVectorOutput(imu.imu_port, builder, period)
        logs["imu_bias"] = LogVectorOutput(imu.bias_port, builder, period)
    if regulator is not None:
        logs["regulator"] = LogVectorOutput(regulator.regulator_port, builder, period)
        logs["joint_offsets"] = LogVectorOutput(regulator.offsets_port, builder, period)

    meshcat = visualizer = None
    if config.record:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        from exotools.meshcat_html import local_meshcat

        meshcat = local_meshcat()
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 30)
        )
        ahead = 0.5 * config.velocity * config.duration
        meshcat.SetCameraPose([ahead + 1.2, -2.6, 1.3], [ahead, 0.0, 0.6])
    diagram = builder.Build()
    return Simulation(
        diagram,
        plant,
        converter,
        controller,
        regulator,
        estimator,
        logs,
        meshcat,
        visualizer,
        gains,
    )


def _set_servo_gains(plant: MultibodyPlant, gains: dict) -> None:
    """Drake's PD-controlled actuators: the joint servo, integrated implicitly by SAP."""
    from pydrake.multibody.tree import PdControllerGains

    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        role = actuator.joint().name().split("_", 1)[1]
        actuator.set_controller_gains(
            PdControllerGains(p=gains["pd"]["kp"][role], d=gains["pd"]["kd"][role])
        )


def _add_estimator(builder, plant, model, joint_names, config: SimulationConfig, dt: float):
    """The pelvis IMU and the invariant EKF, started at the run's initial state."""
    from controllers.config import load_estimator_config
    from controllers.imu import add_pelvis_imu
    from controllers.invariant_ekf import InvariantEKF

    settings = load_estimator_config(config.estimator_file)
    imu_cfg = settings["imu"]
    rng = np.random.default_rng(config.seed)
    bias = np.concatenate(
        [
            rng.normal(scale=imu_cfg["initial_gyro_bias_std"], size=3),
            rng.normal(scale=imu_cfg["initial_accel_bias_std"], size=3),
        ]
    )
    imu = add_pelvis_imu(builder, plant, imu_cfg, dt, bias)
    if config.initial_state is None:
        raise ValueError("the estimator needs the run's initial state")
    q0, v0 = config.initial_state
    R0 = StateConverter.base_rotation(q0)
    estimator = builder.AddNamedSystem(
        "estimator",
        InvariantEKF(
            model,
            joint_names,
            settings["filter"],
            dt,
            (R0, R0 @ v0[:3], np.asarray(q0[:3], dtype=float)),
            settings["initial_std"],
            (imu_cfg["max_rate_rad_s"], imu_cfg["max_accel_m_s2"]),
        ),
    )
    builder.Connect(imu.imu_port, estimator.imu_port)
    return estimator, imu


def _make_regulator(config: SimulationConfig, joint_names: list[str], gains: dict, dt: float):
    target = (config.velocity, 0.0)
    if config.regulator == "foot-placement":
        return FootPlacementRegulator(joint_names, target, gains["foot_placement"], dt)
    from controllers.adaptive import AdaptiveRegulator

    return AdaptiveRegulator(
        joint_names, target, gains["foot_placement"], gains["adaptive"], dt, config.adaptive_weights
    )
