"""Theorems 1 and 2 and Corollary 1 of the paper, with the typos fixed.

Decision variables: P = diag(P_S, P_C) (complex Hermitian for α < 1, in real form
X + iY with X symmetric and Y skew; real symmetric for α >= 1), T1 (n_c x n_c),
T2 (n_c x n), T3 (l x n_c), T4 (l x n) and η > 0.  Q_S = r P_S + r̄ P̄_S for α < 1
(eq. 26-27 corrected), Q_S = P_S for α >= 1.

    W0 = [[A0 Q_S + B0 T4, B0 T3], [T2, T1]],   R = [[R_A Q_S, 0], [R_B T4, R_B T3]]

Theorem 1 (eq. 22-23): [[Sym(W0) + η M Mᵀ, Rᵀ], [R, −η I]] ≺ 0.
Theorem 2 (eq. 32-33): the 2N + 2q sector form.  Corollary 1: Σ ≺ 0 alone (q = 0).
Recovery (eq. 24, 34): A_C = T1 Q_C⁻¹, C_C = T3 Q_C⁻¹, B_C = T2 Q_S⁻¹ C⁺, D_C = T4 Q_S⁻¹ C⁺.

Strictness: LMI ≼ −margin·I with the normalisation P ≽ I (real form), both reported.

Size: R has q = (uncertain entries) rows, so (22) has size N + q and (32) 2N + 2q.  Since
Rᵀ R = R̃ᵀ R̃ with R̃ = [[D_A^½ Q_S, 0], [D_B^½ T4, D_B^½ T3]], D_A = R_Aᵀ R_A and
D_B = R_Bᵀ R_B diagonal (column sums of ΔA, ΔB), the Schur complement shows that the LMI
with R̃ in place of R (size N + n + l) has exactly the same feasible set.  By default
folmi solves this compressed form and reports the largest eigenvalue of the published
matrix (22) / (32), evaluated with numpy at the returned point.
With ``exact=True`` the constraints C Q_S = N C, T4 = Y C, T2 = Z C make the recovery
D_C = Y N⁻¹, B_C = Z N⁻¹ exact (errata remedy 1).
"""

from __future__ import annotations

import time

import numpy as np

from ..lmi import (
    LyapunovBlock,
    block_diag_expr,
    check_solver,
    eye_kron,
    max_eig,
    min_eig,
    norm_bound_lmi,
    sector,
    solve_problem,
    sym,
    uncertainty_blocks,
)
from ..models import Controller, IntervalPlant
from ..uncertainty import decompose, loop_uncertainty
from .common import (
    finish_controller,
    gain_scale,
    output_matrix_warnings,
    resolve,
    shifted_plant,
    validate_order,
)
from .options import DesignOptions
from .registry import register
from .result import DesignResult, lmi_status

__all__ = ["PaperLMI", "design_paper", "design_exact", "recover_into"]


class PaperLMI:
    """The paper's synthesis LMI for a plant and controller order, as CVXPY expressions.

    Attributes: ``lmi`` (the matrix of (22) or (32)), ``W0``, ``R``, ``M``, the variables
    ``T1..T4``, ``eta``, the Lyapunov blocks ``S`` and ``Cb`` (``Cb`` is None for n_c = 0),
    and ``constraints`` (structure only: skewness, exactness).
    """

    def __init__(self, plant: IntervalPlant, order: int, exact: bool = False):
        import cvxpy as cp

        self.plant, self.order, self.alpha, self.exact = plant, order, plant.alpha, exact
        n, l, m, nc = plant.n, plant.l, plant.m, order
        d = decompose(plant)
        self.decomposition = d
        self.q = d.q
        self.S = LyapunovBlock(n, self.alpha, "S")
        self.Cb = LyapunovBlock(nc, self.alpha, "C") if nc else None
        self.constraints = list(self.S.constraints)
        if self.Cb:
            self.constraints += self.Cb.constraints
        if exact:
            self.Nv = cp.Variable((m, m), name="N")
            self.Yv = cp.Variable((l, m), name="Y")
            self.T4 = self.Yv @ plant.C
            self.constraints.append(plant.C @ self.S.Q == self.Nv @ plant.C)
        else:
            self.T4 = cp.Variable((l, n), name="T4")
        if nc:
            self.T1 = cp.Variable((nc, nc), name="T1")
            if exact:
                self.Zv = cp.Variable((nc, m), name="Z")
                self.T2 = self.Zv @ plant.C
            else:
                self.T2 = cp.Variable((nc, n), name="T2")
            self.T3 = cp.Variable((l, nc), name="T3")
        self.eta = cp.Variable(name="eta") if self.q else None
        self.Q = block_diag_expr(self.S.Q, self.Cb.Q if self.Cb else None)
        self.T = cp.bmat([[self.T4, self.T3], [self.T2, self.T1]]) if nc else self.T4
        self.W0 = self.products(d.A0[None], d.B0[None])[0]
        u = loop_uncertainty(plant, nc)
        self.M = u.M
        self.R = u.R0 @ self.Q + u.Rb @ self.T if self.q else None  # eq. (23)
        self.lmi = self._lmi(self.R)
        self.R_compressed = self._R_compressed() if self.q else None
        self.lmi_compressed = self._lmi(self.R_compressed)

    def products(self, As: np.ndarray, Bs: np.ndarray) -> list:
        """W(A, B) = A_cl Q = [[A Q_S + B T4, B T3], [T2, T1]] for each (A, B) (eq. 31, 40)."""
        import cvxpy as cp

        out = []
        for A, B in zip(As, Bs, strict=True):
            top = A @ self.S.Q + B @ self.T4
            out.append(cp.bmat([[top, B @ self.T3], [self.T2, self.T1]]) if self.order
                       else top)
        return out

    def _R_compressed(self):
        """R̃ with R̃ᵀ R̃ = Rᵀ R: rows D_A^½ Q_S and D_B^½ [T4, T3], zero rows dropped."""
        import cvxpy as cp

        d, nc = self.decomposition, self.order
        rows = []
        ra = np.sqrt(np.sum(d.R_A**2, axis=0))  # D_A^½ (diagonal)
        ia = np.flatnonzero(ra)
        if ia.size:
            RA = np.diag(ra)[ia] @ self.S.Q
            rows.append([RA, np.zeros((ia.size, nc))] if nc else [RA])
        rb = np.sqrt(np.sum(d.R_B**2, axis=0))
        ib = np.flatnonzero(rb)
        if ib.size:
            Db = np.diag(rb)[ib]
            rows.append([Db @ self.T4, Db @ self.T3] if nc else [Db @ self.T4])
        return cp.bmat(rows)

    def _lmi(self, R):
        """eq. (22) / (32): the norm bound with Λ = ηI on the paper's sector layout (Θᵀ)."""
        L0 = sector(self.W0, self.alpha, published=True)
        if R is None:
            return L0  # Corollary 1
        Mx, Y = uncertainty_blocks(self.M, R, self.alpha, published=True)
        MMt = self.M @ self.M.T  # Θ is a rotation: (Θᵀ ⊗ M)(Θᵀ ⊗ M)ᵀ = I₂ ⊗ M Mᵀ exactly
        return norm_bound_lmi(L0, Mx, Y, self.eta, eye_kron(MMt, self.alpha))

    def positivity(self) -> list:
        return [self.S.pos] + ([self.Cb.pos] if self.Cb else [])

    def normalisation(self) -> list:
        """P ≽ I in real form, block by block."""
        return [sym(p) >> np.eye(p.shape[0]) for p in self.positivity()]

    def gain_constraints(self, gain_bound: float | None) -> list:
        """Sufficient convex bound ‖[[D_C, C_C], [B_C, A_C]]‖₂ <= g: ‖T‖₂ <= g·gain_scale."""
        import cvxpy as cp

        if gain_bound is None:
            return []
        return [cp.sigma_max(self.T) <= gain_bound * gain_scale(self.plant, self.order)]

    def objective(self, kind: str):
        """"trace": trace P (the paper's); "trace+gain": trace P + ‖T‖_F.

        The vertex LMIs are linear in T, so without the gain term the optimal face can be
        unbounded in T and an interior-point solver returns huge gains (‖K‖ ~ 1e6).
        """
        import cvxpy as cp

        obj = sum(cp.trace(p) for p in self.positivity())
        if kind == "trace":
            return obj
        if kind != "trace+gain":
            raise ValueError(f"objective must be 'trace' or 'trace+gain', got {kind!r}")
        return obj + cp.norm(self.T, "fro")

    # numpy evaluation at the current variable values
    def min_eig_P(self) -> float:
        return min(min_eig(np.asarray(p.value)) for p in self.positivity())

    def residual(self) -> tuple[float, float]:
        """(largest eigenvalue of the LMI matrix, smallest eigenvalue of P in real form)."""
        return max_eig(np.asarray(self.lmi.value, dtype=float)), self.min_eig_P()

    def recover(self) -> tuple[Controller, float]:
        """eq. (24) / (34): the controller and ‖T4 Q_S⁻¹ − D_C C‖ + ‖T2 Q_S⁻¹ − B_C C‖."""
        C = self.plant.C
        QS = np.asarray(self.S.Q.value)
        KD = np.asarray(self.T4.value) @ np.linalg.inv(QS)
        if self.exact:
            Ninv = np.linalg.inv(np.asarray(self.Nv.value))
            D_C = np.asarray(self.Yv.value) @ Ninv
        else:
            Cp = np.linalg.pinv(C)
            D_C = KD @ Cp
        res = float(np.linalg.norm(KD - D_C @ C))
        if not self.order:
            return Controller.static(D_C), res
        QCinv = np.linalg.inv(np.asarray(self.Cb.Q.value))
        A_C = np.asarray(self.T1.value) @ QCinv
        C_C = np.asarray(self.T3.value) @ QCinv
        KB = np.asarray(self.T2.value) @ np.linalg.inv(QS)
        B_C = np.asarray(self.Zv.value) @ Ninv if self.exact else KB @ Cp
        res += float(np.linalg.norm(KB - B_C @ C))
        return Controller(A_C, B_C, C_C, D_C), res

    def values(self) -> dict:
        out = {"P_S": self.S.value(), "T4": np.asarray(self.T4.value)}
        if self.order:
            out.update(P_C=self.Cb.value(), T1=np.asarray(self.T1.value),
                       T2=np.asarray(self.T2.value), T3=np.asarray(self.T3.value))
        if self.eta is not None and self.eta.value is not None:
            out["eta"] = float(self.eta.value)
        return out


def recover_into(lmi: PaperLMI, result: DesignResult) -> None:
    """eq. (24) / (34) (or exact recovery) into ``result`` if the LMI held."""
    if result.status != "feasible":
        return
    try:
        result.controller, result.recovery_residual = lmi.recover()
        result.values = lmi.values()
    except np.linalg.LinAlgError as exc:
        result.status = "solver_error"
        result.warn(f"recovery failed: {exc}")


def _design_paper(plant: IntervalPlant, order: int, opts: DesignOptions,
                  exact: bool) -> DesignResult:
    import cvxpy as cp

    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(opts.solver)
    dp = shifted_plant(plant, opts.stability_margin)
    margin = opts.lmi_margin
    objective = opts.lmi_objective or "feasibility"
    if objective not in ("trace", "feasibility"):
        raise ValueError(f"lmi_objective must be 'trace' or 'feasibility' for the paper's "
                         f"method, got {objective!r}")
    lmi = PaperLMI(dp, order, exact=exact)
    solved = lmi.lmi_compressed if opts.compressed else lmi.lmi
    size = solved.shape[0]
    cons = [*lmi.constraints, sym(solved) << -margin * np.eye(size), *lmi.normalisation(),
            *lmi.gain_constraints(opts.gain_bound)]
    if lmi.eta is not None:
        cons.append(lmi.eta >= margin)
    if objective == "trace":
        obj = sum(cp.trace(p) for p in lmi.positivity()) + (lmi.eta if lmi.eta is not None else 0)
        problem = cp.Problem(cp.Minimize(obj), cons)
    else:
        problem = cp.Problem(cp.Minimize(0), cons)
    opts.say(f"{'exact' if exact else 'paper'}: solving an LMI of size {size} ({solver})")
    sol = solve_problem(problem, solver)
    result = DesignResult(
        method="exact" if exact else "paper", order=order, status="solver_error",
        controller=None, solver=solver, solver_status=sol.status, margin=margin,
        normalisation="P >= I (real form)", objective=objective, problem=problem,
        warnings=output_matrix_warnings(plant.C, exact), alpha_design=dp.alpha,
    )
    result.details.update(lmi_size=lmi.lmi.shape[0], solved_size=size,
                          form="compressed (same feasible set)" if opts.compressed
                          else "published")
    if lmi.S.solved and not sol.failed:
        try:
            result.lmi_residual, result.min_eig_P = lmi.residual()
        except (np.linalg.LinAlgError, TypeError, ValueError):
            pass
    result.status = lmi_status(sol.status, result.lmi_residual, result.min_eig_P)
    recover_into(lmi, result)
    finish_controller(result, opts)
    result.seconds_compile, result.seconds_solve = sol.seconds_compile, sol.seconds_solve
    result.seconds = time.perf_counter() - t0
    return result


@register("paper")
def design_paper(plant: IntervalPlant, order: int, opts: DesignOptions | None = None,
                 **kwargs) -> DesignResult:
    """Solve the paper's LMI (Theorem 1, Theorem 2 or Corollary 1) and recover the controller.

    ``lmi_objective``: "feasibility" (default, as the paper) or "trace" (min trace P + η).
    ``stability_margin`` δ uses the sector of α + 2δ/π; ``gain_bound`` adds a sufficient
    bound on ‖T‖₂.  Verification is done by :func:`folmi.design`, not here.
    """
    return _design_paper(plant, order, resolve(opts, kwargs), exact=False)


@register("exact")
def design_exact(plant: IntervalPlant, order: int, opts: DesignOptions | None = None,
                 **kwargs) -> DesignResult:
    """The paper's LMI with C Q_S = N C, T4 = Y C, T2 = Z C: exact recovery (remedy 1)."""
    return _design_paper(plant, order, resolve(opts, kwargs), exact=True)
