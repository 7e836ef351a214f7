"""Solve one gait and turn it into a gait-library entry; a stored gait back into a trajectory."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from exotools.constants import SIDES
from exotools.errors import ExotoolsError
from exotools.gait.check import LibraryChecker, bezier_between, tracked_rate_gaps
from exotools.gait.gait_types import Domain, Gait
from exotools.gait.library import GaitLibrary
from exotools.gait.library_file import SoleContact
from gait_opt.initial_guess import StepOutOfReachError, initial_guess
from gait_opt.knot_functions import SoleGeometry
from gait_opt.options import GaitOptions, gait_options
from gait_opt.solver import SolveReport, solve
from gait_opt.trajectory import DomainTrajectory, GaitTrajectory
from gait_opt.transcription import ContactModel, GaitProblem


@dataclass
class GaitOutcome:
    """The result of one gait solve: a library entry, or why there is none."""

    velocity: float
    status: str  # "solved", "infeasible" or "failed"
    message: str
    report: SolveReport | None
    trajectory: GaitTrajectory | None
    gait: Gait | None
    wall_time_s: float

    def line(self) -> str:
        """One status line: velocity, status, iterations, time, largest violation."""
        r = self.report
        its = r.iterations if r else 0
        viol = r.max_constraint_violation if r else float("nan")
        return (
            f"v={self.velocity:.3f} m/s  {self.status:<10s} {its:4d} it  "
            f"{self.wall_time_s:6.1f} s  max violation {viol:.1e}  {self.message}"
        )


def contact_model(model: pin.Model, contact: SoleContact) -> ContactModel:
    """The transcription's contact description from a library's `contact` record."""
    frames = {s: model.getFrameId(contact.frames[s]) for s in SIDES}
    return ContactModel(frames, contact.sole_half_length, contact.sole_half_width, contact.friction)


def to_gait(traj: GaitTrajectory, report: SolveReport) -> tuple[Gait, float]:
    """Library entry of a solved trajectory with its optimized Bezier coefficients; returns the
    largest gap between the curves and the knot trajectory at mid-intervals (rad)."""
    domains, worst = [], 0.0
    for d in traj.domains:
        worst = max(worst, bezier_between(d.bezier, d.t, d.q, d.v))
        knots = {"t": d.t, "q": d.q, "v": d.v, "a": d.a, "u": d.u, "wrench": d.wrench}
        domains.append(Domain(d.name, d.stance, d.duration, d.bezier, knots))
    gait = Gait(traj.velocity, traj.period, traj.stride / 2, report.as_dict(), domains)
    rate_gap, liftoff_jump = tracked_rate_gaps(gait)
    gait.solver |= {
        "bezier_between_rad": worst,
        "tracked_rate_gap_rad_s": rate_gap,
        "liftoff_rate_jump_rad_s": liftoff_jump,
    }
    return gait, worst


def dynamics_backend(library: GaitLibrary, model: pin.Model, options: GaitOptions):
    """The dynamics residual function the options ask for (None: Pinocchio's, the default)."""
    backend = options.dynamics.backend
    if backend == "pinocchio":
        return None
    if backend == "drake":
        from gait_opt.drake_dynamics import DrakeDynamics

        frames = library.contact.frames
        return DrakeDynamics(library.model["urdf"], model, dict(frames)).dynamics
    raise ExotoolsError(f"unknown dynamics backend {backend!r} (pinocchio or drake)")


def check_robust_model(library: GaitLibrary) -> None:
    """Refuse a robust build of any model but the default patient's exoskeleton: the variants
    are its variants, built as the simulation builds them."""
    from exotools.model.params import nominal_spec
    from exotools.model.urdf import build_urdf

    if library.model.get("urdf") != build_urdf(nominal_spec()):
        raise ExotoolsError(
            "a robust library's variants are the default patient's exoskeleton's (as "
            "`exotools simulate --pelvis-mass-delta ...` builds them): build it for that model, "
            "without --robot or patient options"
        )


def ensemble_members(
    library: GaitLibrary, model: pin.Model, contact: ContactModel, options: GaitOptions, robust
) -> list:
    """The robust library's variants (gait_opt.ensemble) of a library's `robust` options, or
    none. Variants are the default patient's, so the library must be built for it."""
    if robust is None:
        return []
    from gait_opt.ensemble import members, variant_specs

    specs = variant_specs(robust)
    check_robust_model(library)
    soles = SoleGeometry(contact.frames, contact.half_length, contact.half_width)
    return members(
        model, soles, specs, contact.friction, contact.half_length, contact.half_width,
        options.contact.zmp_margin_m,
    )  # fmt: skip


def solve_gait(
    library: GaitLibrary,
    model: pin.Model,
    options: dict,
    velocity: float,
    warm: GaitTrajectory | None = None,
) -> GaitOutcome:
    """Solve one gait at `velocity`, from `warm` (a neighbour) or the default kinematic guess,
    with `options` as a library stores them (`load_options`' tables).

    The gait is kept only if the solver converged and the physical check passes.
    """
    start = time.perf_counter()
    robust = options.get("robust")
    options, ipopt = gait_options({k: v for k, v in options.items() if k != "robust"})
    contact = contact_model(model, library.contact)
    try:
        guess = (
            warm if warm is not None else initial_guess(model, contact.frames, velocity, options)
        )
    except StepOutOfReachError as e:
        status = "infeasible" if e.shortest else "failed"
        return GaitOutcome(velocity, status, f"{e}; no gait stored", None, None, None, 0.0)
    variants = ensemble_members(library, model, contact, options, robust)
    problem = GaitProblem(
        model,
        contact,
        options,
        velocity,
        guess,
        dynamics_backend(library, model, options),
        variants,
    )
    report = solve(problem.prog, options.solver, ipopt)
    traj = problem.trajectory(report.x)
    elapsed = time.perf_counter() - start
    tolerance = 10 * options.solver.constraint_tolerance + 1e-6
    if not report.success or report.max_constraint_violation > tolerance:
        infeasible = "infeasib" in report.status.lower()
        status = "infeasible" if infeasible else "failed"
        message = f"{report.status}; no gait stored"
        return GaitOutcome(velocity, status, message, report, traj, None, elapsed)
    gait, between = to_gait(traj, report)
    if problem.ensemble is not None:
        gait.solver["robust"] = problem.ensemble.report(report.x)
    check = LibraryChecker(library).check(gait)
    if not check.ok:
        message = "solver converged but the physical check fails: " + check.line().split("  ", 1)[1]
        return GaitOutcome(velocity, "failed", message, report, traj, None, elapsed)
    message = f"cost {report.cost:.4g}, Bezier between knots {between:.1e} rad, {report.status}"
    return GaitOutcome(velocity, "solved", message, report, traj, gait, elapsed)


def trajectory_of(gait: Gait, velocity: float | None = None) -> GaitTrajectory:
    """A stored gait as a trajectory (for warm starts), optionally relabelled to `velocity`."""
    domains = [
        DomainTrajectory(
            d.name,
            d.stance,
            d.duration,
            np.asarray(d.knots["t"]),
            np.asarray(d.knots["q"]),
            np.asarray(d.knots["v"]),
            np.asarray(d.knots["a"]),
            np.asarray(d.knots["u"]),
            {s: np.asarray(w) for s, w in d.knots["wrench"].items()},
            np.asarray(d.bezier),
        )
        for d in gait.domains
    ]
    return GaitTrajectory(gait.velocity if velocity is None else velocity, domains)
