"""Gait optimization performance: the dynamics constraint per knot, and whole solves.

    .venv/bin/python benchmarks/gait_solve.py [--quick]

Prints, measured in this run:
- dynamics constraint value + Jacobian at one knot: exotools' Pinocchio path (with the Python
  wrapping that Drake's MathematicalProgram sees) vs Drake MultibodyPlant<AutoDiffXd>;
- one four-domain gait from the default guess (cold) and from a neighbour (warm), with IPOPT;
- the same cold problem with SNOPT, per major iteration (capped).
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, InitializeAutoDiff
from pydrake.multibody.tree import MultibodyForces_

from exotools.conventions import StateConverter
from exotools.model.loaders import load_pinocchio, make_plant
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from exotools.model.urdf import build_urdf
from gait_opt.build import solve_gait, trajectory_of
from gait_opt.library_build import new_library
from gait_opt.options import load_options


def timeit(fn, repeat: int) -> float:
    """Median seconds per call."""
    samples = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return float(np.median(samples))


def dynamics_per_knot(repeat: int) -> None:
    from gait_opt.initial_guess import initial_guess
    from gait_opt.transcription import ContactModel, GaitProblem

    urdf = build_urdf(nominal_spec(), mannequin=False)
    model = load_pinocchio(urdf)
    frames = {s: model.getFrameId(f"{s}_sole") for s in ("left", "right")}
    options = load_options()
    problem = GaitProblem(
        model,
        ContactModel(frames, 0.1375, 0.0595, 0.7),
        options,
        0.15,
        initial_guess(model, frames, 0.15, options),
    )
    prog = problem.prog
    x0 = prog.initial_guess()
    binding = next(
        b for b in prog.GetAllConstraints() if b.evaluator().get_description() == "dynamics[1,1]"
    )
    xb = x0[prog.FindDecisionVariableIndices(binding.variables())]
    xad = InitializeAutoDiff(xb)
    ours = timeit(lambda: binding.evaluator().Eval(xad), repeat)
    knot = problem.knots[1][1]
    q, _ = problem.config(knot.config, np.zeros(model.nv))
    v = x0[prog.FindDecisionVariableIndices(problem.v[knot.velocity])]
    a = x0[prog.FindDecisionVariableIndices(knot.a)]
    raw = timeit(
        lambda: problem.kf.dynamics(
            q, v, a, np.zeros(12), {"left": np.zeros(6), "right": np.zeros(6)}
        ),
        repeat,
    )

    plant = make_plant(urdf).ToAutoDiffXd()
    conv = StateConverter(make_plant(urdf), model)
    ctx = plant.CreateDefaultContext()
    n = model.nq + 2 * model.nv
    x = np.concatenate([conv.q_to_drake(q), conv.v_to_drake(q, v), a])
    ad = InitializeAutoDiff(x).ravel()

    def drake_autodiff():
        plant.SetPositions(ctx, ad[: model.nq])
        plant.SetVelocities(ctx, ad[model.nq : model.nq + model.nv])
        plant.CalcInverseDynamics(
            ctx, ad[model.nq + model.nv : n], MultibodyForces_[AutoDiffXd](plant)
        )

    drake = timeit(drake_autodiff, max(5, repeat // 10))
    print("dynamics constraint, one knot, value + Jacobian:")
    print(f"  Pinocchio derivatives alone        {raw * 1e6:8.1f} us")
    print(f"  exotools constraint as Drake calls {ours * 1e6:8.1f} us   (target <= 100 us)")
    print(
        f"  Drake MultibodyPlant<AutoDiffXd>   {drake * 1e6:8.1f} us   ({drake / ours:.1f}x slower)"
    )


def solves(quick: bool) -> None:
    options = load_options()
    if quick:
        options["transcription"].update(knots_single_support=5, knots_double_support=3)
    library = new_library(exoskeleton(nominal_spec()), options)
    model = load_pinocchio(library.model["urdf"])
    cold = solve_gait(library, model, options, 0.15)
    print(f"cold gait (IPOPT):  {cold.line()}")
    print(
        f"  {cold.report.time_s / max(cold.report.iterations, 1) * 1e3:.0f} ms per iteration"
        "  (target <= 10 s per gait)"
    )
    if cold.gait is None:
        return
    warm = solve_gait(library, model, options, 0.175, trajectory_of(cold.gait, 0.175))
    print(f"warm neighbour:     {warm.line()}  (target <= 3 s)")
    snopt = copy.deepcopy(options)
    snopt["solver"].update(name="snopt", max_iterations=20 if quick else 40)
    s = solve_gait(library, model, snopt, 0.15)
    its = snopt["solver"]["max_iterations"]
    print(
        f"SNOPT, {its} major iterations cap: {s.wall_time_s:.1f} s -> "
        f"{s.wall_time_s / its * 1e3:.0f} ms per major iteration"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="coarse problem, fewer repeats")
    args = parser.parse_args()
    dynamics_per_knot(200 if args.quick else 1000)
    solves(args.quick)


if __name__ == "__main__":
    main()
