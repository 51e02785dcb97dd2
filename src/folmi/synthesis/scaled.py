"""Method "scaled": the paper's norm bound with a diagonal multiplier Λ ≻ 0 in place of η I
(errata remedy 3).

The uncertain part of W = A_cl Q is M F R with F = diag(δ), |δ| <= 1 (eq. 25, 28).  For
any Λ ≻ 0 commuting with F, Sym(M F R) ≼ M Λ Mᵀ + Rᵀ Λ⁻¹ R, so by a Schur complement

    α < 1  (eq. 22 with Λ):  [[Sym(W0) + M Λ Mᵀ, Rᵀ], [R, −Λ]] ≺ 0,          Λ = diag(λ)
    α >= 1 (eq. 32 with Λ):  [[Sym(Θ⊗W0) + M̂ Λ M̂ᵀ, R̂ᵀ], [R̂, −Λ]] ≺ 0,
                             M̂ = Θ ⊗ M, R̂ = I₂ ⊗ R, F̂ = I₂ ⊗ F.

For α >= 1 every δ_j appears twice in F̂ = I₂ ⊗ F, so Λ may couple the two copies: a
2 x 2 block Λ_j ≻ 0 per uncertain entry (``multiplier="block"``, the default) still
commutes with F̂ and contains the diagonal choice (``multiplier="diagonal"``) and the
paper's η I.  Same LMI size as the paper, never more conservative.
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np

from ..models import IntervalPlant
from ..stability import check_solver, sector_angle
from .paper import PaperLMI, output_matrix_warnings, solve_problem, validate_order
from .result import DesignResult, lmi_status
from .vertex import (
    Progress,
    finish_controller,
    gain_constraints,
    objective_expr,
    recover,
    shifted_plant,
)

__all__ = ["design_scaled", "scaled_lmi"]


def _multiplier(q: int, alpha: float, kind: str):
    """Λ for q uncertain entries: diag(λ), or 2 x 2 blocks coupling the copies of I₂ ⊗ F.

    Λ ≻ 0 is implied by the −Λ diagonal block of the LMI, so no extra constraint is needed.
    """
    if kind not in ("block", "diagonal"):
        raise ValueError(f"multiplier must be 'block' or 'diagonal', got {kind!r}")
    if alpha < 1 or kind == "diagonal":
        return cp.diag(cp.Variable(q if alpha < 1 else 2 * q, name="lambda"))
    a, b, c = (cp.Variable(q, name=f"lambda_{s}") for s in "abc")
    return cp.bmat([[cp.diag(a), cp.diag(b)], [cp.diag(b), cp.diag(c)]])


def scaled_lmi(lmi: PaperLMI, alpha: float, kind: str = "block"):
    """(LMI matrix, Λ or None) of the scaled norm bound for the variables of ``lmi``."""
    W, q, N = lmi.W0, lmi.q, lmi.plant.n + lmi.order
    if not q:
        return (W + W.T if alpha < 1 else _sector(W, alpha)), None  # Corollary 1
    Lam = _multiplier(q, alpha, kind)
    M = lmi.M
    if alpha < 1:  # eq. (22) with Λ for η I
        return cp.bmat([[W + W.T + M @ Lam @ M.T, lmi.R.T], [lmi.R, -Lam]]), Lam
    theta = sector_angle(alpha)  # eq. (32) with Λ for η I
    Theta = np.array([[np.sin(theta), -np.cos(theta)], [np.cos(theta), np.sin(theta)]])
    Mh = np.kron(Theta, M)
    Z = np.zeros((q, N))
    Rh = cp.bmat([[lmi.R, Z], [Z, lmi.R]])
    return cp.bmat([[_sector(W, alpha) + Mh @ Lam @ Mh.T, Rh.T], [Rh, -Lam]]), Lam


def _sector(W, alpha):
    theta = sector_angle(alpha)
    s, c = np.sin(theta), np.cos(theta)
    S, D = W + W.T, W - W.T
    return cp.bmat([[s * S, -c * D], [c * D, s * S]])  # Sym(Θ ⊗ W), eq. (16)


def design_scaled(
    plant: IntervalPlant,
    order: int,
    solver: str = "CLARABEL",
    margin: float = 1e-3,
    exact: bool = False,
    stability_margin: float = 0.0,
    gain_bound: float | None = None,
    multiplier: str = "block",
    objective: str = "trace+gain",
    progress: Progress = None,
) -> DesignResult:
    """Solve the scaled norm-bound LMI ≼ −margin·I with P ≽ I, min (objective) + trace Λ.

    ``exact``, ``stability_margin`` (δ, radians) and ``gain_bound`` as for "vertex".
    """
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(solver)
    dp = shifted_plant(plant, stability_margin)
    alpha = dp.alpha
    lmi = PaperLMI(dp, order, exact=exact)
    L, Lam = scaled_lmi(lmi, alpha, multiplier)
    size = L.shape[0]
    cons = list(lmi.constraints) + gain_constraints(lmi, dp, alpha, gain_bound)
    cons.append((L + L.T) / 2 << -margin * np.eye(size))
    for p in lmi.positivity():
        cons.append((p + p.T) / 2 >> np.eye(p.shape[0]))  # normalisation P ≽ I
    obj = objective_expr(lmi, objective)
    if Lam is not None:
        obj = obj + cp.trace(Lam)
    problem = cp.Problem(cp.Minimize(obj), cons)
    if progress:
        progress(f"scaled: solving an LMI of size {size} ({solver})")
    status, t_comp, t_solve = solve_problem(problem, solver)
    result = DesignResult(
        method="scaled", order=order, status="solver_error", controller=None, solver=solver,
        solver_status=status, margin=margin, normalisation="P >= I (real form)",
        objective=objective + "+trace Lambda", problem=problem,
        warnings=output_matrix_warnings(plant.C, exact),
    )
    if lmi.S.X.value is not None and L.value is not None and not status.startswith(
            "solver_error"):
        Lv = np.asarray(L.value, dtype=float)
        result.lmi_residual = float(np.linalg.eigvalsh((Lv + Lv.T) / 2)[-1])  # numpy re-check
        result.min_eig_P = min(float(np.linalg.eigvalsh(np.asarray(p.value))[0])
                               for p in lmi.positivity())
    result.status = lmi_status(status, result.lmi_residual, result.min_eig_P)
    recover(lmi, result)
    finish_controller(result, gain_bound)
    result.extra.update(exact=exact, multiplier=multiplier if alpha >= 1 else "diagonal",
                        lmi_size=size, alpha_design=alpha,
                        stability_margin=float(stability_margin))
    result.seconds_compile, result.seconds_solve = t_comp, t_solve
    result.seconds = time.perf_counter() - t0
    return result
