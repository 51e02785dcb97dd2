"""The outcome of a synthesis: controller, LMI facts re-checked with numpy, verification."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..lmi import is_infeasible_status
from ..models import Controller
from ..stability import Verdict, Verification

__all__ = ["DesignResult", "Attempt", "lmi_status"]


def lmi_status(solver_status: str, residual: float | None, min_eig_P: float | None) -> str:
    """feasible | infeasible | solver_error, decided by the numpy re-check, not the solver."""
    if solver_status.startswith("solver_error"):
        return "solver_error"
    if residual is None or min_eig_P is None or not np.isfinite(residual):
        return "infeasible" if is_infeasible_status(solver_status) else "solver_error"
    return "feasible" if residual < 0 and min_eig_P > 0 else "infeasible"


@dataclass
class Attempt:
    """One method tried by "auto": its LMI status, verdict and worst margin (radians)."""

    method: str
    status: str
    verdict: Verdict | None = None
    margin: float | None = None
    seconds: float = 0.0
    gain_norm: float | None = None
    margin_verdict: Verdict | None = None
    note: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("verdict", "margin_verdict"):
            d[k] = None if d[k] is None else str(d[k])
        if not self.note:
            d.pop("note")
        return d


@dataclass
class DesignResult:
    """What ``folmi.design`` returns.

    ``lmi_residual`` is the largest eigenvalue of the synthesis LMI matrix at the returned
    point, computed with numpy (< 0 means the LMI holds); ``recovery_residual`` is
    ‖T4 Q_S⁻¹ − D_C C‖_F + ‖T2 Q_S⁻¹ − B_C C‖_F (0 when the recovered controller is the one
    the LMI certified).  ``problem`` is the CVXPY problem, for researchers to extend.
    ``details`` holds the method's own diagnostics (JSON-ready values).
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
    attempts: list[Attempt] = field(default_factory=list)
    alpha_design: float | None = None  # α' = α + 2δ/π used by the LMIs
    stability_margin: float = 0.0
    gain_bound: float | None = None
    gain_norm: float | None = None
    selected_method: str | None = None  # "auto": the method whose controller is returned
    margin_verdict: Verdict | None = None  # verdict on the sector of α' (δ > 0)
    details: dict = field(default_factory=dict)
    spec: dict = field(default_factory=dict)  # requested / achieved / met per specification
    reduced_controller: Controller | None = None  # a lower-order equivalent, if one exists

    def __post_init__(self) -> None:
        if self.controller is not None and self.gain_norm is None:
            self.gain_norm = self.controller.gain_norm()

    @property
    def spec_met(self) -> bool:
        """True if every requested specification is certified (vacuous without any)."""
        return all(v.get("met") for v in self.spec.values())

    @property
    def verdict(self) -> Verdict | None:
        return self.verification.verdict if self.verification else None

    def warn(self, message: str) -> None:
        """Add a warning once."""
        if message not in self.warnings:
            self.warnings.append(message)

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
            d["attempts"] = [a.to_dict() for a in self.attempts]
        if self.alpha_design is not None:
            d["alpha_design"] = self.alpha_design
        d["stability_margin"] = float(self.stability_margin)
        if self.gain_norm is not None:
            d["gain_norm"] = self.gain_norm
        if self.gain_bound is not None:
            d["gain_bound"] = float(self.gain_bound)
        if self.selected_method is not None:
            d["selected_method"] = self.selected_method
        if self.stability_margin:
            d["margin_verdict"] = None if self.margin_verdict is None else str(
                self.margin_verdict)
        d.update(self.details)
        if self.reduced_controller is not None:
            d["reduced_order"] = self.reduced_controller.order
        return d

    def to_dict(self) -> dict:
        """The ``design``, ``controller`` and ``verification`` objects of the JSON result."""
        out: dict = {"design": self.design_dict()}
        out["controller"] = self.controller.to_dict() if self.controller else None
        out["verification"] = self.verification.to_dict() if self.verification else None
        if self.spec:
            out["spec"] = self.spec
        return out
