"""Gait optimization: exact Jacobians, the wrench cone, and a coarse gait that really walks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.solvers import LinearConstraint

from exotools.gait.bezier import evaluate, fit
from exotools.gait.cone import cone_violation, wrench_cone_matrix
from gait_opt.initial_guess import StepOutOfReachError, initial_guess
from gait_opt.knot_functions import KnotFunctions, SoleGeometry
from gait_opt.options import gait_options, load_options
from gait_opt.transcription import ContactModel, GaitProblem
from tests.conftest import random_configuration

COARSE = {
    "transcription.knots_single_support": 4,
    "transcription.knots_double_support": 3,
    # the optional rate bands on, so that their rows are in the problem the tests differentiate
    "bezier.max_rate_gap_rad_s": 0.03,
    "bezier.max_rate_gap_at_liftoff_rad_s": 0.005,
}


@pytest.fixture(scope="module")
def soles(pin_model):
    frames = {s: pin_model.getFrameId(f"{s}_sole") for s in ("left", "right")}
    return frames


@pytest.fixture(scope="module")
def coarse_problem(pin_model, soles):
    options, _ = gait_options(load_options(overrides=COARSE))
    guess = initial_guess(pin_model, soles, 0.15, options)
    return GaitProblem(pin_model, ContactModel(soles, 0.1375, 0.0595, 0.7), options, 0.15, guess)


def test_cone_rows_agree_with_closed_form():
    """The 17 rows are the closed form's branches; the check adds Coulomb's circular cone,
    which the pyramid inscribed in it (μ/√2, what the optimizer uses) never leaves."""
    rng = np.random.default_rng(3)
    mu, X, Y = 0.7, 0.1375, 0.0595
    A = wrench_cone_matrix(mu, X, Y)
    inscribed = wrench_cone_matrix(mu / np.sqrt(2.0), X, Y)
    inside = outside = 0
    for _ in range(4000):
        w = rng.normal(size=6) * [60, 60, 400, 20, 40, 15]
        w[2] = abs(w[2])
        linear = float(np.max(A @ w))
        closed = cone_violation(w, mu, X, Y)
        coulomb = float(np.hypot(w[0], w[1]) - mu * w[2])
        # each row is one branch of the closed form: the worst row is the closed form itself,
        # unless the force lies between the pyramid's corner and the circle
        assert closed == pytest.approx(max(linear, coulomb), abs=1e-9)
        if float(np.max(inscribed @ w)) <= 0:
            assert closed <= 1e-12
        inside += closed <= 0
        outside += closed > 0
    assert inside > 100 and outside > 100  # both sides of the boundary were exercised
    corner = np.array([0.9 * mu * 400, 0.9 * mu * 400, 400.0, 0.0, 0.0, 0.0])
    assert np.max(A @ corner) <= 0 < cone_violation(corner, mu, X, Y)  # the pyramid's corner


def test_knot_function_jacobians_match_finite_differences(pin_model, soles):
    kf = KnotFunctions(pin_model, SoleGeometry(soles, 0.1375, 0.0595))
    rng = np.random.default_rng(11)
    q = random_configuration(pin_model, rng)
    v, a = rng.normal(size=18), rng.normal(size=18)
    u = rng.normal(size=12) * 50
    w = {"left": rng.normal(size=6) * 100, "right": rng.normal(size=6) * 100}
    impulse = rng.normal(size=12) * 10

    def fd_q(f):
        eps = 1e-6
        cols = []
        for i in range(pin_model.nv):
            e = np.zeros(pin_model.nv)
            e[i] = eps
            cols.append(
                (f(pin.integrate(pin_model, q, e)) - f(pin.integrate(pin_model, q, -e))) / (2 * eps)
            )
        return np.column_stack(cols)

    def fd_x(f, x):
        eps = 1e-6
        cols = []
        for i in range(len(x)):
            e = np.zeros(len(x))
            e[i] = eps
            cols.append((f(x + e) - f(x - e)) / (2 * eps))
        return np.column_stack(cols)

    def close(A, B):
        return np.max(np.abs(A - B)) <= 1e-6 * max(1.0, np.max(np.abs(B)))

    _, J = kf.dynamics(q, v, a, u, w)
    assert close(J["q"], fd_q(lambda x: kf.dynamics(x, v, a, u, w, False)[0]))
    assert close(J["v"], fd_x(lambda x: kf.dynamics(q, x, a, u, w, False)[0], v))
    assert close(J["a"], fd_x(lambda x: kf.dynamics(q, v, x, u, w, False)[0], a))
    assert close(
        J["left"], fd_x(lambda x: kf.dynamics(q, v, a, u, {**w, "left": x}, False)[0], w["left"])
    )
    stance = ("left", "right")
    _, J = kf.impact(q, v, a, impulse, stance)
    assert close(J["q"], fd_q(lambda x: kf.impact(x, v, a, impulse, stance, False)[0]))
    assert close(J["impulse"], fd_x(lambda x: kf.impact(q, v, a, x, stance, False)[0], impulse))
    assert close(kf.sole_pose(q, "left")[1]["q"], fd_q(lambda x: kf.sole_pose(x, "left", False)[0]))
    points = np.vstack([kf.soles.corners(), np.zeros(3)])
    _, J = kf.relative_sole_points(q, "left", "right", points)
    assert close(
        J["q"], fd_q(lambda x: kf.relative_sole_points(x, "left", "right", points, False)[0])
    )
    assert np.max(np.abs(J["q"][:, :6])) < 1e-9  # the base pose moves both soles alike
    assert close(kf.base_rpy(q)[1]["q"], fd_q(lambda x: kf.base_rpy(x, False)[0]))
    for name in ("sole_velocity", "sole_vertical_velocity"):
        f = getattr(kf, name)
        _, J = f(q, v, "right")
        assert close(J["q"], fd_q(lambda x, f=f: f(x, v, "right", jac=False)[0]))
        assert close(J["v"], fd_x(lambda x, f=f: f(q, x, "right", jac=False)[0], v))
    _, J = kf.sole_acceleration(q, v, a, "right")
    assert close(J["q"], fd_q(lambda x: kf.sole_acceleration(x, v, a, "right", False)[0]))
    assert close(J["v"], fd_x(lambda x: kf.sole_acceleration(q, x, a, "right", False)[0], v))
    assert close(J["a"], fd_x(lambda x: kf.sole_acceleration(q, v, x, "right", False)[0], a))


@pytest.fixture(scope="module")
def coarse_hermite_simpson(pin_model, soles):
    options, _ = gait_options(
        load_options(
            overrides={
                **COARSE,
                "transcription.method": "hermite_simpson",
                "transcription.knots_single_support": 5,
            }
        )
    )
    guess = initial_guess(pin_model, soles, 0.15, options)
    return GaitProblem(pin_model, ContactModel(soles, 0.1375, 0.0595, 0.7), options, 0.15, guess)


@pytest.mark.parametrize("problem", ["coarse_problem", "coarse_hermite_simpson"])
def test_every_program_constraint_jacobian_matches_finite_differences(request, problem):
    """Each custom constraint and cost of the transcription, as Drake sees it (AutoDiff in,
    AutoDiff out), for both transcriptions."""
    coarse_problem = request.getfixturevalue(problem)
    prog = coarse_problem.prog
    rng = np.random.default_rng(5)
    x0 = prog.initial_guess() + rng.normal(scale=1e-2, size=prog.num_vars())
    checked = set()
    for binding in prog.GetAllConstraints():
        c = binding.evaluator()
        name = c.get_description().split("[")[0]
        if not name or isinstance(c, LinearConstraint):
            continue  # Drake's own linear and bounding-box constraints
        x = x0[prog.FindDecisionVariableIndices(binding.variables())]
        analytic = ExtractGradient(c.Eval(InitializeAutoDiff(x)))
        eps = 1e-6
        numeric = np.column_stack(
            [(c.Eval(x + eps * e) - c.Eval(x - eps * e)) / (2 * eps) for e in np.eye(len(x))]
        )
        scale = max(1.0, np.max(np.abs(numeric)))
        assert np.max(np.abs(analytic - numeric)) < 1e-6 * scale, name
        # the declared sparsity pattern covers every non-zero entry
        pattern = np.zeros_like(analytic, dtype=bool)
        for i, j in c.gradient_sparsity_pattern():
            pattern[i, j] = True
        assert not np.any((np.abs(analytic) > 1e-12) & ~pattern), name
        checked.add(name)
    for binding in prog.GetAllCosts():
        c = binding.evaluator()
        name = c.get_description().split("[")[0]
        if not name:
            continue  # the quadratic slack cost
        x = x0[prog.FindDecisionVariableIndices(binding.variables())]
        analytic = ExtractGradient(c.Eval(InitializeAutoDiff(x)))
        eps = 1e-6
        numeric = np.column_stack(
            [(c.Eval(x + eps * e) - c.Eval(x - eps * e)) / (2 * eps) for e in np.eye(len(x))]
        )
        assert np.max(np.abs(analytic - numeric)) < 1e-6 * max(1.0, np.max(np.abs(numeric)))
        checked.add(name)
    assert checked >= {
        "effort",
        "dynamics",
        "sole_position",
        "sole_velocity",
        "sole_acceleration",
        "collocation_q",
        "collocation_v",
        "impact",
        "impact_speed",
        "periodicity",
        "torso",
        "soles_on_curve",
        "curve_follows_knots",
        "knot_rates_on_curve",
    }


def test_knot_angles_are_the_bezier_outputs_by_construction(coarse_problem):
    """The virtual constraints are decision variables: any solution's stored curves pass
    through its knots, so a trajectory of the program is its own Bezier curve."""
    prog = coarse_problem.prog
    names = {b.evaluator().get_description().split("[")[0] for b in prog.GetAllConstraints()}
    assert "virtual_constraint" in names
    x = prog.initial_guess()
    for binding in prog.GetAllConstraints():
        if binding.evaluator().get_description().startswith("virtual_constraint"):
            value = binding.evaluator().Eval(
                x[prog.FindDecisionVariableIndices(binding.variables())]
            )
            np.testing.assert_allclose(value, binding.evaluator().lower_bound(), atol=1e-9)
    traj = coarse_problem.trajectory(x)
    for d in traj.domains:
        tau = (d.t - d.t[0]) / d.duration
        np.testing.assert_allclose(evaluate(d.bezier, tau), d.q[:, 7:], atol=1e-9)
    # away from the guess each row is B(τ_k) α − q_joints, computed here independently
    y = x + np.random.default_rng(2).normal(scale=1e-2, size=len(x))
    traj = coarse_problem.trajectory(y)
    residuals = {}
    for binding in prog.GetAllConstraints():
        name = binding.evaluator().get_description()
        if name.startswith("virtual_constraint"):
            c = binding.evaluator()
            residuals[name] = c.Eval(y[prog.FindDecisionVariableIndices(binding.variables())])
            residuals[name] = residuals[name] - c.lower_bound()
    for d, dom in enumerate(traj.domains[: len(coarse_problem.domains)]):
        tau = (dom.t - dom.t[0]) / dom.duration
        gap = evaluate(dom.bezier, tau) - dom.q[:, 7:]
        for k in range(len(tau)):
            np.testing.assert_allclose(residuals[f"virtual_constraint[{d},{k}]"], gap[k], atol=1e-9)


def _pulling_impact(model, soles, trailing_fz: float):
    """A hand-made two-knot impact: standing in double support, the robot comes to rest
    (v⁺ = 0) from the v⁻ that impulses Λ (landing sole pushing, trailing sole's normal
    impulse `trailing_fz`) explain."""
    from exotools.model.standing import standing_configuration

    q = standing_configuration(model)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = np.vstack(
        [pin.getFrameJacobian(model, data, soles[s], pin.LOCAL) for s in ("left", "right")]
    )
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    landing = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0])  # the left sole lands
    trailing = np.array([0.0, 0.0, trailing_fz, 0.0, 0.0, 0.0])
    lam = np.concatenate([landing, trailing])
    v_minus = -np.linalg.solve(M, J.T @ lam)
    return q, v_minus, np.zeros(model.nv), lam


@pytest.mark.parametrize(("trailing_fz", "rejected"), [(-12.0, True), (8.0, False)])
def test_impulse_cone_rejects_a_pulling_impact(
    pin_model, soles, coarse_problem, spec, trailing_fz, rejected
):
    """Both the program's impulse-cone rows and the library checker reject a trailing sole
    that the ground would have to pull; a pushing one passes both."""
    from exotools.gait.check import GaitCheck, LibraryChecker
    from exotools.model.selection import exoskeleton
    from gait_opt.library_build import new_library

    q, v_minus, v_plus, lam = _pulling_impact(pin_model, soles, trailing_fz)
    # the knot pair is a real impact: M (v⁺ − v⁻) = J_cᵀ Λ
    kf = coarse_problem.kf
    r, _ = kf.impact(q, v_minus, v_plus, lam, ("left", "right"), jac=False)
    assert np.max(np.abs(r)) < 1e-9
    cone = coarse_problem.cone()
    program_rejects = any(np.max(cone @ lam[6 * i : 6 * i + 6]) > 1e-9 for i in range(2))
    assert program_rejects == rejected
    checker = LibraryChecker(new_library(exoskeleton(spec), load_options()))
    report = GaitCheck(0.0)
    checker._check_impact(report, q, v_minus, v_plus, ("left", "right"))
    assert report.worst["impact_map"] < 1e-9
    assert ("impulse_cone" in report.failures) == rejected


def test_bezier_that_leaves_the_knots_between_them_fails_the_check(library):
    """A curve through every knot that bulges between them passes the knot check and fails
    the between-knot check."""
    import copy

    from exotools.gait.check import LibraryChecker

    gait = copy.deepcopy(library.gaits[0])  # the library fixture is shared
    checker = LibraryChecker(library)
    assert checker.check(gait).ok
    dom = gait.domains[0]
    tau = (np.asarray(dom.knots["t"]) - dom.knots["t"][0]) / dom.duration
    degree = len(tau) + dom.bezier.shape[1] - 1
    dense = np.linspace(0.0, 1.0, 60)
    bump = np.prod(dense[:, None] - tau[None, :], axis=1)  # zero at every knot
    bump *= 0.05 / np.max(np.abs(bump))  # 0.05 rad at its largest
    target = evaluate(dom.bezier, dense)
    target[:, 2] += bump  # the left hip sagittal joint
    coeffs, _ = fit(dense, target, degree)
    dom.bezier = coeffs
    report = checker.check(gait)
    assert report.worst["bezier_fit"] < 1e-6
    # only checks between the knots fail (the bulge may also lower the swing sole there)
    assert "bezier_between" in report.failures
    assert set(report.failures) <= {"bezier_between", "swing_above_ground_between", "sole_gap"}


def test_bezier_fit_keeps_the_ends_and_reports_its_error():
    tau = np.linspace(0, 1, 9)
    values = np.column_stack([np.sin(2 * tau), tau**3 - tau])
    coeffs, error = fit(tau, values, degree=6)
    np.testing.assert_allclose(evaluate(coeffs, [0.0, 1.0]), values[[0, -1]], atol=1e-14)
    assert error == pytest.approx(np.max(np.abs(evaluate(coeffs, tau) - values)))
    assert error < 1e-4
    few = np.linspace(0, 1, 4)
    exact, err = fit(few, np.column_stack([np.sin(2 * few), few]), degree=6)  # fewer knots
    assert exact.shape[1] == 4 and err < 1e-12


def test_hermite_simpson_needs_odd_knot_counts(pin_model, soles):
    from exotools.errors import ExotoolsError

    options, _ = gait_options(load_options(overrides={"transcription.method": "hermite_simpson"}))
    guess = initial_guess(pin_model, soles, 0.15, options)
    with pytest.raises(ExotoolsError, match="odd number of knots"):
        GaitProblem(pin_model, ContactModel(soles, 0.1375, 0.0595, 0.7), options, 0.15, guess)


def test_unreachable_speed_is_reported_not_guessed(pin_model, soles):
    with pytest.raises(StepOutOfReachError, match="shortest allowed step time"):
        initial_guess(pin_model, soles, 2.0, gait_options(load_options())[0])


def test_mirror_is_an_automorphism_and_detects_an_asymmetric_model(pin_model, soles):
    """The half-cycle transcription rests on two facts: the mirror commutes with the manifold's
    integration, and the model really is its own mirror image (a heavier left thigh is not)."""
    from gait_opt.mirror import Mirror

    mirror = Mirror(pin_model)
    rng = np.random.default_rng(4)
    q = random_configuration(pin_model, rng)
    e = rng.normal(size=pin_model.nv) * 0.3
    image = mirror.configuration(pin.integrate(pin_model, q, e))
    np.testing.assert_allclose(
        pin.difference(
            pin_model, image, pin.integrate(pin_model, mirror.configuration(q), mirror.tangent(e))
        ),
        0.0,
        atol=1e-12,
    )
    np.testing.assert_array_equal(mirror.configuration(mirror.configuration(q)), q)
    assert mirror.holds(soles, rng)
    heavier = pin.Model(pin_model)
    thigh = heavier.getJointId("left_hip_sagittal")
    inertia = heavier.inertias[thigh]
    heavier.inertias[thigh] = pin.Inertia(inertia.mass + 1.0, inertia.lever, inertia.inertia)
    assert not Mirror(heavier).holds(soles, rng)


def test_the_effort_reserve_bounds_every_knot_torque(pin_model, soles):
    """With `[effort]` reserves, every knot's torque variable is bounded at (1 - reserve) of its
    joint's limit, per joint role; a joint outside the six roles is refused by name."""
    reserve = {"ankle_frontal": 0.75, "knee": 0.25}
    options, _ = gait_options(
        load_options(overrides={**COARSE, **{f"effort.{k}": v for k, v in reserve.items()}})
    )
    guess = initial_guess(pin_model, soles, 0.15, options)
    problem = GaitProblem(pin_model, ContactModel(soles, 0.1375, 0.0595, 0.7), options, 0.15, guess)
    names = list(pin_model.names[2:])
    share = np.array([1.0 - reserve.get(n.split("_", 1)[1], 0.0) for n in names])
    expected = pin_model.effortLimit[6:] * share / problem.u_scale
    knot = next(iter(problem.layout.all_knots()))
    bounds = [
        b.evaluator()
        for b in problem.prog.bounding_box_constraints()
        if {problem.prog.FindDecisionVariableIndex(v) for v in b.variables()}
        == {problem.prog.FindDecisionVariableIndex(v) for v in knot.u}
    ]
    assert len(bounds) == 1
    np.testing.assert_allclose(bounds[0].upper_bound(), expected)
    np.testing.assert_allclose(bounds[0].lower_bound(), -expected)
