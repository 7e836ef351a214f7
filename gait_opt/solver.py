"""The one small interface behind which IPOPT and SNOPT (both in the Drake wheel) solve a gait."""

from __future__ import annotations

import os
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from exotools.errors import ExotoolsError

if TYPE_CHECKING:
    from gait_opt.options import Solver


@dataclass(frozen=True)
class SolveReport:
    """What a solve did: status, iterations, time, cost, the largest constraint violation, and
    the optimality measures at the answer (IPOPT's unscaled dual infeasibility and
    complementarity; None where the solver does not report them)."""

    name: str
    status: str
    success: bool
    iterations: int
    time_s: float
    cost: float
    max_constraint_violation: float
    x: np.ndarray
    dual_infeasibility: float | None = None
    complementarity: float | None = None

    def as_dict(self) -> dict:
        """The library's `solver` record."""
        return {
            "name": self.name,
            "status": self.status,
            "iterations": self.iterations,
            "time_s": round(self.time_s, 3),
            "cost": self.cost,
            "max_constraint_violation": self.max_constraint_violation,
            "dual_infeasibility": self.dual_infeasibility,
            "complementarity": self.complementarity,
        }


def _final_measure(log: str, label: str) -> float | None:
    """IPOPT's final unscaled value of one optimality measure, from its output file."""
    found = re.findall(rf"^{label}\.*:\s*(\S+)\s+(\S+)", log, flags=re.MULTILINE)
    return float(found[-1][1]) if found else None


def max_constraint_violation(prog: MathematicalProgram, x: np.ndarray) -> float:
    """Largest violation of any constraint (bounds included) at x, in the constraints' units."""
    worst = 0.0
    for binding in prog.GetAllConstraints():
        c = binding.evaluator()
        value = np.atleast_1d(c.Eval(x[prog.FindDecisionVariableIndices(binding.variables())]))
        worst = max(
            worst, float(np.max(np.maximum(c.lower_bound() - value, value - c.upper_bound())))
        )
    return worst


def solve(
    prog: MathematicalProgram, options: Solver, ipopt: dict[str, str | int | float] | None = None
) -> SolveReport:
    """Solve with the configured solver ([solver] options, and IPOPT's own `ipopt` options),
    from the program's initial guess."""
    name = options.name.lower()
    opts = SolverOptions()
    if name == "ipopt":
        solver = IpoptSolver()
        # IPOPT writes its iteration count only to a file
        fd, tmp = tempfile.mkstemp(prefix="exotools_ipopt_", suffix=".txt")
        os.close(fd)
        log = Path(tmp)
        sid = solver.solver_id()
        opts.SetOption(sid, "max_iter", options.max_iterations)
        opts.SetOption(sid, "tol", options.tolerance)
        opts.SetOption(sid, "constr_viol_tol", options.constraint_tolerance)
        opts.SetOption(sid, "dual_inf_tol", options.dual_tolerance)
        opts.SetOption(sid, "compl_inf_tol", options.complementarity_tolerance)
        # an acceptable point is feasible to the constraint tolerance with its dual
        # infeasibility and complementarity below finite, stated bounds
        opts.SetOption(sid, "acceptable_iter", options.acceptable_iterations)
        opts.SetOption(sid, "acceptable_tol", options.acceptable_tolerance)
        opts.SetOption(sid, "acceptable_dual_inf_tol", options.acceptable_dual_tolerance)
        opts.SetOption(sid, "acceptable_compl_inf_tol", options.acceptable_complementarity)
        opts.SetOption(sid, "acceptable_constr_viol_tol", options.constraint_tolerance)
        for key, value in (ipopt or {}).items():
            opts.SetOption(sid, key, value)
        opts.SetOption(sid, "print_level", 0)
        opts.SetOption(sid, "output_file", str(log))
        opts.SetOption(sid, "file_print_level", 3)
    elif name == "snopt":
        solver = SnoptSolver()
        sid = solver.solver_id()
        log = None
        opts.SetOption(sid, "Major iterations limit", options.max_iterations)
        opts.SetOption(sid, "Major optimality tolerance", options.tolerance)
        opts.SetOption(sid, "Major feasibility tolerance", options.constraint_tolerance)
    else:
        raise ExotoolsError(f"unknown solver {options.name!r} (ipopt or snopt)")
    start = time.perf_counter()
    result = solver.Solve(prog, prog.initial_guess(), opts)
    elapsed = time.perf_counter() - start
    x = result.GetSolution(prog.decision_variables())
    dual = complementarity = None
    if name == "ipopt":
        status = result.get_solver_details().ConvertStatusToString()
        text = log.read_text(errors="replace") if log.exists() else ""
        log.unlink(missing_ok=True)
        found = re.findall(r"Number of Iterations\.+:\s*(\d+)", text)
        iterations = int(found[-1]) if found else -1
        dual = _final_measure(text, "Dual infeasibility")
        complementarity = _final_measure(text, "Complementarity")
    else:
        info = result.get_solver_details().info
        status = f"info {info}"
        iterations = -1
    return SolveReport(
        name=name.upper(),
        status=status,
        success=bool(result.is_success()),
        iterations=iterations,
        time_s=elapsed,
        cost=float(result.get_optimal_cost()),
        max_constraint_violation=max_constraint_violation(prog, x),
        x=x,
        dual_infeasibility=dual,
        complementarity=complementarity,
    )
