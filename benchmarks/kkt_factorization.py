"""What one IPOPT iteration of the gait problem costs in its linear algebra, against the same
KKT pattern factorized by SciPy's SuperLU, measured in one run on this machine.

    .venv/bin/python benchmarks/kkt_factorization.py [--iterations 25]

Builds the default 0.15 m/s problem from its cold guess (what `exotools gait build` solves) and
prints:

- its size: variables, constraint rows, the Jacobian's non-zeros (from each binding's declared
  sparsity, as Drake hands them to IPOPT), its densest rows and columns;
- the KKT pattern [[D, Jᵀ], [J, −εI]] (D diagonal: Drake's IPOPT has a limited-memory Hessian,
  whose low-rank part IPOPT keeps out of the factorization) with random values, factorized by
  SuperLU (a general LU, minimum-degree ordering on Aᵀ + A): the non-zeros of L + U, the
  multiply-adds of the elimination and the time, the minimum of 5;
- IPOPT (SPRAL) on the same problem for `--iterations` iterations with its timing statistics:
  the factorization time per iteration, and its ratio to SuperLU's.

The KKT system IPOPT factorizes also holds the inequalities' slacks (a diagonal block), which
this pattern leaves out; SuperLU does more work than an LDLᵀ factorization needs. Both favour
SPRAL in the ratio.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import IpoptSolver, SolverOptions
from scipy.sparse.linalg import splu

from exotools.model.loaders import load_pinocchio
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from gait_opt.gait_solve import contact_model, dynamics_backend
from gait_opt.initial_guess import initial_guess
from gait_opt.library_build import new_library
from gait_opt.options import gait_options, load_options
from gait_opt.transcription import GaitProblem

VELOCITY = 0.15


def gait_problem() -> tuple[GaitProblem, dict]:
    """The default problem at VELOCITY from its cold guess, and IPOPT's own options."""
    raw = load_options()
    library = new_library(exoskeleton(nominal_spec()), raw)
    model = load_pinocchio(library.model["urdf"])
    options, ipopt = gait_options(raw)
    contact = contact_model(model, library.contact)
    guess = initial_guess(model, contact.frames, VELOCITY, options)
    backend = dynamics_backend(library, model, options)
    return GaitProblem(model, contact, options, VELOCITY, guess, backend), ipopt


def jacobian_pattern(prog) -> sp.csr_matrix:
    """The constraint Jacobian's structural non-zeros as IPOPT gets them (bounds excluded)."""
    rows, cols, row = [], [], 0
    for binding in prog.GetAllConstraints():
        c = binding.evaluator()
        if type(c).__name__ == "BoundingBoxConstraint":
            continue
        index = np.asarray(prog.FindDecisionVariableIndices(binding.variables()))
        if hasattr(c, "GetDenseA"):
            r, k = np.nonzero(c.GetDenseA())
        elif c.gradient_sparsity_pattern() is not None:
            r, k = np.array(c.gradient_sparsity_pattern(), dtype=int).reshape(-1, 2).T
        else:
            r, k = np.divmod(np.arange(c.num_outputs() * len(index)), len(index))
        rows += (row + r).tolist()
        cols += index[k].tolist()
        row += c.num_outputs()
    ones = np.ones(len(rows))
    J = sp.coo_matrix((ones, (rows, cols)), shape=(row, prog.num_vars())).tocsr()
    J.data[:] = 1.0
    return J


def superlu(J: sp.csr_matrix, repeat: int = 5) -> tuple[int, float, float]:
    """(non-zeros of L + U, multiply-adds, seconds) of the KKT pattern with random values."""
    rng = np.random.default_rng(0)
    values = J.copy()
    values.data = rng.uniform(0.5, 1.5, values.nnz)
    n, m = J.shape[1], J.shape[0]
    K = sp.bmat([[10.0 * sp.identity(n), values.T], [values, -1e-3 * sp.identity(m)]]).tocsc()
    options = {"SymmetricMode": True}
    seconds = []
    for _ in range(repeat):
        start = time.perf_counter()
        lu = splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=options)
        seconds.append(time.perf_counter() - start)
    columns = np.diff(lu.L.tocsc().indptr)
    rows = np.diff(lu.U.tocsr().indptr)
    return lu.L.nnz + lu.U.nnz, float(columns @ rows), min(seconds)


def ipopt_factorization(problem: GaitProblem, ipopt: dict, iterations: int) -> tuple[int, float]:
    """(iterations run, seconds in SPRAL's factorization) of IPOPT from the cold guess."""
    solver = IpoptSolver()
    sid = solver.solver_id()
    opts = SolverOptions()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "ipopt.txt"
        for key, value in ipopt.items():
            opts.SetOption(sid, key, value)
        opts.SetOption(sid, "max_iter", iterations)
        opts.SetOption(sid, "print_level", 0)
        opts.SetOption(sid, "print_timing_statistics", "yes")
        opts.SetOption(sid, "output_file", str(log))
        opts.SetOption(sid, "file_print_level", 3)
        solver.Solve(problem.prog, problem.prog.initial_guess(), opts)
        text = log.read_text(errors="replace")
    done = int(re.findall(r"Number of Iterations\.+:\s*(\d+)", text)[-1])
    seconds = float(re.findall(r"LinearSystemFactorization\.+:\s*(\S+)", text)[-1])
    return done, seconds


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=25)
    args = parser.parse_args()
    problem, ipopt = gait_problem()
    J = jacobian_pattern(problem.prog)
    per_row, per_col = np.diff(J.indptr), np.diff(J.tocsc().indptr)
    print(
        f"gait problem at {VELOCITY} m/s: {J.shape[1]} variables, {J.shape[0]} constraint rows, "
        f"Jacobian {J.nnz} non-zeros (densest row {per_row.max()}, densest column "
        f"{per_col.max()})"
    )
    nnz, flops, seconds = superlu(J)
    print(
        f"KKT pattern ({sum(J.shape)} rows), SuperLU: L + U {nnz} non-zeros, {flops:.2e} "
        f"multiply-adds, {seconds * 1e3:.0f} ms (minimum of 5)"
    )
    done, spral = ipopt_factorization(problem, ipopt, args.iterations)
    per_iteration = spral / max(done, 1)
    print(
        f"IPOPT (SPRAL, the default options), {done} iterations: factorization "
        f"{per_iteration * 1e3:.0f} ms per iteration = {per_iteration / seconds:.1f}x SuperLU's"
    )


if __name__ == "__main__":
    main()
