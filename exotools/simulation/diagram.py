"""Assemble the closed-loop Drake diagram: plant, sensors, controller, regulator, pushes, logs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from pydrake.common import RandomDistribution
from pydrake.geometry import Box, HalfSpace
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    RandomSource,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from controllers.config import ControllerGains, SensorSettings, ServoConfig
from controllers.foot_placement import FootPlacementRegulator
from controllers.offset_plan import constant_plan
from controllers.push import pelvis_push_source
from controllers.sensing import JointEncoders, PelvisTruth, SoleContactSensor, SoleNormalForces
from controllers.velocity_command import VelocitySchedule
from controllers.virtual_constraint import VirtualConstraintController
from exotools.constants import GRAVITY, SIDES
from exotools.conventions import StateConverter
from exotools.gait.library import GaitLibrary
from exotools.model.loaders import add_to_plant, load_pinocchio
from exotools.model.urdf import sole_contact_points
from exotools.simulation.device import (
    add_joint_friction,
    configure_plant,
    ground_properties,
    remove_proximity,
    set_sole_contact,
)
from exotools.simulation.paper_ground import PaperGround
from exotools.simulation.plant_config import PlantConfig
from exotools.simulation.scenario import ResolvedScenario, Scenario
from exotools.simulation.signal_log import SignalLog

#: the logs' sampling period (s)
LOG_PERIOD_S = 0.01
#: the feet's bodies, by side
FEET = {"left": "left_foot", "right": "right_foot"}


@dataclass
class Simulation:
    """The built diagram and the handles a run needs."""

    diagram: Diagram
    plant: MultibodyPlant
    converter: StateConverter
    controller: VirtualConstraintController
    regulator: FootPlacementRegulator | None
    estimator: object | None
    logs: SignalLog
    meshcat: object | None
    visualizer: object | None
    gains: ControllerGains
    schedule: VelocitySchedule


def build_simulation(
    resolved: ResolvedScenario,
    initial_state: tuple[np.ndarray, np.ndarray],
    log_period_s: float = LOG_PERIOD_S,
    plant_step_divisor: int = 1,
) -> Simulation:
    """The closed loop of a resolved scenario, started at `initial_state` (Pinocchio q, v:
    where the estimator starts), logging every `log_period_s`, its plant stepping
    `plant_step_divisor` times per control period. Every rule was checked when the scenario
    was resolved."""
    s = resolved.scenario
    library, urdf, gains, schedule = (
        resolved.library, resolved.urdf, resolved.gains, resolved.schedule
    )  # fmt: skip
    builder = DiagramBuilder()
    plant, scene_graph, instance = add_plant(
        builder, urdf, library, gains, resolved.plant, s.time_step_s / plant_step_divisor, s.seed
    )
    model = load_pinocchio(urdf)
    converter = StateConverter(plant, model)
    nominal = model if urdf == library.model["urdf"] else load_pinocchio(library.model["urdf"])
    settings = resolved.estimator_settings
    sensors = _add_sensors(
        builder,
        plant,
        converter,
        sole_normal_forces(builder, plant, urdf, resolved.plant),
        pin.computeTotalMass(nominal),
        gains,
        settings,
        s.time_step_s,
    )
    command = builder.AddNamedSystem("velocity_command", schedule.source())
    controller = _add_controller(
        builder, plant, instance, model, converter, library, gains, s, schedule.at(0.0)
    )
    builder.Connect(sensors.encoders.joint_state_port, controller.joint_state_port)
    builder.Connect(sensors.contact.contact_port, controller.contact_port)

    # what the controller and the regulator believe about the pelvis
    estimator = imu = None
    velocity_source, torso_source = sensors.truth.velocity_port, sensors.truth.torso_port
    yaw_source = sensors.truth.yaw_port
    if s.estimator == "inekf":
        estimator, imu = _add_estimator(
            builder, plant, model, library.joint_names, settings, s, initial_state
        )
        builder.Connect(sensors.encoders.joint_state_port, estimator.joint_state_port)
        builder.Connect(sensors.contact.contact_port, estimator.contact_port)
        velocity_source, torso_source = estimator.velocity_port, estimator.torso_port
        yaw_source = estimator.yaw_port
    builder.Connect(torso_source, controller.pelvis_orientation_port)

    regulator = _add_regulator(builder, library.joint_names, gains, resolved)
    fixed = _fixed_offsets(builder, library.joint_names, s, with_regulator=regulator is not None)
    if regulator is None:
        builder.Connect(fixed, controller.offset_plan_port)
        builder.Connect(command.get_output_port(), controller.command_port)
    else:
        # the controller walks the commanded speed plus the regulator's gait-speed offset
        walked = builder.AddNamedSystem("walked_command", Adder(2, 1))
        builder.Connect(command.get_output_port(), walked.get_input_port(0))
        builder.Connect(regulator.command_offset_port, walked.get_input_port(1))
        builder.Connect(walked.get_output_port(), controller.command_port)
        builder.Connect(command.get_output_port(), regulator.command_port)
        builder.Connect(controller.phase_port, regulator.phase_port)
        builder.Connect(velocity_source, regulator.velocity_port)
        builder.Connect(torso_source, regulator.torso_port)
        builder.Connect(controller.reference_velocity_port, regulator.reference_port)
        builder.Connect(yaw_source, regulator.yaw_port)
        if fixed is None:
            builder.Connect(regulator.plan_port, controller.offset_plan_port)
        else:  # the fixed offsets on top of the regulator's plan (both ends of every domain)
            plan = builder.AddNamedSystem("offset_plan", Adder(2, regulator.plan_port.size()))
            builder.Connect(regulator.plan_port, plan.get_input_port(0))
            builder.Connect(fixed, plan.get_input_port(1))
            builder.Connect(plan.get_output_port(), controller.offset_plan_port)

    forces = [add_joint_friction(builder, plant, resolved.plant)]
    if resolved.pushes:
        forces.append(
            builder.AddNamedSystem(
                "push", pelvis_push_source(plant, list(resolved.pushes))
            ).get_output_port()
        )
    forces = [f for f in forces if f is not None]
    if len(forces) == 1:
        builder.Connect(forces[0], plant.get_applied_generalized_force_input_port())
    elif forces:
        total = builder.AddNamedSystem("applied_forces", Adder(len(forces), plant.num_velocities()))
        for k, port in enumerate(forces):
            builder.Connect(port, total.get_input_port(k))
        builder.Connect(total.get_output_port(), plant.get_applied_generalized_force_input_port())

    logs = _add_logs(
        builder, plant, sensors, controller, estimator, imu, regulator, command, log_period_s
    )
    meshcat = visualizer = None
    if s.record_html:
        meshcat, visualizer = _add_visualizer(builder, scene_graph, schedule, s.duration_s)
    return Simulation(
        diagram=builder.Build(),
        plant=plant,
        converter=converter,
        controller=controller,
        regulator=regulator,
        estimator=estimator,
        logs=logs,
        meshcat=meshcat,
        visualizer=visualizer,
        gains=gains,
        schedule=schedule,
    )


def add_plant(
    builder,
    urdf: str,
    library: GaitLibrary,
    gains: ControllerGains,
    device: PlantConfig,
    time_step: float,
    seed: int,
):
    """The discrete SAP plant with the model, its servo, the simulated device's drives and
    contact (exotools.simulation.device; each sole point's friction drawn from `seed`), and the
    ground. On the paper's ground the ground has no proximity geometry and the robot's lose
    their role: `sole_normal_forces` adds the ground that pushes."""
    mu = float(library.contact.friction)
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=time_step, discrete_contact_approximation="sap", contact_model="point"
        ),
        builder,
    )
    instance = add_to_plant(plant, urdf)
    if gains.pd.servo == "plant":
        _set_servo_gains(plant, gains.pd)
    configure_plant(plant, device)
    if device.contact.in_drake:
        plant.RegisterCollisionGeometry(
            plant.world_body(),
            RigidTransform(),
            HalfSpace(),
            "ground",
            ground_properties(device, mu),
        )
    plant.RegisterVisualGeometry(
        plant.world_body(),
        RigidTransform([0, 0, -0.005]),
        Box(60, 6, 0.01),
        "ground_visual",
        np.array([0.78, 0.78, 0.75, 1.0]),
    )
    plant.Finalize()
    if device.contact.in_drake:
        set_sole_contact(plant, scene_graph, device, mu, seed)
    else:
        remove_proximity(plant, scene_graph)
    return plant, scene_graph, instance


def sole_normal_forces(builder, plant: MultibodyPlant, urdf: str, device: PlantConfig):
    """The port of each foot's true normal force (left, right): read off the plant's contact
    results on a Drake ground, or computed by the paper's ground, which this adds (its forces
    into the plant's applied spatial forces)."""
    if device.contact.in_drake:
        forces = builder.AddNamedSystem("sole_normal_forces", SoleNormalForces(plant, FEET))
        builder.Connect(plant.get_contact_results_output_port(), forces.contact_results_port)
        return forces.normal_force_port
    points = sole_contact_points(urdf)
    ground = builder.AddNamedSystem(
        "paper_ground",
        PaperGround(
            plant,
            {points[s][0]["link"]: np.array([p["xyz"] for p in points[s]]) for s in SIDES},
            device.contact.law(),
        ),
    )
    builder.Connect(plant.get_state_output_port(), ground.plant_state_port)
    builder.Connect(ground.spatial_forces_port, plant.get_applied_spatial_force_input_port())
    return ground.normal_force_port


def _set_servo_gains(plant: MultibodyPlant, servo: ServoConfig) -> None:
    """Drake's PD-controlled actuators: the joint servo, integrated implicitly by SAP."""
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        name = actuator.joint().name()
        actuator.set_controller_gains(
            PdControllerGains(p=servo.kp.of_joint(name), d=servo.kd.of_joint(name))
        )


@dataclass(frozen=True)
class _Sensors:
    encoders: JointEncoders
    truth: PelvisTruth
    contact: SoleContactSensor
    true_normal_force: object  # the output port the force sensors read (left, right; N)


def _add_sensors(
    builder,
    plant,
    converter,
    true_normal_force,
    nominal_mass: float,
    gains,
    settings: SensorSettings,
    dt: float,
) -> _Sensors:
    """Encoders, the ground-truth pelvis, and the soles' force sensors with contact thresholds
    from the nominal model's weight (the library's model: the device does not know the true
    plant's mass). Sensor noise comes from seeded Drake RandomSources."""
    nominal_weight = nominal_mass * GRAVITY
    enc = settings.encoders
    encoders = builder.AddNamedSystem(
        "encoders",
        JointEncoders(converter, enc.angle_std_rad, enc.resolution_rad, enc.rate_std_rad_s),
    )
    truth = builder.AddNamedSystem("pelvis_truth", PelvisTruth(converter))
    contact = builder.AddNamedSystem(
        "contact_sensor",
        SoleContactSensor(
            *gains.contact.thresholds(nominal_weight, settings.sole_force.force_std_n),
            dt,
            settings.sole_force.force_std_n,
        ),
    )
    builder.Connect(plant.get_state_output_port(), encoders.plant_state_port)
    builder.Connect(plant.get_state_output_port(), truth.plant_state_port)
    builder.Connect(true_normal_force, contact.true_normal_force_port)
    for name, port in (
        ("encoder_noise", encoders.white_port),
        ("sole_force_noise", contact.white_port),
    ):
        white = builder.AddNamedSystem(
            name, RandomSource(RandomDistribution.kGaussian, port.size(), dt)
        )
        builder.Connect(white.get_output_port(), port)
    return _Sensors(encoders, truth, contact, true_normal_force)


def _add_controller(
    builder, plant, instance, model, converter, library, gains, s: Scenario, initial_velocity: float
):
    """The virtual-constraint controller, wired to the servo (or to the actuation input)."""
    names = library.joint_names
    effort = np.array([model.effortLimit[model.joints[model.getJointId(n)].idx_v] for n in names])
    controller = builder.AddNamedSystem(
        "controller",
        VirtualConstraintController(
            library=library,
            joint_names=names,
            actuation_order=converter.actuation_order,
            effort_limit=effort,
            servo=gains.pd,
            balance=gains.balance,
            scheduling=gains.scheduling,
            control_period=s.time_step_s,
            initial_velocity=initial_velocity,
            start=s.start,
        ),
    )
    if gains.pd.servo == "plant":
        builder.Connect(controller.desired_state_port, plant.get_desired_state_input_port(instance))
    builder.Connect(controller.torque_port, plant.get_actuation_input_port())
    return controller


def _fixed_offsets(builder, joint_names: list[str], s: Scenario, with_regulator: bool):
    """The output port of the scenario's fixed joint-target offsets (a sensitivity study), as
    an offset plan: alone, every domain's plan (domain −1); added to a regulator's plan, an
    increment of both ends of its domain's (domain and step fields 0). None with a regulator
    and no offsets."""
    if with_regulator and not s.joint_offsets:
        return None
    offsets = np.zeros(len(joint_names))
    for name, value in s.joint_offsets.items():
        offsets[joint_names.index(name)] = value
    zero = np.zeros_like(offsets)
    plans = [constant_plan(zero), constant_plan(offsets)]
    if with_regulator:
        plans = [np.concatenate([[0.0, 0.0], p[2:]]) for p in plans]
    start, end = s.joint_offsets_ramp_s
    if end == 0.0:
        source = ConstantVectorSource(plans[1])
    else:  # 0 until `start`, then linear to the offsets at `end`, held after (clamped)
        times = [start, end] if start == 0.0 else [0.0, start, end]
        values = plans if start == 0.0 else [plans[0], *plans]
        source = TrajectorySource(
            PiecewisePolynomial.FirstOrderHold(times, np.column_stack(values))
        )
    return builder.AddNamedSystem("fixed_offsets", source).get_output_port()


def _add_regulator(builder, joint_names, gains: ControllerGains, resolved: ResolvedScenario):
    """The chosen foot-placement regulator, or None."""
    s = resolved.scenario
    if s.regulator == "none":
        return None
    foot = gains.foot_placement
    if s.regulator == "lateral":
        # no forward part at all: neither the hip-sagittal offsets nor the gait-speed term
        foot = gains.replace("foot_placement", kp_x=0.0, kd_x=0.0, speed_gain=0.0).foot_placement
    # a whole number of control ticks, at least one
    ticks = max(1, round(foot.sample_period_s / s.time_step_s))
    sample_period = ticks * s.time_step_s
    if s.regulator == "adaptive":
        from controllers.adaptive import AdaptiveRegulator

        system = AdaptiveRegulator(
            joint_names=joint_names,
            gains=foot,
            network=gains.adaptive,
            sample_period=sample_period,
            initial_weights=resolved.adaptive_weights,
        )
    else:
        system = FootPlacementRegulator(
            joint_names=joint_names, gains=foot, sample_period=sample_period
        )
    return builder.AddNamedSystem("regulator", system)


def _add_logs(builder, plant, sensors, controller, estimator, imu, regulator, command, period):
    """Vector logs of everything a run's summary, figures and files need, every `period` s."""
    sources = {
        "plant_state": plant.get_state_output_port(),
        "pelvis": sensors.truth.pelvis_port,
        "torque": plant.get_net_actuation_output_port(),
        "phase": controller.phase_port,
        "desired_state": controller.desired_state_port,
        "command": command.get_output_port(),
        "normal_force": sensors.contact.normal_force_port,
        "true_normal_force": sensors.true_normal_force,
        "contact": sensors.contact.contact_port,
    }
    if estimator is not None:
        sources.update(
            estimate=estimator.estimate_port,
            covariance=estimator.covariance_port,
            rejected=estimator.rejected_port,
            estimator_contacts=estimator.contacts_port,
            imu=imu.imu_port,
            imu_bias=imu.bias_port,
        )
    if regulator is not None:
        sources.update(
            regulator=regulator.regulator_port, joint_offsets=controller.joint_offsets_port
        )
    return SignalLog.add_to(builder, sources, period)


def _add_visualizer(builder, scene_graph, schedule: VelocitySchedule, duration_s: float):
    """A localhost Meshcat recording, the camera on the middle of the walk."""
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

    from exotools.simulation.meshcat_html import local_meshcat

    meshcat = local_meshcat()
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 30)
    )
    ahead = 0.5 * schedule.final * duration_s
    meshcat.SetCameraPose([ahead + 1.2, -2.6, 1.3], [ahead, 0.0, 0.6])
    return meshcat, visualizer


def _add_estimator(
    builder,
    plant,
    model,
    joint_names,
    settings: SensorSettings,
    s: Scenario,
    initial_state: tuple[np.ndarray, np.ndarray],
):
    """The pelvis IMU and the invariant EKF, started at (or, by default, off) the run's initial
    state: one seeded draw from the filter's initial covariance."""
    from controllers.imu import add_pelvis_imu
    from controllers.invariant_ekf import InvariantEKF

    dt = s.time_step_s
    imu_cfg = settings.imu
    rng = np.random.default_rng(s.seed)
    bias = np.concatenate(
        [
            rng.normal(scale=imu_cfg.initial_gyro_bias_std, size=3),
            rng.normal(scale=imu_cfg.initial_accel_bias_std, size=3),
        ]
    )
    imu = add_pelvis_imu(builder, plant, imu_cfg, dt, bias)
    q0, v0 = initial_state
    R0 = StateConverter.base_rotation(q0)
    initial = (R0, R0 @ v0[:3], np.asarray(q0[:3], dtype=float))
    std = settings.initial_std
    if settings.start.perturbed:
        initial = (
            R0 @ pin.exp3(rng.normal(scale=std.orientation, size=3)),
            initial[1] + rng.normal(scale=std.velocity, size=3),
            initial[2] + rng.normal(scale=std.position, size=3),
        )
    estimator = builder.AddNamedSystem(
        "estimator",
        InvariantEKF(
            model,
            joint_names,
            settings.filter,
            dt,
            initial,
            std,
            (imu_cfg.max_rate_rad_s, imu_cfg.max_accel_m_s2),
        ),
    )
    builder.Connect(imu.imu_port, estimator.imu_port)
    return estimator, imu
