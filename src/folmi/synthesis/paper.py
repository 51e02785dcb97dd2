"""Theorems 1 and 2 and Corollary 1 of the paper, with the typos fixed (errata.md).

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

import cvxpy as cp
import numpy as np

from ..models import Controller, IntervalPlant
from ..stability import check_solver, sector_angle, solve_problem, sym
from ..uncertainty import decompose
from .result import DesignResult, lmi_status

__all__ = ["PaperLMI", "design_paper", "output_matrix_warnings", "solve_problem"]


class _Lyap:
    """One Lyapunov block: P (n x n) and Q (eq. 26 corrected) as CVXPY expressions."""

    def __init__(self, n: int, alpha: float, name: str):
        self.n = n
        self.X = cp.Variable((n, n), symmetric=True, name=f"X_{name}")
        self.constraints: list = []
        if alpha < 1:
            self.Y = cp.Variable((n, n), name=f"Y_{name}")
            self.constraints.append(self.Y + self.Y.T == 0)
            theta = sector_angle(alpha)
            self.Q = 2 * (np.cos(theta) * self.X - np.sin(theta) * self.Y)  # rP + r̄P̄
            self.pos = cp.bmat([[self.X, -self.Y], [self.Y, self.X]])
        else:
            self.Y = None
            self.Q = self.X
            self.pos = self.X

    def value_P(self) -> np.ndarray:
        X = np.asarray(self.X.value)
        return X if self.Y is None else X + 1j * np.asarray(self.Y.value)


class PaperLMI:
    """The paper's synthesis LMI for a plant and controller order, as CVXPY expressions.

    Attributes: ``lmi`` (the matrix of (22) or (32)), ``W0``, ``R``, ``M``, the variables
    ``T1..T4``, ``eta``, the Lyapunov blocks ``S`` and ``C`` (``C`` is None for n_c = 0),
    and ``constraints`` (structure only: skewness, exactness).
    """

    def __init__(self, plant: IntervalPlant, order: int, exact: bool = False):
        self.plant, self.order, self.alpha, self.exact = plant, order, plant.alpha, exact
        self.compressed = False
        n, l, m, nc = plant.n, plant.l, plant.m, order
        d = decompose(plant)
        self.decomposition = d
        self.q = d.q
        self.S = _Lyap(n, self.alpha, "S")
        self.Cb = _Lyap(nc, self.alpha, "C") if nc else None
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
        self.W0 = self._W0()
        self.M = self._M()
        self.R = self._R() if self.q else None
        self.lmi = self._lmi(self.R, self.q)
        self.R_compressed, qc = self._R_compressed() if self.q else (None, 0)
        self.lmi_compressed = self._lmi(self.R_compressed, qc)

    # eq. (23) / (33): W0, M, R
    def _W0(self):
        A0, B0 = self.decomposition.A0, self.decomposition.B0
        top = A0 @ self.S.Q + B0 @ self.T4
        if not self.order:
            return top
        return cp.bmat([[top, B0 @ self.T3], [self.T2, self.T1]])

    def _M(self) -> np.ndarray:
        d, n, N = self.decomposition, self.plant.n, self.plant.n + self.order
        M = np.zeros((N, self.q))
        M[:n, : d.A.q] = d.M_A
        M[:n, d.A.q :] = d.M_B
        return M

    def _R(self):
        d, nc = self.decomposition, self.order
        rows = []
        if d.A.q:
            RA = d.R_A @ self.S.Q
            rows.append([RA, np.zeros((d.A.q, nc))] if nc else [RA])
        if d.B.q:
            RB = d.R_B @ self.T4
            rows.append([RB, d.R_B @ self.T3] if nc else [RB])
        return cp.bmat(rows)

    def _R_compressed(self):
        """R̃ with R̃ᵀ R̃ = Rᵀ R: rows D_A^½ Q_S and D_B^½ [T4, T3], zero rows dropped."""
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
        return cp.bmat(rows), ia.size + ib.size

    def _lmi(self, R, q):
        W, N = self.W0, self.plant.n + self.order
        symW = W + W.T
        if self.alpha < 1:  # eq. (22)
            if not q:
                return symW  # Corollary 1
            return cp.bmat([[symW + self.eta * (self.M @ self.M.T), R.T],
                            [R, -self.eta * np.eye(q)]])
        theta = sector_angle(self.alpha)  # eq. (32)
        s, c = np.sin(theta), np.cos(theta)
        skew = W - W.T
        if not q:
            return cp.bmat([[s * symW, c * skew], [-c * skew, s * symW]])  # Corollary 1
        D = s * symW + self.eta * (self.M @ self.M.T)
        Zq = np.zeros((q, N))
        ZNq = np.zeros((N, q))
        Zqq = np.zeros((q, q))
        return cp.bmat([
            [D, c * skew, R.T, ZNq],
            [-c * skew, D, ZNq, R.T],
            [R, Zq, -self.eta * np.eye(q), Zqq],
            [Zq, R, Zqq, -self.eta * np.eye(q)],
        ])

    def positivity(self) -> list:
        return [self.S.pos] + ([self.Cb.pos] if self.Cb else [])

    # numpy evaluation at the current variable values
    def residual(self) -> tuple[float, float]:
        """(largest eigenvalue of the LMI matrix, smallest eigenvalue of P in real form)."""
        L = np.asarray(self.lmi.value, dtype=float)
        mx = float(np.linalg.eigvalsh((L + L.T) / 2)[-1])
        mp = min(float(np.linalg.eigvalsh(np.asarray(p.value))[0]) for p in self.positivity())
        return mx, mp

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
        QC = np.asarray(self.Cb.Q.value)
        QCinv = np.linalg.inv(QC)
        A_C = np.asarray(self.T1.value) @ QCinv
        C_C = np.asarray(self.T3.value) @ QCinv
        KB = np.asarray(self.T2.value) @ np.linalg.inv(QS)
        B_C = np.asarray(self.Zv.value) @ Ninv if self.exact else KB @ Cp
        res += float(np.linalg.norm(KB - B_C @ C))
        return Controller(A_C, B_C, C_C, D_C), res

    def values(self) -> dict:
        out = {"P_S": self.S.value_P(), "T4": np.asarray(self.T4.value)}
        if self.order:
            out.update(P_C=self.Cb.value_P(), T1=self.T1.value, T2=np.asarray(self.T2.value),
                       T3=self.T3.value)
        if self.eta is not None:
            out["eta"] = float(self.eta.value)
        return out


def output_matrix_warnings(C: np.ndarray, exact: bool) -> list[str]:
    """What the shape and rank of C mean for the recovery step (errata: the LMI never sees C)."""
    m, n = C.shape
    rank = np.linalg.matrix_rank(C)
    out = []
    if m > n:
        out.append(f"C has more rows than columns ({m} x {n}): outputs are redundant")
    if rank < m:
        out.append(f"C is rank-deficient (rank {rank} < m = {m}): C+ is not a right inverse")
    if rank < n and not exact:
        out.append(
            f"C ({m} x {n}, rank {rank}) lacks full column rank: the paper's LMI does not "
            "contain C, so the recovered controller (with C+) is not the one the LMI "
            "certified; see recovery_residual and the verification"
        )
    return out


def validate_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise ValueError(f"order must be an integer >= 0, got {order!r}")
    if order < 0:
        raise ValueError(f"order must be >= 0, got {order}")
    return int(order)


def design_paper(
    plant: IntervalPlant,
    order: int,
    solver: str = "CLARABEL",
    margin: float = 1e-3,
    exact: bool = False,
    objective: str = "feasibility",
    compressed: bool = True,
) -> DesignResult:
    """Solve the paper's LMI (Theorem 1, Theorem 2 or Corollary 1) and recover the controller.

    ``objective``: "trace" minimises trace P + η (keeps the point bounded), "feasibility"
    solves the plain feasibility problem as the paper does.  Verification is done by
    :func:`folmi.design`, not here.
    """
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(solver)
    lmi = PaperLMI(plant, order, exact=exact)
    solved = lmi.lmi_compressed if compressed else lmi.lmi
    size = solved.shape[0]
    cons = list(lmi.constraints)
    cons.append(sym(solved) << -margin * np.eye(size))
    for p in lmi.positivity():
        cons.append(sym(p) >> np.eye(p.shape[0]))  # normalisation P ≽ I
    if lmi.eta is not None:
        cons.append(lmi.eta >= margin)
    if objective == "trace":
        obj = sum(cp.trace(p) for p in lmi.positivity()) + (lmi.eta if lmi.eta is not None else 0)
        problem = cp.Problem(cp.Minimize(obj), cons)
    elif objective == "feasibility":
        problem = cp.Problem(cp.Minimize(0), cons)
    else:
        raise ValueError(f"objective must be 'trace' or 'feasibility', got {objective!r}")
    status, t_comp, t_solve = solve_problem(problem, solver)
    method = "exact" if exact else "paper"
    result = DesignResult(
        method=method, order=order, status="solver_error", controller=None, solver=solver,
        solver_status=status, margin=margin, normalisation="P >= I (real form)",
        objective=objective, problem=problem,
        warnings=output_matrix_warnings(plant.C, exact),
    )
    result.extra.update(lmi_size=lmi.lmi.shape[0], solved_size=size,
                        form="compressed (same feasible set)" if compressed else "published")
    have_values = lmi.S.X.value is not None and not status.startswith("solver_error")
    if have_values:
        try:
            result.lmi_residual, result.min_eig_P = lmi.residual()
        except (np.linalg.LinAlgError, TypeError, ValueError):
            have_values = False
    result.status = lmi_status(status, result.lmi_residual, result.min_eig_P)
    if result.status == "feasible":
        try:
            result.controller, result.recovery_residual = lmi.recover()
            result.values = lmi.values()
        except np.linalg.LinAlgError as exc:
            result.status = "solver_error"
            result.warnings.append(f"recovery failed: {exc}")
    result.seconds_compile, result.seconds_solve = t_comp, t_solve
    result.seconds = time.perf_counter() - t0
    return result
