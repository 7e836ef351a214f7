"""Gait optimization performance: the dynamics constraint per knot, whole solves, a library.

    .venv/bin/python benchmarks/gait_solve.py [--quick] [--no-library] [--baseline DIR]

Prints, measured in this run, each against its target (docs/gait_optimization.md, "Figures"):
- the dynamics constraint, value + Jacobian, at one knot as Drake's MathematicalProgram calls
  it (AutoDiff in, AutoDiff out), beside the floor pydrake's AutoDiff conversion sets (a
  constraint over as many variables that does no work), Pinocchio's derivatives alone, and the
  Drake MultibodyPlant<AutoDiffXd> backend;
- one gait from the default guess (cold) and from a neighbour (warm), with IPOPT;
- the 9-gait nominal library 0.05:0.25:0.025 with two jobs;
- SNOPT per major iteration on the cold problem (capped);
- two builds of the 0.15 m/s library, by `exotools gait build` and through the Python API:
  whether they share the content hash (tests/test_build_sources.py's `slow` test);
- one gait at 0.15 m/s built plain and robust (gait_opt/robust.toml: the paper's five model
  variants carried as well), alternating, with their ratio of solve time and of cost;
- one coarse gait solved with either dynamics backend, Pinocchio's and Drake's
  MultibodyPlant<AutoDiffXd>: their differences (period, cost, knots) and wall times (the
  figure of tests/test_drake_dynamics.py's `slow` whole-gait test).

With `--baseline DIR` (a checkout of an earlier commit, e.g. `git archive REV | tar -x -C DIR`)
the same run first runs that tree's own benchmark, so both sets of figures come from one run on
one machine state.
"""

from __future__ import annotations

import argparse
import copy
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.autodiffutils import ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

from exotools.constants import SIDES
from exotools.executor import ExecutorChoice
from exotools.gait.library import GaitLibrary
from exotools.model.loaders import load_pinocchio
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from exotools.model.urdf import build_urdf
from gait_opt.gait_solve import solve_gait, trajectory_of
from gait_opt.library_build import build_library, new_library, parse_velocities
from gait_opt.options import gait_options, load_options


def timeit(fn, repeat: int) -> float:
    """Median seconds per call."""
    samples = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return float(np.median(samples))


def dynamics_per_knot(repeat: int) -> None:
    """The dynamics constraint at one double-support knot, four ways."""
    from gait_opt.drake_dynamics import DrakeDynamics
    from gait_opt.initial_guess import initial_guess
    from gait_opt.transcription import ContactModel, GaitProblem

    urdf = build_urdf(nominal_spec(), mannequin=False)
    model = load_pinocchio(urdf)
    frames = {s: model.getFrameId(f"{s}_sole") for s in SIDES}
    options, _ = gait_options(load_options())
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
    xad = InitializeAutoDiff(xb).ravel()
    ours = timeit(lambda: binding.evaluator().Eval(xad), repeat)

    # the same call on a constraint of the same size that does nothing
    n, m = len(xb), binding.evaluator().num_outputs()
    empty = MathematicalProgram()
    r, J = np.zeros(m), np.zeros((m, n))

    def nothing(z):
        ExtractValue(z)
        return InitializeAutoDiff(r, J).ravel()

    floor_binding = empty.AddConstraint(nothing, r, r, empty.NewContinuousVariables(n)).evaluator()
    floor = timeit(lambda: floor_binding.Eval(xad), repeat)

    knot = problem.layout.knots[1][1]
    q, _ = problem.layout.config(knot.config, np.zeros(model.nv))
    v = x0[prog.FindDecisionVariableIndices(problem.layout.v[knot.velocity])]
    a = x0[prog.FindDecisionVariableIndices(knot.a)]
    wrenches = {"left": np.zeros(6), "right": np.zeros(6)}
    raw = timeit(lambda: problem.kf.dynamics(q, v, a, np.zeros(12), wrenches), repeat)
    drake = DrakeDynamics(urdf, model, {"left": "left_sole", "right": "right_sole"})
    drake_time = timeit(
        lambda: drake.dynamics(q, v, a, np.zeros(12), wrenches), max(5, repeat // 10)
    )
    print(f"dynamics constraint, one knot ({n} variables), value + Jacobian:")
    print(f"  Pinocchio derivatives alone              {raw * 1e6:8.1f} us")
    print(f"  exotools constraint as Drake calls it    {ours * 1e6:8.1f} us   (target <= 30 us)")
    print(
        f"  pydrake AutoDiff conversion floor        {floor * 1e6:8.1f} us   (a no-op constraint)"
    )
    print(
        f"  Drake MultibodyPlant<AutoDiffXd> backend {drake_time * 1e6:8.1f} us   "
        f"({drake_time / raw:.0f}x Pinocchio)"
    )


def solves(quick: bool) -> None:
    """Cold and warm single gaits, and SNOPT per major iteration."""
    options = load_options()
    if quick:
        options["transcription"].update(knots_single_support=5, knots_double_support=3)
    library = new_library(exoskeleton(nominal_spec()), options)
    model = load_pinocchio(library.model["urdf"])
    cold = solve_gait(library, model, options, 0.15)
    print(f"cold gait (IPOPT):  {cold.line()}  (target <= 8 s)")
    print(f"  {cold.report.time_s / max(cold.report.iterations, 1) * 1e3:.0f} ms per iteration")
    if cold.gait is None:
        return
    warm = solve_gait(library, model, options, 0.175, cold.trajectory)
    print(f"warm neighbour:     {warm.line()}  (target <= 3 s)")
    stored = solve_gait(library, model, options, 0.175, trajectory_of(cold.gait, 0.175))
    print(f"  from the stored gait (no impulses carried): {stored.line()}")
    snopt = copy.deepcopy(options)
    snopt["solver"].update(name="snopt", max_iterations=20 if quick else 40)
    s = solve_gait(library, model, snopt, 0.15)
    its = snopt["solver"]["max_iterations"]
    print(
        f"SNOPT, {its} major iterations cap: {s.wall_time_s:.1f} s -> "
        f"{s.wall_time_s / its * 1e3:.0f} ms per major iteration"
    )


def robust_against_nominal(quick: bool, pairs: int = 2) -> None:
    """The robust gait's price: the same 0.15 m/s gait solved plain and with the ensemble of
    gait_opt/robust.toml, alternating (`pairs` of each) so that a drift of the machine falls on
    both; the ratio of the medians of wall time, and the costs."""
    from gait_opt.ensemble import ROBUST_FILE, load_robust

    options = load_options()
    if quick:
        options["transcription"].update(knots_single_support=6, knots_double_support=4)
    robust = {**options, "robust": load_robust(ROBUST_FILE)}
    times = {"plain": [], "robust": []}
    outcome = {}
    for _ in range(pairs):
        for name, opts in (("plain", options), ("robust", robust)):
            library = new_library(exoskeleton(nominal_spec()), opts)
            model = load_pinocchio(library.model["urdf"])
            outcome[name] = solve_gait(library, model, opts, 0.15)
            times[name].append(outcome[name].wall_time_s)
    plain, rob = (float(np.median(times[k])) for k in ("plain", "robust"))
    print(f"plain gait:  {outcome['plain'].line()}")
    print(f"robust gait: {outcome['robust'].line()}")
    costs = [outcome[k].report.cost for k in ("plain", "robust")]
    print(
        f"robust / plain: wall time {rob / plain:.2f}x (medians {rob:.1f} and {plain:.1f} s over "
        f"{pairs} each), cost {costs[1]:.4f} against {costs[0]:.4f} (+{costs[1] / costs[0] - 1:.1%})"
    )


def backends_agree() -> None:
    """The same coarse gait with either dynamics backend: both are exact, so IPOPT takes the
    same path up to round-off (what tests/test_drake_dynamics.py's slow test asserts)."""
    outcomes = {}
    for backend in ("pinocchio", "drake"):
        options = load_options(
            overrides={
                "transcription.knots_single_support": 5,
                "transcription.knots_double_support": 3,
                "dynamics.backend": backend,
            }
        )
        library = new_library(exoskeleton(nominal_spec()), options)
        outcomes[backend] = solve_gait(
            library, load_pinocchio(library.model["urdf"]), options, 0.15
        )
    pin_run, drake_run = outcomes["pinocchio"], outcomes["drake"]
    print("coarse gait (5 + 3 knots), either dynamics backend:")
    for name, run in outcomes.items():
        print(f"  {name:9s} {run.line()}")
    if pin_run.gait is None or drake_run.gait is None:
        return
    pairs = list(zip(pin_run.gait.domains, drake_run.gait.domains, strict=True))
    dq = max(np.max(np.abs(np.asarray(a.knots["q"]) - b.knots["q"])) for a, b in pairs)
    du = max(np.max(np.abs(np.asarray(a.knots["u"]) - b.knots["u"])) for a, b in pairs)
    print(
        f"  Drake - Pinocchio: period {drake_run.gait.period - pin_run.gait.period:+.1e} s "
        f"(test: |.| <= 1e-3), cost {drake_run.report.cost / pin_run.report.cost - 1:+.1e} "
        f"(<= 1e-3), q {dq:.1e} rad (< 5e-3), u {du:.1e} N·m (< 5); wall time "
        f"{drake_run.wall_time_s / pin_run.wall_time_s:.1f}x Pinocchio's"
    )


def two_builds() -> None:
    """The 0.15 m/s library built twice, by the command line and through the API: the same
    content hash, different files (the solver's wall times)."""
    with tempfile.TemporaryDirectory() as tmp:
        cli, api = Path(tmp) / "cli.json", Path(tmp) / "api.json"
        command = [sys.executable, "-m", "exotools.cli.main", "gait", "build"]
        subprocess.run([*command, "--velocities", "0.15", "-o", str(cli)], check=True,
                       capture_output=True)  # fmt: skip
        build_library(new_library(exoskeleton(nominal_spec()), load_options()), [0.15], api)
        a, b = GaitLibrary.load(cli), GaitLibrary.load(api)
        same = a.content_sha256() == b.content_sha256()
        print(
            f"two builds of 0.15 m/s (command line, API): content hash "
            f"{a.content_sha256()[:12]} and {b.content_sha256()[:12]}: "
            f"{'the same' if same else 'DIFFERENT'}; files "
            f"{'differ' if cli.read_bytes() != api.read_bytes() else 'identical'}"
        )


def library_build() -> None:
    """The 9-gait nominal library with two jobs, timed end to end."""
    library = new_library(exoskeleton(nominal_spec()), load_options())
    velocities = parse_velocities("0.05:0.25:0.025")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        results = build_library(
            library, velocities, Path(tmp) / "library.json", ExecutorChoice(jobs=2)
        )
        elapsed = time.perf_counter() - start
    solved = sum(r["status"] == "solved" for r in results)
    print(
        f"library 0.05:0.25:0.025, 2 jobs: {solved}/{len(velocities)} solved in {elapsed:.1f} s"
        "  (target <= 40 s)"
    )
    for r in results:
        print(f"  {r['line']}")


def main() -> None:
    """Run the measurements."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="coarse problem, fewer repeats")
    parser.add_argument("--no-library", action="store_true", help="skip the 9-gait library")
    parser.add_argument("--baseline", help="an earlier tree whose own benchmark runs first")
    args = parser.parse_args()
    if args.baseline:
        flags = [f for f in ("--quick", "--no-library") if getattr(args, f[2:].replace("-", "_"))]
        print(f"=== baseline: {args.baseline} ===", flush=True)
        subprocess.run(
            [sys.executable, "benchmarks/gait_solve.py", *flags],
            cwd=args.baseline,
            env={**os.environ, "PYTHONPATH": str(Path(args.baseline).resolve())},
            check=False,
        )
        print("=== this tree ===", flush=True)
    dynamics_per_knot(200 if args.quick else 1000)
    solves(args.quick)
    robust_against_nominal(args.quick)
    backends_agree()
    two_builds()
    if not args.no_library:
        library_build()


if __name__ == "__main__":
    main()
