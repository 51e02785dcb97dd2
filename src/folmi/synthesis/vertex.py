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
add the most violated.  With Clarabel (the default) each round's SDP is passed to the solver
directly (:class:`_Direct`, the decision variables as one vector z and every matrix as
c + Σ z_j G_j): CVXPY's compilation of the vertex LMIs took 80-95 % of this method's time.
The CVXPY problem is still built, for researchers to extend, and holds the solution.
"""

from __future__ import annotations

import time

import numpy as np

from ..lmi import (
    LyapunovParam,
    check_solver,
    max_eigs,
    positivity_matrix,
    q_matrix,
    region_size,
    sector,
    solve_problem,
    sym,
)
from ..models import IntervalPlant, augmented
from ..stability import matignon_margins
from .common import (
    check_vertex_count,
    finish_controller,
    gain_scale,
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


_CLARABEL_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
                    "PrimalInfeasible": "infeasible", "DualInfeasible": "unbounded",
                    "AlmostPrimalInfeasible": "infeasible_inaccurate",
                    "AlmostDualInfeasible": "unbounded_inaccurate",
                    "MaxIterations": "user_limit", "MaxTime": "user_limit"}


class _Direct:
    """The vertex method's SDP in one parameter vector z, for Clarabel called directly.

    z holds X_S and X_C (:class:`~folmi.lmi.LyapunovParam`: upper triangles, and the skew
    parts for α < 1), then T4 (or Y with T4 = Y C), T3, T2 (or Z with T2 = Z C), T1 and N
    (``exact``), row by row: exactly the free entries of :class:`PaperLMI`'s CVXPY
    variables once their structure constraints (X_I skew) are solved.  The problem is the
    same: minimise Σ tr(real form of X) (+ ‖T‖_F) subject to
    Sym(sector(Â_v Q + B̂_v T)) ≼ −margin·I at the active vertices, real form of X ≽ I per
    block, ‖T‖₂ <= g·gain_scale, C Q_S = N C (exact).  Every matrix is c + Σ z_j G_j, read
    off at z = 0 and at the unit vectors; the solution is written into the CVXPY variables,
    so recovery and re-checks are those of the CVXPY path.
    """

    def __init__(self, lmi: PaperLMI, Ah: np.ndarray, Bh: np.ndarray, margin: float,
                 objective: str, gain_bound: float | None):
        dp, nc = lmi.plant, lmi.order
        self.lmi, self.Ah, self.Bh, self.margin = lmi, Ah, Bh, margin
        self.alpha, n, l, m = dp.alpha, dp.n, dp.l, dp.m
        self.pS = LyapunovParam(n, self.alpha)
        self.pC = LyapunovParam(nc, self.alpha) if nc else None
        shapes = [("XS", (self.pS.p,))] + ([("XC", (self.pC.p,))] if nc else [])
        shapes.append(("Y", (l, m)) if lmi.exact else ("T4", (l, n)))
        if nc:
            shapes += [("T3", (l, nc)), ("Z", (nc, m)) if lmi.exact else ("T2", (nc, n)),
                       ("T1", (nc, nc))]
        if lmi.exact:
            shapes.append(("N", (m, m)))
        self.slices, k = {}, 0
        for name, shape in shapes:
            size = int(np.prod(shape))
            self.slices[name] = (slice(k, k + size), shape)
            k += size
        self.p = k
        self.C = np.asarray(dp.C, dtype=float)
        self.objective, self.cache = objective, {}
        from ..lmi.affine import affine_data, symm_first

        self._affine, self._symm = affine_data, symm_first
        eye = np.eye(self.p)
        self.trace = np.array([sum(np.trace(positivity_matrix(X)).real
                                   for X in self._blocks(e)) for e in eye])
        self.fixed = [self._psd(lambda z, _i, b=b: self._normalised(z, b))
                      for b in range(1 + bool(nc))]  # real form of X ≽ I, block by block
        if gain_bound is not None:
            g = gain_bound * gain_scale(dp, nc)
            a, b = self.T(np.zeros(self.p)).shape
            self.fixed.append(self._psd(lambda z, _i: np.block(
                [[g * np.eye(a), self.T(z)], [self.T(z).T, g * np.eye(b)]])[None]))
        self.Qb = np.stack([self.Q(e) for e in eye])  # Q(z) = Σ z_j Qb_j
        self.Tb = np.stack([self.T(e) for e in eye])  # T(z) = Σ z_j Tb_j
        self.Tmap = self.Tb.reshape(self.p, -1).T  # vec T = Tmap z
        if lmi.exact:  # C Q_S − N C = 0
            E = np.stack([(self.C @ self._QS(e) - self.get(e, "N") @ self.C).ravel()
                          for e in eye], axis=-1)
            self.eq = E
        else:
            self.eq = None

    # --- z and the variables -----------------------------------------------------------
    def get(self, z: np.ndarray, name: str) -> np.ndarray:
        sl, shape = self.slices[name]
        return z[sl].reshape(shape)

    def _blocks(self, z: np.ndarray) -> list[np.ndarray]:
        out = [self.pS.X(self.get(z, "XS"))]
        if self.pC is not None:
            out.append(self.pC.X(self.get(z, "XC")))
        return out

    def _normalised(self, z: np.ndarray, b: int) -> np.ndarray:
        P = positivity_matrix(self._blocks(z)[b])
        return (P - np.eye(P.shape[0]))[None]

    def _QS(self, z: np.ndarray) -> np.ndarray:
        return q_matrix(self._blocks(z)[0], self.alpha)

    def Q(self, z: np.ndarray) -> np.ndarray:
        Qs = [q_matrix(X, self.alpha) for X in self._blocks(z)]
        if len(Qs) == 1:
            return Qs[0]
        n, nc = Qs[0].shape[0], Qs[1].shape[0]
        return np.block([[Qs[0], np.zeros((n, nc))], [np.zeros((nc, n)), Qs[1]]])

    def parts(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """T4, T3, T2, T1 at z (T4 = Y C, T2 = Z C with ``exact``)."""
        out = {"T4": self.get(z, "Y") @ self.C if self.lmi.exact else self.get(z, "T4")}
        if self.pC is not None:
            out["T3"] = self.get(z, "T3")
            out["T2"] = self.get(z, "Z") @ self.C if self.lmi.exact else self.get(z, "T2")
            out["T1"] = self.get(z, "T1")
        return out

    def T(self, z: np.ndarray) -> np.ndarray:
        t = self.parts(z)
        if self.pC is None:
            return t["T4"]
        return np.block([[t["T4"], t["T3"]], [t["T2"], t["T1"]]])

    def _psd(self, f) -> tuple[np.ndarray, np.ndarray]:
        c, G = self._affine(f, self.p, None)
        return self._symm(c[0]), self._symm(G[0])

    def vertex_psd(self, vertices: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
        """(c, G) of −Sym(sector(Â_v Q + B̂_v T)) − margin·I ≽ 0 for each vertex: the map
        is linear in z, so G_j is the sector matrix of Â_v Q(e_j) + B̂_v T(e_j)."""
        new = [v for v in vertices if v not in self.cache]
        if new:
            W = self.Ah[new][:, None] @ self.Qb[None] + self.Bh[new][:, None] @ self.Tb[None]
            L = sym(sector(W, self.alpha))  # (V, p, s, s)
            c = -self.margin * np.eye(L.shape[-1])
            for v, Lv in zip(new, L, strict=True):
                self.cache[v] = (c, -np.moveaxis(Lv, 0, -1))
        return [self.cache[v] for v in vertices]

    # --- one solve ---------------------------------------------------------------------
    def solve(self, active: list[int]) -> tuple[np.ndarray | None, str, float]:
        """(z or None, status as CVXPY names it, solve seconds) on the active vertices."""
        import clarabel
        import scipy.sparse as sps

        from ..lmi.affine import _svec_index

        gain = self.objective == "trace+gain"
        nx = self.p + (1 if gain else 0)
        rows_A, rows_b, cones = [], [], []
        if self.eq is not None:
            A = np.zeros((self.eq.shape[0], nx))
            A[:, :self.p] = self.eq
            rows_A.append(A)
            rows_b.append(np.zeros(self.eq.shape[0]))
            cones.append(clarabel.ZeroConeT(self.eq.shape[0]))
        for c, G in self.vertex_psd(active) + self.fixed:
            i, j, w = _svec_index(c.shape[0])  # s = svec(c + G z) = b − A x
            A = np.zeros((len(i), nx))
            A[:, :self.p] = -G[i, j, :] * w[:, None]
            rows_A.append(A)
            rows_b.append(c[i, j] * w)
            cones.append(clarabel.PSDTriangleConeT(c.shape[0]))
        q = np.zeros(nx)
        q[:self.p] = self.trace
        if gain:  # (τ, vec T) in the second-order cone
            A = np.zeros((1 + self.Tmap.shape[0], nx))
            A[0, self.p] = -1.0
            A[1:, :self.p] = -self.Tmap
            rows_A.append(A)
            rows_b.append(np.zeros(A.shape[0]))
            cones.append(clarabel.SecondOrderConeT(A.shape[0]))
            q[self.p] = 1.0
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        solver = clarabel.DefaultSolver(sps.csc_matrix((nx, nx)), q,
                                        sps.csc_matrix(np.vstack(rows_A)),
                                        np.concatenate(rows_b), cones, settings)
        sol = solver.solve()
        status = _CLARABEL_STATUS.get(str(sol.status), "")
        x = np.asarray(sol.x, dtype=float)
        seconds = float(getattr(sol, "solve_time", 0.0) or 0.0)
        if not status or not np.all(np.isfinite(x)):
            return None, "", seconds  # the caller falls back to CVXPY
        if status.startswith(("infeasible", "unbounded")):
            return None, status, seconds
        return x[:self.p], status, seconds

    def write(self, z: np.ndarray) -> None:
        """The solution into :class:`PaperLMI`'s CVXPY variables."""
        lmi = self.lmi
        for block, X in zip([lmi.S, lmi.Cb], self._blocks(z), strict=False):
            block.XR.value = np.real(X)
            if block.XI is not None:
                block.XI.value = np.imag(X)
        if lmi.exact:
            lmi.Yv.value = self.get(z, "Y")
            lmi.Nv.value = self.get(z, "N")
            if self.pC is not None:
                lmi.Zv.value = self.get(z, "Z")
        else:
            lmi.T4.value = self.get(z, "T4")
            if self.pC is not None:
                lmi.T2.value = self.get(z, "T2")
        if self.pC is not None:
            lmi.T3.value = self.get(z, "T3")
            lmi.T1.value = self.get(z, "T1")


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

    def problem_of(vertices: list[int]):
        for v in vertices:
            if v not in cons_of:
                L = sector(Ah[v] @ lmi.Q + Bh[v] @ lmi.T, alpha)
                cons_of[v] = sym(L) << -margin * np.eye(size)
        return cp.Problem(goal, base + [cons_of[v] for v in vertices])

    direct = _Direct(lmi, Ah, Bh, margin, objective, opts.gain_bound) \
        if solver == "CLARABEL" and opts.direct is not False else None
    status, t_comp, t_solve, per, problem = "not run", 0.0, 0.0, None, None
    rounds, solved_direct = 0, False
    for rounds in range(1, opts.max_rounds + 1):
        z, st = None, ""
        if direct is not None:
            z, st, secs = direct.solve(active)
            t_solve += secs
        if st:  # Clarabel answered: a point, or infeasible / unbounded
            status, solved_direct, problem = st, True, None
            if z is None:
                per = None
                break
            direct.write(z)
        else:  # through CVXPY (another solver, or Clarabel failed on the direct form)
            problem = problem_of(active)
            sol = solve_problem(problem, solver)
            status, t_comp, t_solve = sol.status, t_comp + sol.seconds_compile, \
                t_solve + sol.seconds_solve
            solved_direct = False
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
    if problem is None:  # solved directly: the same problem in CVXPY, for researchers
        problem = problem_of(active)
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
                          vertex_count=dp.vertex_count,
                          formulation="clarabel-direct" if solved_direct else "cvxpy")
    result.seconds_compile, result.seconds_solve = t_comp, t_solve
    result.seconds = time.perf_counter() - t0
    return result
