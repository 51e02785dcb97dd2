"""Method "scaled": the paper's norm bound with a multiplier Λ ≻ 0 in place of η I
(errata remedy 3).

The uncertain part of W = A_cl Q is M F R with F = diag(δ), |δ| <= 1 (eq. 25, 28).  For
any Λ ≻ 0 commuting with F, Sym(M F R) ≼ M Λ Mᵀ + Rᵀ Λ⁻¹ R, so by a Schur complement the
norm-bound matrix of :func:`folmi.lmi.norm_bound_lmi` with Λ ≺ 0 certifies the box
(eq. 22 / 32 with Λ for η I; for α >= 1, M̂ = Θ ⊗ M, R̂ = I₂ ⊗ R, F̂ = I₂ ⊗ F).

For α >= 1 every δ_j appears twice in F̂ = I₂ ⊗ F, so Λ may couple the two copies: a
2 x 2 block Λ_j ≻ 0 per uncertain entry (``multiplier="block"``, the default) still
commutes with F̂ and contains the diagonal choice (``multiplier="diagonal"``) and the
paper's η I.  Same LMI size as the paper, never more conservative.
"""

from __future__ import annotations

import time

import numpy as np

from ..lmi import (
    check_solver,
    max_eig,
    norm_bound_lmi,
    sector,
    solve_problem,
    sym,
    uncertainty_blocks,
    uses_lemma3,
)
from ..models import IntervalPlant
from .common import (
    finish_controller,
    output_matrix_warnings,
    resolve,
    shifted_plant,
    validate_order,
)
from .options import DesignOptions
from .paper import PaperLMI, recover_into
from .registry import register
from .result import DesignResult, lmi_status

__all__ = ["design_scaled", "scaled_lmi"]


def _multiplier(q: int, alpha: float, kind: str):
    """Λ for q uncertain entries: diag(λ), or 2 x 2 blocks coupling the copies of I₂ ⊗ F.

    Λ ≻ 0 is implied by the −Λ diagonal block of the LMI, so no extra constraint is needed.
    """
    import cvxpy as cp

    if not uses_lemma3(alpha) or kind == "diagonal":
        return cp.diag(cp.Variable(2 * q if uses_lemma3(alpha) else q, name="lambda"))
    a, b, c = (cp.Variable(q, name=f"lambda_{s}") for s in "abc")
    return cp.bmat([[cp.diag(a), cp.diag(b)], [cp.diag(b), cp.diag(c)]])


def scaled_lmi(lmi: PaperLMI, alpha: float, kind: str = "block"):
    """(LMI matrix, Λ or None) of the scaled norm bound for the variables of ``lmi``."""
    L0 = sector(lmi.W0, alpha)
    if not lmi.q:
        return L0, None  # Corollary 1
    Lam = _multiplier(lmi.q, alpha, kind)
    Mx, Y = uncertainty_blocks(lmi.M, lmi.R, alpha)
    return norm_bound_lmi(L0, Mx, Y, Lam), Lam


@register("scaled")
def design_scaled(plant: IntervalPlant, order: int, opts: DesignOptions | None = None,
                  **kwargs) -> DesignResult:
    """Solve the scaled norm-bound LMI ≼ −margin·I with P ≽ I, min (objective) + trace Λ.

    ``exact``, ``stability_margin`` (δ, radians), ``gain_bound``, ``multiplier`` ("block"
    or "diagonal") and ``lmi_objective`` as for "vertex".
    """
    import cvxpy as cp

    opts = resolve(opts, kwargs)
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(opts.solver)
    margin, objective = opts.lmi_margin, opts.lmi_objective or "trace+gain"
    dp = shifted_plant(plant, opts.stability_margin)
    alpha = dp.alpha
    lmi = PaperLMI(dp, order, exact=opts.exact)
    L, Lam = scaled_lmi(lmi, alpha, opts.multiplier)
    size = L.shape[0]
    cons = [*lmi.constraints, *lmi.gain_constraints(opts.gain_bound),
            sym(L) << -margin * np.eye(size), *lmi.normalisation()]
    obj = lmi.objective(objective)
    if Lam is not None:
        obj = obj + cp.trace(Lam)
    problem = cp.Problem(cp.Minimize(obj), cons)
    opts.say(f"scaled: solving an LMI of size {size} ({solver})")
    sol = solve_problem(problem, solver)
    result = DesignResult(
        method="scaled", order=order, status="solver_error", controller=None, solver=solver,
        solver_status=sol.status, margin=margin, normalisation="P >= I (real form)",
        objective=objective + "+trace Lambda", problem=problem,
        warnings=output_matrix_warnings(plant.C, opts.exact), alpha_design=alpha,
    )
    if lmi.S.solved and L.value is not None and not sol.failed:
        result.lmi_residual = max_eig(np.asarray(L.value, dtype=float))  # numpy re-check
        result.min_eig_P = lmi.min_eig_P()
    result.status = lmi_status(sol.status, result.lmi_residual, result.min_eig_P)
    recover_into(lmi, result)
    finish_controller(result, opts)
    result.details.update(exact=opts.exact, lmi_size=size,
                          multiplier=opts.multiplier if uses_lemma3(alpha) else "diagonal")
    result.seconds_compile, result.seconds_solve = sol.seconds_compile, sol.seconds_solve
    result.seconds = time.perf_counter() - t0
    return result
