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
add the most violated.  This module also holds helpers shared by the other methods.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import cvxpy as cp
import numpy as np

from ..models import Controller, IntervalPlant
from ..stability import (
    DEFAULT_VERTEX_LIMIT,
    check_solver,
    matignon_margins,
    max_eigs,
    sector_angle,
)
from .paper import PaperLMI, output_matrix_warnings, solve_problem, validate_order
from .result import DesignResult, lmi_status

__all__ = [
    "design_vertex",
    "design_alpha",
    "shifted_plant",
    "sector_np",
    "sector_cp",
    "controller_matrix",
    "controller_from_matrix",
    "gain_norm",
    "pad_controller",
    "check_vertex_count",
]

Progress = Callable[[str], None] | None


# ---------------------------------------------------------------- shared helpers
def design_alpha(alpha: float, stability_margin: float = 0.0) -> float:
    """α' = α + 2δ/π: |arg λ| > α'π/2 is |arg λ| > απ/2 + δ (δ in radians)."""
    delta = float(stability_margin)
    if not np.isfinite(delta) or delta < 0:
        raise ValueError(f"stability_margin must be >= 0 (radians), got {stability_margin}")
    a = alpha + 2 * delta / np.pi
    if not a < 2:
        raise ValueError(f"stability_margin {delta:g} rad is too large for alpha = {alpha:g}: "
                         f"it must be < (2 - alpha) pi/2 = {(2 - alpha) * np.pi / 2:.4g}")
    return float(a)


def shifted_plant(plant: IntervalPlant, stability_margin: float = 0.0) -> IntervalPlant:
    """The same box with α' = α + 2δ/π: robust stability of it is the margin-δ goal."""
    if not stability_margin:
        return plant
    a = design_alpha(plant.alpha, stability_margin)
    return IntervalPlant(a, plant.A, plant.B, plant.C, plant.name)


def sector_np(W: np.ndarray, alpha: float) -> np.ndarray:
    """Lemma 2 Sym(W) (eq. 13) or Lemma 3 Sym(Θ ⊗ W) (eq. 16) for a stack of W = A Q."""
    S = W + np.swapaxes(W, -1, -2)
    if alpha < 1:
        return S
    theta = sector_angle(alpha)
    s, c = np.sin(theta), np.cos(theta)
    D = W - np.swapaxes(W, -1, -2)
    return np.concatenate([np.concatenate([s * S, -c * D], axis=-1),
                           np.concatenate([c * D, s * S], axis=-1)], axis=-2)


def sector_cp(W, alpha: float):
    """The CVXPY form of :func:`sector_np` for one expression W (same convention)."""
    S = W + W.T
    if alpha < 1:
        return S
    theta = sector_angle(alpha)
    s, c = np.sin(theta), np.cos(theta)
    D = W - W.T
    return cp.bmat([[s * S, -c * D], [c * D, s * S]])


def controller_matrix(c: Controller) -> np.ndarray:
    """K = [[D_C, C_C], [B_C, A_C]], (l + n_c) x (m + n_c): A_cl = Â + B̂ K Ĉ."""
    return np.block([[c.D_C, c.C_C], [c.B_C, c.A_C]])


def controller_from_matrix(K: np.ndarray, l: int, m: int) -> Controller:
    """Inverse of :func:`controller_matrix`."""
    K = np.asarray(K, dtype=float)
    nc = K.shape[0] - l
    if nc == 0:
        return Controller.static(K)
    return Controller(K[l:, m:], K[l:, :m], K[:l, m:], K[:l, :m])


def gain_norm(c: Controller) -> float:
    """Spectral norm of [[D_C, C_C], [B_C, A_C]] (the option ``gain_bound`` bounds it)."""
    return float(np.linalg.norm(controller_matrix(c), 2))


def pad_controller(c: Controller, order: int, pole: float = -1.0) -> Controller:
    """Raise the order by decoupled modes at ``pole`` < 0 (real: margin π − απ/2).

    The closed loop is block-diagonal with the added modes, so margins and a common
    Lyapunov matrix carry over (diag(P, p I)).
    """
    if order < c.order:
        raise ValueError(f"cannot lower a controller's order ({c.order} -> {order})")
    if order == c.order:
        return c
    l, m, k = c.outputs, c.inputs, order - c.order
    A = np.block([[c.A_C, np.zeros((c.order, k))], [np.zeros((k, c.order)), pole * np.eye(k)]])
    B = np.vstack([c.B_C, np.zeros((k, m))])
    C = np.hstack([c.C_C, np.zeros((l, k))])
    return Controller(A, B, C, c.D_C.copy())


def augmented(As: np.ndarray, Bs: np.ndarray, C: np.ndarray, nc: int):
    """Â (K, N, N), B̂ (K, N, l + n_c), Ĉ (m + n_c, N) with A_cl = Â + B̂ K Ĉ (eq. 20)."""
    K, n, l = Bs.shape
    N = n + nc
    Ah = np.zeros((K, N, N))
    Ah[:, :n, :n] = As
    Bh = np.zeros((K, N, l + nc))
    Bh[:, :n, :l] = Bs
    Bh[:, n:, l:] = np.eye(nc)
    m = C.shape[0]
    Ch = np.zeros((m + nc, N))
    Ch[:m, :n] = C
    Ch[m:, n:] = np.eye(nc)
    return Ah, Bh, Ch


def check_vertex_count(plant: IntervalPlant, vertex_limit: int, method: str) -> None:
    """ValueError if the box has more than ``vertex_limit`` vertices (usage error)."""
    if plant.vertex_count > vertex_limit:
        raise ValueError(
            f"method {method!r}: the box has 2^{plant.uncertain_entries} vertices, more than "
            f"vertex_limit = {vertex_limit}; use method 'scaled' or 'iterative' instead")




def gain_constraints(lmi: PaperLMI, plant: IntervalPlant, alpha: float,
                     gain_bound: float | None) -> list:
    """Sufficient convex bound ‖[[D_C, C_C], [B_C, A_C]]‖₂ <= g for the recovered controller.

    K = T diag(Q_S⁻¹ C⁺, Q_C⁻¹) and, with the normalisation P ≽ I, σ_min(Q) >= ρ with
    ρ = 1 (α >= 1, Q = P) or ρ = 2 cos θ (α < 1, uᵀQu = 2 cos θ uᵀXu), so
    ‖T‖₂ <= g ρ / max(‖C⁺‖, 1) implies the bound.
    """
    if gain_bound is None:
        return []
    if not gain_bound > 0:
        raise ValueError(f"gain_bound must be > 0, got {gain_bound}")
    rho = 1.0 if alpha >= 1 else 2 * np.cos(sector_angle(alpha))
    cplus = float(np.linalg.norm(np.linalg.pinv(plant.C), 2))
    scale = max(cplus, 1.0) if lmi.order else cplus
    T = cp.bmat([[lmi.T4, lmi.T3], [lmi.T2, lmi.T1]]) if lmi.order else lmi.T4
    return [cp.sigma_max(T) <= gain_bound * rho / max(scale, 1e-300)]


def objective_expr(lmi: PaperLMI, objective: str):
    """"trace": min trace P (the paper's); "trace+gain": min trace P + ‖T‖_F.

    The vertex LMIs are linear in T, so without the gain term the optimal face can be
    unbounded in T and an interior-point solver returns huge gains (‖K‖ ~ 1e6).
    """
    obj = sum(cp.trace(p) for p in lmi.positivity())
    if objective == "trace":
        return obj
    if objective != "trace+gain":
        raise ValueError(f"objective must be 'trace' or 'trace+gain', got {objective!r}")
    T = cp.bmat([[lmi.T4, lmi.T3], [lmi.T2, lmi.T1]]) if lmi.order else lmi.T4
    return obj + cp.norm(T, "fro")


def finish_controller(result: DesignResult, gain_bound: float | None) -> None:
    """Record the controller's gain norm; warn if it exceeds ``gain_bound``."""
    if result.controller is None:
        return
    g = gain_norm(result.controller)
    result.extra["gain_norm"] = g
    if gain_bound is not None:
        result.extra["gain_bound"] = float(gain_bound)
        if g > gain_bound * (1 + 1e-6):
            result.warnings.append(f"gain norm {g:.4g} exceeds gain_bound {gain_bound:g}")


def lmi_values(lmi: PaperLMI) -> dict:
    out = {"P_S": lmi.S.value_P(), "T4": np.asarray(lmi.T4.value)}
    if lmi.order:
        out.update(P_C=lmi.Cb.value_P(), T1=np.asarray(lmi.T1.value),
                   T2=np.asarray(lmi.T2.value), T3=np.asarray(lmi.T3.value))
    return out


def recover(lmi: PaperLMI, result: DesignResult) -> None:
    """eq. (24) / (34) (or exact recovery) into ``result`` if the LMI held."""
    if result.status != "feasible":
        return
    try:
        result.controller, result.recovery_residual = lmi.recover()
        result.values = lmi_values(lmi)
    except np.linalg.LinAlgError as exc:
        result.status = "solver_error"
        result.warnings.append(f"recovery failed: {exc}")


# ---------------------------------------------------------------- the method
def _products(lmi: PaperLMI, Ah: np.ndarray, Bh: np.ndarray) -> np.ndarray:
    """W_v = Â_v Q + B̂_v T at the current values (numpy), stack (K, N, N)."""
    QS = np.asarray(lmi.S.Q.value, dtype=float)
    if lmi.order:
        QC = np.asarray(lmi.Cb.Q.value, dtype=float)
        Q = np.block([[QS, np.zeros((QS.shape[0], QC.shape[0]))],
                      [np.zeros((QC.shape[0], QS.shape[0])), QC]])
        T = np.block([[np.asarray(lmi.T4.value), np.asarray(lmi.T3.value)],
                      [np.asarray(lmi.T2.value), np.asarray(lmi.T1.value)]])
    else:
        Q, T = QS, np.asarray(lmi.T4.value)
    return Ah @ Q + Bh @ T


def design_vertex(
    plant: IntervalPlant,
    order: int,
    solver: str = "CLARABEL",
    margin: float = 1e-3,
    exact: bool = False,
    stability_margin: float = 0.0,
    gain_bound: float | None = None,
    objective: str = "trace+gain",
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    initial: int = 16,
    add: int = 16,
    max_rounds: int = 40,
    progress: Progress = None,
) -> DesignResult:
    """Common (P, T1..T4) with the sector LMI ≼ −margin·I at every vertex (cutting planes).

    Normalisation P ≽ I; ``objective`` see :func:`objective_expr`.  ``exact`` adds
    C Q_S = N C, T4 = Y C, T2 = Z C (exact recovery).  ``stability_margin`` δ uses the
    sector of α' = α + 2δ/π; ``gain_bound`` adds the sufficient bound of
    :func:`gain_constraints`.  More than ``vertex_limit`` vertices is a ValueError.
    """
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(solver)
    check_vertex_count(plant, vertex_limit, "vertex")
    dp = shifted_plant(plant, stability_margin)
    alpha = dp.alpha
    lmi = PaperLMI(dp, order, exact=exact)
    Av, Bv = dp.vertices()
    Ah, Bh, _ = augmented(Av, Bv, dp.C, order)
    N = dp.n + order
    Qd = lmi.S.Q if not order else cp.bmat([[lmi.S.Q, np.zeros((dp.n, order))],
                                            [np.zeros((order, dp.n)), lmi.Cb.Q]])
    T = lmi.T4 if not order else cp.bmat([[lmi.T4, lmi.T3], [lmi.T2, lmi.T1]])
    size = N if alpha < 1 else 2 * N
    base = list(lmi.constraints) + gain_constraints(lmi, dp, alpha, gain_bound)
    for p in lmi.positivity():
        base.append((p + p.T) / 2 >> np.eye(p.shape[0]))  # normalisation P ≽ I
    goal = cp.Minimize(objective_expr(lmi, objective))
    # most unstable open-loop vertices first: they tend to be the binding ones
    order_v = np.argsort(matignon_margins(Av, alpha), kind="stable")
    active = [int(i) for i in order_v[:initial]]
    cons_of: dict[int, object] = {}
    status, t_comp, t_solve, per, problem = "not run", 0.0, 0.0, None, None
    rounds = 0
    for rounds in range(1, max_rounds + 1):
        for v in active:
            if v not in cons_of:
                L = sector_cp(Ah[v] @ Qd + Bh[v] @ T, alpha)
                cons_of[v] = (L + L.T) / 2 << -margin * np.eye(size)
        problem = cp.Problem(goal, base + [cons_of[v] for v in active])
        status, tc, ts = solve_problem(problem, solver)
        t_comp, t_solve = t_comp + tc, t_solve + ts
        if lmi.S.X.value is None or status.startswith("solver_error"):
            per = None
            break
        per = max_eigs(sector_np(_products(lmi, Ah, Bh), alpha))  # numpy re-check
        worst = float(per.max())
        if progress:
            progress(f"vertex: round {rounds}, {len(active)} of {len(per)} vertices active, "
                     f"largest eigenvalue {worst:.3e}")
        if worst < 0 or float(per[active].max()) >= 0:
            break  # holds everywhere, or fails already on the active set
        cand = [int(i) for i in np.argsort(per)[::-1] if per[i] > -margin / 2]
        new = [i for i in cand if i not in cons_of][:add]
        if not new:
            break
        active.extend(new)
    result = DesignResult(
        method="vertex", order=order, status="solver_error", controller=None, solver=solver,
        solver_status=status, margin=margin, normalisation="P >= I (real form)",
        objective=objective, problem=problem,
        warnings=output_matrix_warnings(plant.C, exact),
    )
    if per is not None:
        result.lmi_residual = float(per.max())
        try:
            result.min_eig_P = min(float(np.linalg.eigvalsh(np.asarray(p.value))[0])
                                   for p in lmi.positivity())
        except (np.linalg.LinAlgError, TypeError, ValueError):
            result.min_eig_P = None
    result.status = lmi_status(status, result.lmi_residual, result.min_eig_P)
    recover(lmi, result)
    finish_controller(result, gain_bound)
    result.extra.update(exact=exact, rounds=rounds, active_vertices=len(active),
                        vertex_count=dp.vertex_count, alpha_design=alpha,
                        stability_margin=float(stability_margin))
    result.seconds_compile, result.seconds_solve = t_comp, t_solve
    result.seconds = time.perf_counter() - t0
    return result
