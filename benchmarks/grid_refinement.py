"""Is the default collocation grid fine enough? The 0.15 m/s gait at the default grid and at
multiples of its intervals, compared (docs/gait_optimization.md, "Grid refinement").

    .venv/bin/python benchmarks/grid_refinement.py [--velocity 0.15] [--factors 1,1.5,2]

Prints a Markdown table: knots, solver status, iterations and time, period, step length, cost,
peak torque per joint role, and the largest joint-angle difference between the two gaits along
the phase of every domain (their Bezier curves, which are the optimized trajectories).
"""

from __future__ import annotations

import argparse

import numpy as np

from exotools.constants import JOINT_ROLES as ROLES
from exotools.gait.bezier import evaluate
from exotools.model.loaders import load_pinocchio
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from gait_opt.gait_solve import GaitOutcome, solve_gait
from gait_opt.library_build import new_library
from gait_opt.options import load_options


def solve(
    velocity: float, knots_single: int, knots_double: int, method: str
) -> tuple[GaitOutcome, list]:
    """One gait on a grid; returns the outcome and the library's joint names."""
    options = load_options(
        overrides={
            "transcription.method": method,
            "transcription.knots_single_support": knots_single,
            "transcription.knots_double_support": knots_double,
        }
    )
    library = new_library(exoskeleton(nominal_spec()), options)
    outcome = solve_gait(library, load_pinocchio(library.model["urdf"]), options, velocity)
    if outcome.gait is None:
        raise SystemExit(f"{knots_single}/{knots_double} knots: {outcome.line()}")
    return outcome, library.joint_names


def peak_torques(outcome: GaitOutcome, names: list[str]) -> dict[str, float]:
    """Largest |u| over the cycle, per joint role (both legs)."""
    u = np.vstack([np.abs(d.knots["u"]) for d in outcome.gait.domains]).max(axis=0)
    return {role: max(u[i] for i, n in enumerate(names) if n.endswith(role)) for role in ROLES}


def angle_gap(a: GaitOutcome, b: GaitOutcome) -> float:
    """Largest joint-angle difference (rad) between two gaits at the same phase."""
    tau = np.linspace(0.0, 1.0, 201)
    return max(
        float(np.max(np.abs(evaluate(da.bezier, tau) - evaluate(db.bezier, tau))))
        for da, db in zip(a.gait.domains, b.gait.domains, strict=True)
    )


def main() -> None:
    """Solve every grid and print the table, each grid against the finest."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--velocity", type=float, default=0.15)
    parser.add_argument(
        "--factors",
        default="1,2",
        help="interval multipliers of the default grid, e.g. 1,1.5,2 (rounded to whole knots)",
    )
    parser.add_argument("--method", default=None, help="transcription (default: the options' own)")
    parser.add_argument(
        "--knots", default=None, help="base grid SINGLE/DOUBLE (default: the options' own)"
    )
    args = parser.parse_args()
    tr = load_options()["transcription"]
    method = args.method or tr["method"]
    ns, nd = tr["knots_single_support"], tr["knots_double_support"]
    if args.knots:
        ns, nd = (int(k) for k in args.knots.split("/"))
    factors = [float(f) for f in args.factors.split(",")]
    grids = [(round(f * (ns - 1)) + 1, round(f * (nd - 1)) + 1) for f in factors]
    runs = [solve(args.velocity, *g, method) for g in grids]
    outcomes, names = [o for o, _ in runs], runs[0][1]
    finest = outcomes[-1]
    rows = [("knots per single / double support", *(f"{g[0]} / {g[1]}" for g in grids))]
    for label, fn in (
        (
            "solver",
            lambda o: f"{o.report.status}, {o.report.iterations} it, {o.report.time_s:.1f} s",
        ),
        ("period (s)", lambda o: f"{o.gait.period:.4f}"),
        ("step length (m)", lambda o: f"{o.gait.step_length:.4f}"),
        ("cost", lambda o: f"{o.report.cost:.4f}"),
        ("largest joint-angle gap to the finest (rad)", lambda o: f"{angle_gap(o, finest):.4f}"),
    ):
        rows.append((label, *(fn(o) for o in outcomes)))
    peaks = [peak_torques(o, names) for o in outcomes]
    for role in ROLES:
        rows.append((f"peak torque {role} (N·m)", *(f"{p[role]:.1f}" for p in peaks)))
    header = " | ".join(f"{f:g}× the intervals" for f in factors)
    print(f"| {args.velocity} m/s, {method} | {header} |")
    print("|---" * (len(factors) + 1) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
