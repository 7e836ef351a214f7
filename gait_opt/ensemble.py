"""Gaits that stay feasible for several models at once: the robust library's ensemble.

One motion (configurations, velocities, accelerations, durations and Bezier curves) is shared by
the nominal model and each variant. At every knot each variant has its own joint torques and
stance wrenches, bound by its own dynamics along that motion, its drives' limits (less the
options' reserve) and its wrench cone (less its centre-of-pressure margin); a lifting sole's
wrench ends at zero for every variant, as for the nominal model. In single support with a flat
sole the motion fixes a variant's torques and wrench (18 equations, 18 unknowns): for it the
constraints are a feasibility condition on the shared motion, not new freedom. In double
support the split between the soles is free per variant. The impact map stays the nominal
model's: the variants have no impulses of their own.

The formulation follows the ensemble idea of Mordatch, Lowrey and Todorov, "Ensemble-CIO"
(IROS 2015): one trajectory optimized against several models at once. There the ensemble is
averaged in the cost; here each member is a hard constraint, so the motion is feasible for
every one of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from exotools.constants import GRAVITY
from exotools.errors import ExotoolsError
from exotools.gait.cone import wrench_cone_matrix
from exotools.model.variants import (
    VariantSpec,
    check_same_kinematics,
    variant_model,
    variant_specs,
)
from exotools.typed_config import require
from gait_opt import constraints as cf
from gait_opt.hybrid import transition
from gait_opt.knot_functions import KnotFunctions, SoleGeometry

#: a wrench carrying less than this share of its model's weight has no centre of pressure
#: worth reporting (a sole loading or unloading)
LOADED_SHARE = 0.05


@dataclass
class Member:
    """One variant in a problem: its Pinocchio model and data, its weight, its cone."""

    spec: VariantSpec
    model: pin.Model
    functions: KnotFunctions
    weight: float
    cone: np.ndarray


#: the paper's model variants (section IV-B), the default of `gait build --robust`
ROBUST_FILE = Path(__file__).with_name("robust.toml")


def load_robust(path: str | Path) -> dict:
    """The `[robust]` table of a TOML file, checked (:func:`variant_specs`), as a library's
    options record it."""
    from exotools.typed_config import read_toml

    table = read_toml(path, "robust variants file")
    try:
        require(set(table) == {"robust"}, "the file must hold one table, [robust]")
        variant_specs(table["robust"])
    except ExotoolsError as e:
        raise ExotoolsError(f"robust variants file {str(path)!r}: {e}") from None
    return table["robust"]


def members(
    nominal: pin.Model, soles: SoleGeometry, specs: list[VariantSpec], friction: float,
    half_length: float, half_width: float, zmp_margin_m: float,
) -> list[Member]:  # fmt: skip
    """Each variant's model, checked against the nominal one, with its wrench cone."""
    found = []
    for spec in specs:
        model = variant_model(spec)
        check_same_kinematics(nominal, model, spec.name)
        margin = zmp_margin_m if spec.zmp_margin_m is None else spec.zmp_margin_m
        cone = wrench_cone_matrix(
            friction / np.sqrt(2.0), half_length - margin, half_width - margin
        )
        weight = sum(i.mass for i in model.inertias) * GRAVITY
        found.append(Member(spec, model, KnotFunctions(model, soles), weight, cone))
    return found


class Ensemble:
    """The variants' variables and constraints on one GaitProblem (see the module docstring)."""

    def __init__(self, problem, variants: list[Member]):
        """Declare each variant's torques and wrenches at every knot, with its dynamics, limits,
        cone and lift-off constraints, and their initial guess from the problem's."""
        self.problem, self.members = problem, variants
        prog, layout = problem.prog, problem.layout
        self.u: list[dict] = []  # per member: (domain, k) -> torque variables
        self.w: list[dict] = []  # per member: (domain, k, side) -> wrench variables
        for m, member in enumerate(variants):
            effort = (
                member.model.effortLimit[6:] * (1.0 - problem.effort_reserve()) / problem.u_scale
            )
            below = np.full(len(member.cone), -np.inf)
            us, ws = {}, {}
            for knot in layout.all_knots():
                at = (knot.domain, knot.k)
                us[at] = prog.NewContinuousVariables(problem.nu, f"u_{m}_{knot.domain}_{knot.k}")
                prog.AddBoundingBoxConstraint(-effort, effort, us[at])
                for side in knot.w:
                    w = prog.NewContinuousVariables(6, f"w{side[0]}_{m}_{knot.domain}_{knot.k}")
                    ws[(*at, side)] = w
                    prog.AddLinearConstraint(member.cone, below, np.zeros(len(member.cone)), w)
                fn = cf.Dynamics(
                    layout.charts[knot.config],
                    member.functions.dynamics,
                    list(knot.w),
                    member.weight,
                    problem.u_scale,
                )
                blocks = [layout.dq[knot.config], layout.v[knot.velocity], knot.a, us[at]]
                blocks += [ws[(*at, side)] for side in knot.w]
                problem.bind_equal(
                    fn, problem.nv, blocks, f"{member.spec.name}:{knot.domain},{knot.k}"
                )
            for d in range(len(problem.domains)):
                kind, side = transition(d)
                if kind == "liftoff":
                    last = layout.knots[d][-1]
                    prog.AddBoundingBoxConstraint(0.0, 0.0, ws[(d, last.k, side)])
            self.u.append(us)
            self.w.append(ws)
        self._set_initial_guess()

    def _set_initial_guess(self) -> None:
        """Each variant starts from the nominal guess's torques, and its wrenches scaled to its
        own weight (wrench variables are in units of each model's weight)."""
        prog, layout = self.problem.prog, self.problem.layout
        for us, ws in zip(self.u, self.w, strict=True):
            for knot in layout.all_knots():
                at = (knot.domain, knot.k)
                prog.SetInitialGuess(us[at], prog.GetInitialGuess(knot.u))
                for side, w in knot.w.items():
                    prog.SetInitialGuess(ws[(*at, side)], prog.GetInitialGuess(w))

    def report(self, x: np.ndarray) -> dict:
        """Per variant at the solution: the largest share of a drive's limit its torques use,
        and the centre of pressure's least distance to its sole's edge (m) over the wrenches
        carrying at least LOADED_SHARE of its weight."""
        problem, prog = self.problem, self.problem.prog
        X, Y = problem.contact.half_length, problem.contact.half_width

        def val(var):
            return np.asarray(x)[prog.FindDecisionVariableIndices(var)]

        out = {}
        for member, us, ws in zip(self.members, self.u, self.w, strict=True):
            limit = member.model.effortLimit[6:] / problem.u_scale
            shares = [np.max(np.abs(val(u)) / limit) for u in us.values()]
            edge = []
            for w in ws.values():
                fx, fy, fz, tx, ty, tz = val(w)  # in units of its weight
                if fz >= LOADED_SHARE:
                    edge.append(min(X - abs(ty / fz), Y - abs(tx / fz)))
            margin = member.spec.zmp_margin_m
            out[member.spec.name] = {
                "peak_effort_share": float(max(shares)),
                "cop_to_edge_m": float(min(edge)),
                "zmp_margin_m": problem.options.contact.zmp_margin_m if margin is None else margin,
            }
        return out
