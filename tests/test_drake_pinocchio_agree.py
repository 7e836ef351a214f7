"""Drake and Pinocchio read the same URDF into the same physics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from exotools.conventions import StateConverter
from exotools.model.loaders import load_pinocchio, make_plant
from tests.conftest import random_configuration

RTOL = 1e-9


def _rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12)


@pytest.fixture(scope="module", params=["exoskeleton", "talos"])
def setup(request, drake_plant, pin_model):
    """The lumped exoskeleton, and Talos through its robot description (locked upper body)."""
    if request.param == "talos":
        urdf = request.getfixturevalue("talos").urdf
        drake_plant, pin_model = make_plant(urdf), load_pinocchio(urdf)
    conv = StateConverter(drake_plant, pin_model)
    return drake_plant, drake_plant.CreateDefaultContext(), pin_model, pin_model.createData(), conv


@pytest.mark.parametrize("seed", range(5))
def test_dynamics_agree(setup, seed):
    plant, ctx, model, data, conv = setup
    rng = np.random.default_rng(seed)
    q = random_configuration(model, rng)
    v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
    plant.SetPositions(ctx, conv.q_to_drake(q))
    plant.SetVelocities(ctx, conv.v_to_drake(q, v))
    T = conv.velocity_map(q)

    M_pin = pin.crba(model, data, q)
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    assert _rel(T.T @ plant.CalcMassMatrix(ctx) @ T, M_pin) < RTOL

    gravity_drake = -plant.CalcGravityGeneralizedForces(ctx)
    assert _rel(T.T @ gravity_drake, pin.computeGeneralizedGravity(model, data, q)) < RTOL

    # Bias (Coriolis + gravity): Drake's inverse dynamics at zero acceleration in Pinocchio's
    # coordinates, i.e. with Drake's base acceleration carrying the omega x v term.
    R = conv.base_rotation(q)
    vdot_drake = T @ a
    b = plant.GetBodyByName("pelvis").floating_velocities_start_in_v()
    vdot_drake[b + 3 : b + 6] += R @ np.cross(v[3:6], v[0:3])
    tau_drake = plant.CalcInverseDynamics(ctx, vdot_drake, MultibodyForces(plant)) + gravity_drake
    assert _rel(T.T @ tau_drake, pin.rnea(model, data, q, v, a)) < RTOL
    zero_acc = T @ np.zeros(model.nv)
    zero_acc[b + 3 : b + 6] += R @ np.cross(v[3:6], v[0:3])
    bias_drake = plant.CalcInverseDynamics(ctx, zero_acc, MultibodyForces(plant)) + gravity_drake
    assert _rel(T.T @ bias_drake, pin.nonLinearEffects(model, data, q, v)) < RTOL

    assert _rel(plant.CalcCenterOfMassPositionInWorld(ctx), pin.centerOfMass(model, data, q)) < RTOL
    assert plant.CalcTotalMass(ctx) == pytest.approx(pin.computeTotalMass(model), rel=RTOL)

    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for side in ("left", "right"):
        frame = plant.GetFrameByName(f"{side}_sole")
        J_drake = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, frame, [0, 0, 0], plant.world_frame(), plant.world_frame()
        )
        J_pin = pin.getFrameJacobian(
            model, data, model.getFrameId(f"{side}_sole"), pin.LOCAL_WORLD_ALIGNED
        )
        J_from_drake = np.vstack([J_drake[3:], J_drake[:3]]) @ T  # [w; v] -> [v; w]
        assert _rel(J_from_drake, J_pin) < RTOL
        X = plant.CalcRelativeTransform(ctx, plant.world_frame(), frame)
        np.testing.assert_allclose(
            X.GetAsMatrix4(), data.oMf[model.getFrameId(f"{side}_sole")].homogeneous, atol=1e-12
        )


def test_actuators_carry_the_effort_limits(drake_plant, pin_model):
    assert drake_plant.num_actuators() == 12
    for i in drake_plant.GetJointActuatorIndices():
        actuator = drake_plant.get_joint_actuator(i)
        jid = pin_model.getJointId(actuator.joint().name())
        assert actuator.effort_limit() == pytest.approx(
            pin_model.effortLimit[pin_model.joints[jid].idx_v]
        )


@pytest.mark.parametrize("seed", range(3))
def test_state_conversion_round_trips(setup, seed):
    plant, ctx, model, data, conv = setup
    rng = np.random.default_rng(100 + seed)
    q = random_configuration(model, rng)
    v = rng.normal(size=model.nv)
    q2, v2 = conv.x_from_drake(conv.x_to_drake(q, v))
    np.testing.assert_allclose(q2, q, atol=1e-14)
    np.testing.assert_allclose(v2, v, atol=1e-13)
    x = conv.x_to_drake(q, v)
    np.testing.assert_allclose(conv.x_to_drake(*conv.x_from_drake(x)), x, atol=1e-13)


def test_base_velocity_means_the_same_motion(setup):
    """Pinocchio's local base twist and Drake's world twist move the pelvis the same way."""
    plant, ctx, model, data, conv = setup
    rng = np.random.default_rng(7)
    q = random_configuration(model, rng)
    v = rng.normal(size=model.nv)
    plant.SetPositions(ctx, conv.q_to_drake(q))
    plant.SetVelocities(ctx, conv.v_to_drake(q, v))
    V = plant.EvalBodySpatialVelocityInWorld(ctx, plant.GetBodyByName("pelvis"))
    R = conv.base_rotation(q)
    np.testing.assert_allclose(V.translational(), R @ v[:3], atol=1e-12)
    np.testing.assert_allclose(V.rotational(), R @ v[3:6], atol=1e-12)
    dt = 1e-7
    q_next = pin.integrate(model, q, v * dt)
    qd_drake = plant.MapVelocityToQDot(ctx, conv.v_to_drake(q, v))
    q_next_drake = conv.q_to_drake(q) + qd_drake * dt
    np.testing.assert_allclose(conv.q_from_drake(q_next_drake), q_next, atol=1e-12)


def test_actuation_order(setup):
    plant, ctx, model, data, conv = setup
    u = np.arange(12.0)
    u_drake = conv.actuation_to_drake(u)
    for k, i in enumerate(plant.GetJointActuatorIndices()):
        name = plant.get_joint_actuator(i).joint().name()
        assert u_drake[k] == u[conv.joint_names.index(name)]
