"""The joint servo as the simulation builds it: Drake's PD-controlled actuators under SAP."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from exotools.simulation.diagram import _set_servo_gains

MASS, LENGTH, GRAVITY = 5.0, 0.4, 9.81
PENDULUM = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="{l} 0 0"/>
      <mass value="{m}"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
  <joint name="world_weld" type="fixed"><parent link="world"/><child link="base"/></joint>
  <joint name="left_knee" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3.2" upper="3.2" effort="{effort}" velocity="10"/>
  </joint>
  <transmission type="SimpleTransmission" name="left_knee_tr">
    <actuator name="left_knee_motor"/>
    <joint name="left_knee"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
"""


def _hold_horizontal(kp: float, kd: float, effort: float, seconds: float = 2.0) -> float:
    """A point mass on a horizontal arm, its servo holding q_d = 0 against gravity; final q."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder
    )
    (instance,) = Parser(plant).AddModelsFromString(
        PENDULUM.format(l=LENGTH, m=MASS, effort=effort), "urdf"
    )
    _set_servo_gains(plant, {"pd": {"kp": {"knee": kp}, "kd": {"knee": kd}}})
    plant.Finalize()
    desired = builder.AddSystem(ConstantVectorSource(np.zeros(2)))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(instance))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(1)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(seconds)
    context = plant.GetMyContextFromRoot(simulator.get_context())
    return float(plant.GetPositions(context)[0])


@pytest.mark.parametrize("kp", [2500.0, 10000.0])
def test_servo_holds_a_load_with_the_stiffness_it_was_given(kp):
    """Steady state of K_p (q_d − q) = m g l cos q: the sag is the load over the stiffness."""
    q = _hold_horizontal(kp, 0.05 * kp, effort=500.0)
    load = MASS * GRAVITY * LENGTH
    # about +y, a positive angle turns the arm (along +x) downward: the arm sags, q > 0
    assert q == pytest.approx(load * np.cos(q) / kp, rel=0.02)


def test_servo_saturates_at_the_effort_limit():
    """With less effort than the load needs, a stiff servo cannot hold the arm up."""
    load = MASS * GRAVITY * LENGTH
    q = _hold_horizontal(1e5, 1e3, effort=0.5 * load)
    assert q > 1.0  # fell far below the horizontal


def test_desired_state_carries_the_offset_on_its_joint_only(library):
    """The controller's desired-state port: the gait's q_d(τ) with δq added on the joint it
    names (here the right hip sagittal) and no other, q̇_d(τ) untouched; with the plant's
    servo its torque port carries only the feedforward."""
    from controllers.virtual_constraint import VirtualConstraintController

    names = library.joint_names
    n = len(names)
    gait = library.at(0.15)
    order = np.arange(n)[::-1]  # a non-trivial actuation order
    controller = VirtualConstraintController(
        gait,
        np.full(n, 1e4),
        np.full(n, 300.0),
        np.full(n, 500.0),
        order,
        1e-3,
        0.6,
        feedforward=False,
        joint_names=names,
        plant_servo=True,
    )
    context = controller.CreateDefaultContext()
    context.SetTime(0.3)
    offsets = np.zeros(n)
    target = names.index("right_hip_sagittal")
    offsets[target] = 0.05
    controller.joint_state_port.FixValue(context, np.zeros(2 * n))
    controller.contact_port.FixValue(context, [1.0, 0.0])
    controller.offsets_port.FixValue(context, offsets)
    controller.pelvis_orientation_port.FixValue(context, np.zeros(2))
    desired = controller.desired_state_port.Eval(context)
    q_d, qd_d = controller.desired(0, 0.3 / gait.domains[0].duration)
    q_out, qd_out = np.empty(n), np.empty(n)
    q_out[order], qd_out[order] = desired[:n], desired[n:]
    difference = q_out - q_d
    assert difference[target] == pytest.approx(0.05)
    assert np.all(np.delete(difference, target) == 0.0)
    np.testing.assert_array_equal(qd_out, qd_d)
    np.testing.assert_array_equal(controller.torque_port.Eval(context), np.zeros(n))
