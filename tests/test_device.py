"""The simulated device is physics, not labels: the drives' friction torque at a constant
speed, their reflected inertia in the mass matrix, the ground's stiffness and dissipation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import HalfSpace, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PdControllerGains, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from controllers.config import JointGains
from exotools.errors import ExotoolsError
from exotools.model.loaders import make_plant
from exotools.simulation.device import (
    add_joint_friction,
    configure_plant,
    ground_properties,
    point_frictions,
    set_sole_contact,
)
from exotools.simulation.plant_config import RIGID, PlantConfig, load_plant

ONE_JOINT = """<robot name="one">
  <link name="base"/>
  <link name="shin"><inertial><mass value="2"/><origin xyz="0 0 0"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="left_knee" type="revolute"><parent link="base"/><child link="shin"/>
    <axis xyz="0 1 0"/><limit lower="-100" upper="100" effort="1000" velocity="100"/></joint>
  <transmission type="SimpleTransmission" name="t"><joint name="left_knee"/>
    <actuator name="left_knee_motor"/></transmission>
</robot>"""


def _losses(viscous: float, coulomb: float, width: float) -> PlantConfig:
    every = lambda x: JointGains(*[x] * 6)  # noqa: E731
    return dataclasses.replace(
        RIGID,
        joints=dataclasses.replace(
            RIGID.joints,
            viscous_damping=every(viscous),
            coulomb_friction=every(coulomb),
            coulomb_velocity_rad_s=width,
        ),
    )


@pytest.mark.parametrize("speed", [0.02, 0.5, -1.5])
def test_a_joint_driven_at_constant_speed_shows_its_friction_torque(speed):
    """The servo holds q̇ = speed; at steady state its torque balances b q̇ + τ_c sat(q̇/ω_ε)."""
    config = _losses(viscous=5.0, coulomb=5.0, width=0.1)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder
    )
    from pydrake.multibody.parsing import Parser

    (instance,) = Parser(plant).AddModelsFromString(ONE_JOINT, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    plant.get_joint_actuator(plant.GetJointActuatorIndices()[0]).set_controller_gains(
        PdControllerGains(p=0.0, d=2000.0)
    )
    configure_plant(plant, config)
    plant.Finalize()
    friction = add_joint_friction(builder, plant, config)
    builder.Connect(friction, plant.get_applied_generalized_force_input_port())
    target = builder.AddSystem(ConstantVectorSource([0.0, speed]))
    builder.Connect(target.get_output_port(), plant.get_desired_state_input_port(instance))
    zero = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    rate = plant.GetVelocities(context)[0]
    torque = plant.get_net_actuation_output_port().Eval(context)[0]
    expected = 5.0 * rate + 5.0 * np.clip(rate / 0.1, -1.0, 1.0)
    assert rate == pytest.approx(speed, rel=0.05)
    assert torque == pytest.approx(expected, rel=1e-3)


def test_the_reflected_inertia_enters_the_mass_matrix(urdf):
    def mass_matrix(config: PlantConfig) -> np.ndarray:
        plant = make_plant(urdf, time_step=1e-3, configure=lambda p: configure_plant(p, config))
        return plant.CalcMassMatrix(plant.CreateDefaultContext())

    every = lambda x: JointGains(*[x] * 6)  # noqa: E731
    heavy = dataclasses.replace(
        RIGID, drives=dataclasses.replace(RIGID.drives, reflected_inertia=every(0.5))
    )
    added = mass_matrix(heavy) - mass_matrix(RIGID)
    # 0.5 kg m² on each of the 12 joints' diagonal entries, nothing on the floating base
    np.testing.assert_allclose(np.sort(np.diag(added))[-12:], 0.5, atol=1e-12)
    np.testing.assert_allclose(np.abs(added).sum(), 12 * 0.5, atol=1e-9)


def _drop(config: PlantConfig, mass: float, time_step: float, seconds: float, v0: float):
    """A ball of `mass` on the device's ground; returns the heights of its lowest point."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=time_step, discrete_contact_approximation="sap", contact_model="point"
        ),
        builder,
    )
    ball = plant.AddRigidBody("ball", SpatialInertia.SolidSphereWithMass(mass, 0.01))
    plant.RegisterCollisionGeometry(
        ball, RigidTransform(), Sphere(0.01), "ball", ground_properties(config, 0.7)
    )
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform(), HalfSpace(), "ground", ground_properties(config, 0.7)
    )
    plant.Finalize()
    set_sole_contact(plant, scene_graph, config, 0.7, seed=0)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(context, [1, 0, 0, 0, 0, 0, 0.01])
    plant.SetVelocities(context, [0, 0, 0, 0, 0, -v0])
    heights = []
    for k in range(1, int(seconds / time_step) + 1):
        simulator.AdvanceTo(k * time_step)
        heights.append(plant.GetPositions(context)[6] - 0.01)
    return np.array(heights)


def test_a_dropped_point_shows_the_grounds_stiffness_and_dissipation():
    """At rest a point sinks m g / k; landing at 0.1 m/s it sinks about v / ω_n more, and the
    damper takes the bounce out at its rate ζ ω_n (SAP's linear spring-damper)."""
    device = load_plant("device")
    k, c, m = device.contact.stiffness_n_m, device.contact.damping_n_s_m, 10.0
    heights = _drop(device, m, 1e-4, 0.3, v0=0.1)
    assert -heights[-1] == pytest.approx(m * 9.81 / k, rel=0.02)
    undamped = dataclasses.replace(
        device, contact=dataclasses.replace(device.contact, damping_n_s_m=0.0)
    )
    springy = _drop(undamped, m, 1e-4, 0.3, v0=0.1)
    # with the damper the deepest sink is shallower and the ball is still by 0.1 s
    omega, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    assert -heights.min() < -springy.min()
    assert -springy.min() == pytest.approx(m * 9.81 / k + 0.1 / omega, rel=0.15)
    late = heights[int(0.1 / 1e-4) :]
    assert np.ptp(late) < 0.05 * np.ptp(heights)
    assert np.ptp(springy[int(0.1 / 1e-4) :]) > 5 * np.ptp(late)
    assert zeta == pytest.approx(0.316, rel=0.01)  # the source's damping: a third of critical


def test_the_rigid_contact_is_drakes_default():
    """Drake's default: 5e5 N/m and 0.2 s per pair, so the point settles with a 0.2 s time
    constant: an inelastic contact that never bounces."""
    rigid = _drop(RIGID, 10.0, 1e-3, 2.0, v0=0.0)
    assert -rigid[-1] == pytest.approx(10.0 * 9.81 / 5e5, rel=0.02)
    assert -rigid[199] == pytest.approx((1 - np.exp(-1.0)) * 10.0 * 9.81 / 5e5, rel=0.1)
    assert np.all(np.diff(rigid) <= 1e-12)  # sinks monotonically


def test_each_point_draws_its_friction_from_the_seed():
    a, b = point_frictions(8, 0.7, 0.17, seed=3), point_frictions(8, 0.7, 0.17, seed=3)
    np.testing.assert_array_equal(a, b)
    assert np.all((a >= 0.7 * 0.83) & (a <= 0.7 * 1.17)) and np.ptp(a) > 0.0
    assert not np.array_equal(a, point_frictions(8, 0.7, 0.17, seed=4))
    np.testing.assert_array_equal(point_frictions(8, 0.7, 0.0, seed=3), 0.7)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"joints": {"viscous_damping": -1.0}}, "viscous_damping.hip_frontal must be >= 0"),
        ({"contact": {"stiffness_n_m": float("nan")}}, "stiffness_n_m must be finite"),
        ({"contact": {"model": "soft"}}, "contact.model must be one of"),
        ({"contact": {"friction_spread": 1.5}}, "friction_spread must be in"),
        ({"drives": {"rotor": 1.0}}, "unknown key 'drives.rotor'"),
    ],
)
def test_a_bad_plant_value_is_one_error_naming_the_key(overrides, message):
    with pytest.raises(ExotoolsError, match=message):
        load_plant("device", overrides)
