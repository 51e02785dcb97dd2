"""The outcome of a synthesis: controller, LMI facts re-checked with numpy, verification."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..models import Controller
from ..stability import Verification

__all__ = ["DesignResult", "lmi_status"]


def lmi_status(solver_status: str, residual: float | None, min_eig_P: float | None) -> str:
    """feasible | infeasible | solver_error, decided by the numpy re-check, not the solver."""
    if solver_status.startswith("solver_error"):
        return "solver_error"
    if residual is None or min_eig_P is None or not np.isfinite(residual):
        return "solver_error" if solver_status not in ("infeasible", "infeasible_inaccurate",
                                                      "unbounded", "unbounded_inaccurate") \
            else "infeasible"
    return "feasible" if residual < 0 and min_eig_P > 0 else "infeasible"


@dataclass
class DesignResult:
    """What ``folmi.design`` returns.

    ``lmi_residual`` is the largest eigenvalue of the synthesis LMI matrix at the returned
    point, computed with numpy (< 0 means the LMI holds); ``recovery_residual`` is
    ‖T4 Q_S⁻¹ − D_C C‖_F + ‖T2 Q_S⁻¹ − B_C C‖_F (0 when the recovered controller is the one
    the LMI certified).  ``problem`` is the CVXPY problem, for researchers to extend.
    """

    method: str
    order: int
    status: str  # feasible | infeasible | solver_error
    controller: Controller | None
    solver: str
    solver_status: str = ""
    lmi_residual: float | None = None
    min_eig_P: float | None = None
    recovery_residual: float | None = None
    margin: float = 0.0
    normalisation: str = ""
    objective: str = ""
    seconds: float = 0.0
    seconds_compile: float = 0.0
    seconds_solve: float = 0.0
    verification: Verification | None = None
    problem: Any = None
    values: dict = field(default_factory=dict, repr=False)
    warnings: list[str] = field(default_factory=list)
    attempts: list[dict] = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    @property
    def verdict(self) -> str | None:
        return self.verification.verdict if self.verification else None

    @property
    def exit_code(self) -> int:
        if self.controller is None or self.verification is None:
            return 4
        return self.verification.exit_code

    def design_dict(self) -> dict:
        d = {
            "method": self.method,
            "order": self.order,
            "solver": self.solver,
            "status": self.status,
            "solver_status": self.solver_status,
            "lmi_residual": self.lmi_residual,
            "min_eig_P": self.min_eig_P,
            "recovery_residual": self.recovery_residual,
            "margin": self.margin,
            "normalisation": self.normalisation,
            "objective": self.objective,
            "seconds": round(self.seconds, 4),
            "seconds_compile": round(self.seconds_compile, 4),
            "seconds_solve": round(self.seconds_solve, 4),
            "warnings": list(self.warnings),
        }
        if self.attempts:
            d["attempts"] = self.attempts
        d.update(self.extra)
        return d

    def to_dict(self) -> dict:
        """The ``design``, ``controller`` and ``verification`` objects of interface.md."""
        out: dict = {"design": self.design_dict()}
        out["controller"] = self.controller.to_dict() if self.controller else None
        out["verification"] = self.verification.to_dict() if self.verification else None
        return out
