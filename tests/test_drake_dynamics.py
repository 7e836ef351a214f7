"""Drake's AutoDiff dynamics backend gives Pinocchio's residual and Jacobians."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from gait_opt.drake_dynamics import DrakeDynamics
from gait_opt.knot_functions import KnotFunctions, SoleGeometry
from tests.conftest import random_configuration

# relative to the largest entry of each Pinocchio block; both sides are exact, the observed
# mismatch is round-off (~1e-15)
RTOL = 1e-8
SOLES = {"left": "left_sole", "right": "right_sole"}
WRENCH_SCALE = np.array([100.0, 100.0, 600.0, 30.0, 30.0, 10.0])


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


@pytest.fixture(scope="module")
def backends(urdf, pin_model):
    """The Drake backend and the Pinocchio knot functions of the nominal model."""
    frames = {s: pin_model.getFrameId(f) for s, f in SOLES.items()}
    return DrakeDynamics(urdf, pin_model, SOLES), KnotFunctions(
        pin_model, SoleGeometry(frames, 0.1375, 0.0595)
    )


def _state(model, rng: np.random.Generator, sides=("left", "right")):
    q = random_configuration(model, rng)
    v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
    u = rng.normal(size=model.nv - 6) * 50
    wrenches = {s: rng.normal(size=6) * WRENCH_SCALE for s in sides}
    return q, v, a, u, wrenches


@pytest.mark.parametrize("seed", range(3))
def test_value_and_jacobians_match_pinocchio(backends, pin_model, seed):
    drake, pin_kf = backends
    q, v, a, u, wrenches = _state(pin_model, np.random.default_rng(seed))
    r_pin, J_pin = pin_kf.dynamics(q, v, a, u, wrenches)
    r, J = drake.dynamics(q, v, a, u, wrenches)
    assert r.shape == (pin_model.nv,)
    assert _rel(r, r_pin) < RTOL
    assert set(J) == set(J_pin)
    for key, block in J_pin.items():
        assert J[key].shape == block.shape, key
        assert _rel(J[key], block) < RTOL, key
    r_value, none = drake.dynamics(q, v, a, u, wrenches, jac=False)
    assert none is None
    assert _rel(r_value, r_pin) < RTOL


def test_single_support(backends, pin_model):
    """Only the wrenches given enter, and only their blocks are returned."""
    drake, pin_kf = backends
    q, v, a, u, wrenches = _state(pin_model, np.random.default_rng(5), sides=("right",))
    r_pin, J_pin = pin_kf.dynamics(q, v, a, u, wrenches)
    r, J = drake.dynamics(q, v, a, u, wrenches)
    assert set(J) == {"q", "v", "a", "u", "right"}
    assert _rel(r, r_pin) < RTOL
    for key, block in J_pin.items():
        assert _rel(J[key], block) < RTOL, key


def test_joint_damping_is_not_included(urdf, pin_model, backends):
    """Pinocchio's rnea has no joint damping; neither has the Drake residual, even if set."""
    _, pin_kf = backends
    damped = DrakeDynamics(urdf, pin_model, SOLES)
    for plant, context in ((damped.plant, damped.context), (damped.plant_ad, damped.context_ad)):
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            if joint.num_velocities() == 1:
                joint.SetDampingVector(context, [25.0])
    q, v, a, u, wrenches = _state(pin_model, np.random.default_rng(9))
    r_pin, J_pin = pin_kf.dynamics(q, v, a, u, wrenches)
    r, J = damped.dynamics(q, v, a, u, wrenches)
    assert _rel(r, r_pin) < RTOL
    assert _rel(J["v"], J_pin["v"]) < RTOL
    assert _rel(damped.dynamics(q, v, a, u, wrenches, jac=False)[0], r_pin) < RTOL
    # the damping really is set: Drake's force elements would add −25 v_j (gravity goes to the
    # body forces, not to the generalized ones)
    forces = MultibodyForces(damped.plant)
    damped.plant.CalcForceElementsContribution(damped.context, forces)
    assert np.max(np.abs(forces.generalized_forces())) > 1.0


@pytest.mark.slow
def test_drake_backend_gives_the_same_gait(spec):
    """The same coarse gait solved with either dynamics backend: same period, cost and knots
    (slow: benchmarks/gait_solve.py prints the same comparison; the per-knot values and
    Jacobians are compared above in the default run).

    Both backends are exact, so the solver takes the same path up to round-off; the tolerance
    allows for IPOPT's stopping point moving by its own tolerance.
    """
    from exotools.model.loaders import load_pinocchio
    from exotools.model.selection import exoskeleton
    from gait_opt.gait_solve import solve_gait
    from gait_opt.library_build import new_library
    from gait_opt.options import load_options

    gaits = {}
    for backend in ("pinocchio", "drake"):
        options = load_options(
            overrides={
                "transcription.knots_single_support": 5,
                "transcription.knots_double_support": 3,
                "dynamics.backend": backend,
            }
        )
        library = new_library(exoskeleton(spec), options)
        outcome = solve_gait(library, load_pinocchio(library.model["urdf"]), options, 0.15)
        assert outcome.gait is not None, outcome.line()
        gaits[backend] = outcome
    pin_gait, drake_gait = gaits["pinocchio"], gaits["drake"]
    dq = max(
        np.max(np.abs(np.asarray(a.knots["q"]) - b.knots["q"]))
        for a, b in zip(pin_gait.gait.domains, drake_gait.gait.domains, strict=True)
    )
    du = max(
        np.max(np.abs(np.asarray(a.knots["u"]) - b.knots["u"]))
        for a, b in zip(pin_gait.gait.domains, drake_gait.gait.domains, strict=True)
    )
    print(
        f"period {drake_gait.gait.period - pin_gait.gait.period:+.2e} s, "
        f"cost {drake_gait.report.cost / pin_gait.report.cost - 1:+.2e}, q {dq:.2e} rad, "
        f"u {du:.2e} N·m; "
        + str({k: (g.report.iterations, round(g.report.time_s, 1)) for k, g in gaits.items()})
    )
    assert drake_gait.gait.period == pytest.approx(pin_gait.gait.period, abs=1e-3)
    assert drake_gait.report.cost == pytest.approx(pin_gait.report.cost, rel=1e-3)
    assert dq < 5e-3
    assert du < 5.0
