"""Solver calls: installed-solver checks, one solve with timings, status classification."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

__all__ = ["check_solver", "solve_problem", "Solve", "is_infeasible_status",
           "installed_solvers"]


def installed_solvers() -> list[str]:
    import cvxpy as cp

    return list(cp.installed_solvers())


def check_solver(solver: str) -> str:
    """Upper-cased solver name, or ValueError naming the installed solvers."""
    if not isinstance(solver, str):
        raise TypeError(f"solver must be a string, got {type(solver).__name__}")
    name = solver.upper()
    installed = installed_solvers()
    if name not in installed:
        raise ValueError(f"solver {solver!r} is not installed; installed: "
                         f"{', '.join(installed)}")
    return name


def is_infeasible_status(status: str) -> bool:
    """True for CVXPY's infeasible / unbounded statuses (accurate or inaccurate)."""
    from cvxpy import settings as s

    return status in (s.INFEASIBLE, s.INFEASIBLE_INACCURATE, s.UNBOUNDED,
                      s.UNBOUNDED_INACCURATE)


@dataclass(frozen=True)
class Solve:
    """What one solve returned: the solver's status (or 'solver_error: ...') and timings."""

    status: str
    seconds_compile: float = 0.0
    seconds_solve: float = 0.0

    @property
    def failed(self) -> bool:
        return self.status.startswith("solver_error")


def solve_problem(problem, solver: str) -> Solve:
    """Solve a CVXPY problem; solver warnings are silenced (the point is re-checked anyway)."""
    import cvxpy as cp

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            problem.solve(solver=solver)
        status = str(problem.status)
    except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
        status = "solver_error: " + (str(exc).splitlines() or [type(exc).__name__])[0]
    comp = float(getattr(problem, "compilation_time", None) or 0.0)
    stats = getattr(problem, "solver_stats", None)
    solve = float(getattr(stats, "solve_time", None) or 0.0) if stats is not None else 0.0
    return Solve(status, comp, solve)
