"""Method "vertex": the Lemma 2 / Lemma 3 inequality at every vertex of the box (errata
remedy 2), with the paper's change of variables and common decision variables.

With Q = diag(Q_S, Q_C), T = [[T4, T3], [T2, T1]] (eq. 31 / 40) the closed-loop product is

    A_cl Q = W(A, B) = [[A Q_S + B T4, B T3], [T2, T1]] = Â Q + B̂ T,

Â = [[A, 0], [0, 0]], B̂ = [[B, 0], [0, I]]: affine in (A, B).  Imposing the sector LMI
at all 2^k vertices is never more conservative than the norm bound of Lemma 4 (eq. 28,
37).  It still certifies the loop with K_D = T4 Q_S⁻¹, K_B = T2 Q_S⁻¹ on the full state,
so the C⁺ recovery (eq. 24, 34) is exact only with ``exact=True`` (C Q_S = N C,
T4 = Y C, T2 = Z C) or when C has full column rank; ``folmi.design`` verifies anyway.

Large boxes use cutting planes: solve on a few vertices, re-check all of them with numpy,
add the most violated.
"""

from __future__ import annotations

import time

import numpy as np

from ..lmi import check_solver, max_eigs, region_size, sector, solve_problem, sym
from ..models import IntervalPlant, augmented
from ..stability import matignon_margins
from .common import (
    check_vertex_count,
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

__all__ = ["design_vertex"]


def _products(lmi: PaperLMI, Ah: np.ndarray, Bh: np.ndarray) -> np.ndarray:
    """W_v = Â_v Q + B̂_v T at the current values (numpy), stack (K, N, N)."""
    return Ah @ np.asarray(lmi.Q.value, dtype=float) + Bh @ np.asarray(lmi.T.value, dtype=float)


@register("vertex")
def design_vertex(plant: IntervalPlant, order: int, opts: DesignOptions | None = None,
                  **kwargs) -> DesignResult:
    """Common (P, T1..T4) with the sector LMI ≼ −margin·I at every vertex (cutting planes).

    Normalisation P ≽ I; ``lmi_objective`` "trace+gain" (default) or "trace".  ``exact``
    adds C Q_S = N C, T4 = Y C, T2 = Z C (exact recovery).  ``stability_margin`` δ uses the
    sector of α' = α + 2δ/π; ``gain_bound`` adds a sufficient bound on ‖T‖₂.  More than
    ``vertex_limit`` vertices is a ValueError.
    """
    import cvxpy as cp

    opts = resolve(opts, kwargs)
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(opts.solver)
    check_vertex_count(plant, opts.method_vertex_limit, "vertex")
    margin, objective = opts.lmi_margin, opts.lmi_objective or "trace+gain"
    dp = shifted_plant(plant, opts.stability_margin)
    alpha = dp.alpha
    lmi = PaperLMI(dp, order, exact=opts.exact)
    Av, Bv = dp.vertices()
    Ah, Bh, _ = augmented(Av, Bv, dp.C, order)
    size = region_size(dp.n + order, alpha)
    base = [*lmi.constraints, *lmi.gain_constraints(opts.gain_bound), *lmi.normalisation()]
    goal = cp.Minimize(lmi.objective(objective))
    # most unstable open-loop vertices first: they tend to be the binding ones
    order_v = np.argsort(matignon_margins(Av, alpha), kind="stable")
    active = [int(i) for i in order_v[:opts.cut_initial]]
    cons_of: dict[int, object] = {}
    status, t_comp, t_solve, per, problem = "not run", 0.0, 0.0, None, None
    rounds = 0
    for rounds in range(1, opts.max_rounds + 1):
        for v in active:
            if v not in cons_of:
                L = sector(Ah[v] @ lmi.Q + Bh[v] @ lmi.T, alpha)
                cons_of[v] = sym(L) << -margin * np.eye(size)
        problem = cp.Problem(goal, base + [cons_of[v] for v in active])
        sol = solve_problem(problem, solver)
        status, t_comp, t_solve = sol.status, t_comp + sol.seconds_compile, \
            t_solve + sol.seconds_solve
        if not lmi.S.solved or sol.failed:
            per = None
            break
        per = max_eigs(sector(_products(lmi, Ah, Bh), alpha))  # numpy re-check
        worst = float(per.max())
        opts.say(f"vertex: round {rounds}, {len(active)} of {len(per)} vertices active, "
                 f"largest eigenvalue {worst:.3e}")
        if worst < 0 or float(per[active].max()) >= 0:
            break  # holds everywhere, or fails already on the active set
        cand = [int(i) for i in np.argsort(per)[::-1] if per[i] > -margin / 2]
        new = [i for i in cand if i not in cons_of][:opts.cut_add]
        if not new:
            break
        active.extend(new)
    result = DesignResult(
        method="vertex", order=order, status="solver_error", controller=None, solver=solver,
        solver_status=status, margin=margin, normalisation="P >= I (real form)",
        objective=objective, problem=problem,
        warnings=output_matrix_warnings(plant.C, opts.exact), alpha_design=alpha,
    )
    if per is not None:
        result.lmi_residual = float(per.max())
        try:
            result.min_eig_P = lmi.min_eig_P()
        except (np.linalg.LinAlgError, TypeError, ValueError):
            result.min_eig_P = None
    result.status = lmi_status(status, result.lmi_residual, result.min_eig_P)
    recover_into(lmi, result)
    finish_controller(result, opts)
    result.details.update(exact=opts.exact, rounds=rounds, active_vertices=len(active),
                          vertex_count=dp.vertex_count)
    result.seconds_compile, result.seconds_solve = t_comp, t_solve
    result.seconds = time.perf_counter() - t0
    return result
