"""A small cutting-plane engine for affine matrix maps: max t s.t. f(z, v) + t·D ≼ 0 for all v.

f(z, v) is an affine map of a parameter vector z for each member v of a family (vertices
of a box).  The problem is solved on an active set of members, re-checked on all of them
with numpy, and the most violated are added.  With Clarabel the small SDPs are passed to
the solver directly (CVXPY's compilation would dominate); other solvers go through CVXPY.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .check import max_eigs
from .solve import solve_problem

__all__ = ["AffineMap", "Extras", "affine_data", "max_t", "solve_clarabel", "solve_cvxpy",
           "symm_first"]

AffineMap = Callable[[np.ndarray, np.ndarray | None], np.ndarray]



def affine_data(f: AffineMap, p: int, idx) -> tuple[np.ndarray, np.ndarray]:
    """L(z) = c + Σ z_j G_j of an affine matrix map, read off at 0 and the unit vectors."""
    c = f(np.zeros(p), idx)
    G = np.stack([f(np.eye(p)[j], idx) - c for j in range(p)], axis=-1)
    return c, G


@dataclass
class Extras:
    """Constraints besides the family: affine z ↦ matrix ≽ 0, z_i >= 0, A z = b, t <= cap,
    and the objective term −reg‖z[reg_index] − reg_center‖₂."""

    psd: list[Callable[[np.ndarray], np.ndarray]] = field(default_factory=list)
    nonneg: np.ndarray | None = None
    eq: tuple[np.ndarray, np.ndarray] | None = None  # (A, b): A z = b
    t_cap: float | None = None
    reg: float = 0.0
    reg_index: np.ndarray | None = None
    reg_center: np.ndarray | None = None


def _svec_index(s: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clarabel's PSD triangle: upper triangle column by column, off-diagonals × √2."""
    j, i = np.triu_indices(s)  # row-major upper of the transpose = column-major upper
    i, j = j, i
    order = np.lexsort((i, j))
    i, j = i[order], j[order]
    return i, j, np.where(i == j, 1.0, np.sqrt(2.0))


def solve_clarabel(p: int, fam: list, psd: list, ex: Extras):
    """max t (− reg τ) over x = (z, t, τ) by Clarabel directly (no CVXPY compilation).

    fam: (c, G, D) with c + Σ z_j G_j + t D ≼ 0; psd: (c, G) with c + Σ z_j G_j ≽ 0.
    """
    import clarabel
    import scipy.sparse as sps

    nx = p + 1 + (1 if ex.reg else 0)
    blocks_A, blocks_b, cones = [], [], []
    if ex.eq is not None:  # s = b − A x = 0
        Aeq, beq = (np.atleast_2d(np.asarray(ex.eq[0], dtype=float)),
                    np.atleast_1d(np.asarray(ex.eq[1], dtype=float)))
        A = np.zeros((Aeq.shape[0], nx))
        A[:, :p] = Aeq
        blocks_A.append(A)
        blocks_b.append(beq)
        cones.append(clarabel.ZeroConeT(len(beq)))
    for c, G, D in fam:
        i, j, w = _svec_index(c.shape[0])
        A = np.zeros((len(i), nx))
        A[:, :p] = G[i, j, :] * w[:, None]
        A[:, p] = D[i, j] * w
        blocks_A.append(A)
        blocks_b.append(-c[i, j] * w)
        cones.append(clarabel.PSDTriangleConeT(c.shape[0]))
    for c, G in psd:
        i, j, w = _svec_index(c.shape[0])
        A = np.zeros((len(i), nx))
        A[:, :p] = -G[i, j, :] * w[:, None]
        blocks_A.append(A)
        blocks_b.append(c[i, j] * w)
        cones.append(clarabel.PSDTriangleConeT(c.shape[0]))
    lin_A, lin_b = [], []
    if ex.nonneg is not None and len(ex.nonneg):
        A = np.zeros((len(ex.nonneg), nx))
        A[np.arange(len(ex.nonneg)), ex.nonneg] = -1.0
        lin_A.append(A)
        lin_b.append(np.zeros(len(ex.nonneg)))
    if ex.t_cap is not None:
        A = np.zeros((1, nx))
        A[0, p] = 1.0
        lin_A.append(A)
        lin_b.append(np.array([ex.t_cap]))
    if lin_A:
        blocks_A += lin_A
        blocks_b += lin_b
        cones.append(clarabel.NonnegativeConeT(sum(len(x) for x in lin_b)))
    if ex.reg:
        k = len(ex.reg_index)
        A = np.zeros((1 + k, nx))
        A[0, p + 1] = -1.0
        A[1 + np.arange(k), ex.reg_index] = -1.0
        blocks_A.append(A)
        blocks_b.append(np.concatenate([[0.0], -np.asarray(ex.reg_center, dtype=float)]))
        cones.append(clarabel.SecondOrderConeT(1 + k))
    q = np.zeros(nx)
    q[p] = -1.0
    if ex.reg:
        q[p + 1] = ex.reg
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(sps.csc_matrix((nx, nx)), q,
                                    sps.csc_matrix(np.vstack(blocks_A)),
                                    np.concatenate(blocks_b), cones, settings)
    sol = solver.solve()
    status = str(sol.status)
    x = np.asarray(sol.x, dtype=float)
    if status in ("PrimalInfeasible", "DualInfeasible") or not np.all(np.isfinite(x)):
        return None, None, status
    return x[:p], float(x[p]), status


def solve_cvxpy(p: int, fam: list, psd: list, ex: Extras, solver: str):
    """The same problem through CVXPY, for solvers other than Clarabel."""
    import cvxpy as cp

    z, t = cp.Variable(p), cp.Variable()

    def expr(c, G):
        s = c.shape[0]
        E = cp.reshape(G.reshape(s * s, p) @ z + c.ravel(), (s, s), order="C")
        return (E + E.T) / 2

    cons = [expr(c, G) + t * D << 0 for c, G, D in fam]
    cons += [expr(c, G) >> 0 for c, G in psd]
    if ex.nonneg is not None and len(ex.nonneg):
        cons.append(z[ex.nonneg] >= 0)
    if ex.eq is not None:
        cons.append(np.atleast_2d(ex.eq[0]) @ z == np.atleast_1d(ex.eq[1]))
    if ex.t_cap is not None:
        cons.append(t <= ex.t_cap)
    obj = t - (ex.reg * cp.norm(z[ex.reg_index] - ex.reg_center, 2) if ex.reg else 0)
    prob = cp.Problem(cp.Maximize(obj), cons)
    status = solve_problem(prob, solver).status  # inaccuracy is caught by the re-check
    if status.startswith("solver_error") or z.value is None or t.value is None:
        return None, None, status
    return np.asarray(z.value, dtype=float), float(t.value), status


def max_t(
    f: AffineMap,
    p: int,
    extras: Extras,
    solver: str,
    active: list[int],
    score: Callable[[np.ndarray], float] | None = None,
    tmask: np.ndarray | None = None,
    add: int = 8,
    max_rounds: int = 30,
) -> tuple[np.ndarray | None, float, str, list[int]]:
    """max t s.t. sym(f(z, v)) + t·diag(tmask) ≼ 0 for every member v, and ``extras``.

    Cutting planes: solve on ``active``, evaluate f at every member with numpy, add the
    most violated, until the active-set optimum holds for all.  Returns (z, score of z
    re-checked with numpy, solver status, active set); ``score(z)`` defaults to
    −max_v λ_max(sym f(z, v)), the true t when tmask is all ones.
    """
    psd = []
    for g in extras.psd:
        c, G = affine_data(lambda zz, _idx, g=g: g(zz)[None], p, None)
        psd.append((symm_first(c[0]), symm_first(G[0])))
    cache: dict[int, tuple] = {}
    best_z, best_t, status = None, -np.inf, "not run"
    active = list(dict.fromkeys(active)) or [0]
    for _ in range(max_rounds):
        new = [v for v in active if v not in cache]
        if new:
            c, G = affine_data(f, p, np.array(new))
            D = np.diag(np.ones(c.shape[-1]) if tmask is None else tmask)
            for i, v in enumerate(new):
                cache[v] = (symm_first(c[i]), symm_first(G[i]), D)
        fam = [cache[v] for v in active]
        if solver == "CLARABEL":
            zv, tv, status = solve_clarabel(p, fam, psd, extras)
        else:
            zv, tv, status = solve_cvxpy(p, fam, psd, extras, solver)
        if zv is None:
            break
        F = f(zv, None)  # numpy re-check over all members
        if tmask is not None:
            per = max_eigs(F + tv * np.diag(tmask))
            viol = per
        else:
            per = max_eigs(F)
            viol = per + tv
        sc = -float(per.max()) if score is None else score(zv)
        if sc > best_t:
            best_z, best_t = zv, sc
        if viol.max() <= 1e-7 + 1e-4 * abs(tv):
            break  # the active-set optimum holds everywhere
        cand = [int(i) for i in np.argsort(viol)[::-1] if int(i) not in cache]
        if not cand:
            break
        active.extend(cand[:add])
    return best_z, best_t, status, active


def symm_first(M: np.ndarray) -> np.ndarray:
    """Symmetric part over the first two axes."""
    return (M + np.swapaxes(M, 0, 1)) / 2
