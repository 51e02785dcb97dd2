"""Method "iterative": local search over (controller, Lyapunov matrix) by LMIs (errata
remedy 4); every iterate is re-checked with numpy.

A_cl = Â + B̂ K Ĉ with K = [[D_C, C_C], [B_C, A_C]] (eq. 20) is affine in the controller,
and the Lemma 2 / Lemma 3 matrix L(A_cl, X) (eq. 13, 16) is affine in A_cl and in X.  So

- P-step (controller fixed): max t s.t. L(A_cl,v, X) ≼ −tI at every vertex v,
  I ≼ X ≼ κI (full X; the normalisation bounds the condition number, so t < 0 still
  measures how far the loop is from a certificate instead of letting X go singular);
- K-step (X fixed): max t s.t. L(Â_v + B̂_v K Ĉ, X) ≼ −tI at every vertex, ‖K‖₂ <= bound;
- joint step: both at once on a convex inner approximation of the bilinear term
  (Young's inequality, see :meth:`_Problem.joint_step`), used when alternating stalls.

Each step keeps the previous point feasible, so t never decreases; t > 0 is a common-X
vertex certificate.  All steps use cutting planes over the vertices (solve on a few,
re-check all with numpy, add the most violated); boxes with more than ``vertex_limit``
vertices use the norm bound with a diagonal multiplier (what ``folmi.verify`` uses
there) and plain alternation.  The start is the best of: user-given controllers
(``initial``), one-shot methods, and a cheap Nelder–Mead search for a controller that is
Matignon-stable at the vertices; a few of them are screened by a P-step.  The loop stops
when t > 0 (with the sector of α' = α + 2δ/π for ``stability_margin`` δ), when t stalls,
or at ``max_iter`` / ``time_limit``.  With Clarabel the small SDPs are passed to the
solver directly (CVXPY's compilation would dominate); other solvers go through CVXPY.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.optimize import minimize

from ..models import Controller, IntervalMatrix, IntervalPlant
from ..stability import (
    DEFAULT_VERTEX_LIMIT,
    check_solver,
    lmi_matrices,
    max_eigs,
    norm_bound_matrix,
    positivity_matrix,
    q_matrix,
    sector_angle,
)
from ..uncertainty import decompose
from .paper import validate_order
from .result import DesignResult
from .vertex import (
    Progress,
    augmented,
    controller_from_matrix,
    controller_matrix,
    finish_controller,
    pad_controller,
    sector_np,
    shifted_plant,
)

__all__ = ["design_iterative", "seed_search", "surrogate"]

CERTIFY_T = 1e-4  # t (with X ≽ I) at which the loop stops as certified; any t > 0 certifies
KAPPA = 1e4  # condition bound of the normalisation I ≼ X ≼ κI
DEFAULT_SEARCH_BOUND = 1e4  # ‖K‖₂ bound used when no gain_bound is given

AffineMap = Callable[[np.ndarray, np.ndarray | None], np.ndarray]


# ------------------------------------------------------------ Matignon surrogate
def surrogates(Acl: np.ndarray, alpha: float, scale: float = 1.0) -> np.ndarray:
    """Continuous stand-in for −(Matignon margin) of each matrix of a stack (K,).

    −sin(μ) ρ/(scale + ρ) per eigenvalue (μ its margin clipped to ±π/2, ρ = |λ|): the angle
    margin for large eigenvalues, the signed distance to the unstable cone near the origin
    (a real eigenvalue at −10⁻⁹ has μ = π − απ/2 but is nearly unstable).  < 0 iff stable.
    """
    if Acl.shape[-1] == 0:
        return np.full(Acl.shape[0], -1.0)
    eig = np.linalg.eigvals(Acl)
    rho = np.abs(eig)
    mu = np.clip(np.abs(np.angle(eig)) - alpha * np.pi / 2, -np.pi / 2, np.pi / 2)
    return (-np.sin(mu) * rho / (scale + rho)).max(axis=-1)


def surrogate(Acl: np.ndarray, alpha: float, scale: float = 1.0) -> float:
    """max of :func:`surrogates`: < 0 iff every matrix of the stack is stable."""
    return float(surrogates(Acl, alpha, scale).max())


class _Members:
    """Closed-loop data of a set of plant members: Â, B̂ (stacks), Ĉ."""

    def __init__(self, As: np.ndarray, Bs: np.ndarray, C: np.ndarray, nc: int):
        self.As, self.Bs, self.C, self.nc = As, Bs, C, nc
        self.Ah, self.Bh, self.Ch = augmented(As, Bs, C, nc)

    def __len__(self) -> int:
        return len(self.As)

    def closed_loop(self, K: np.ndarray, idx=None) -> np.ndarray:
        if idx is None:
            return self.Ah + self.Bh @ (K @ self.Ch)
        return self.Ah[idx] + self.Bh[idx] @ (K @ self.Ch)


def _members(plant: IntervalPlant, nc: int, vertex_limit: int, seed: int) -> _Members:
    """All vertices if 2^k <= vertex_limit, else random vertices and interior samples."""
    if plant.vertex_count <= vertex_limit:
        As, Bs = plant.vertices()
    else:
        rng = np.random.default_rng(seed)
        signs = rng.choice([-1.0, 1.0], size=(2048, plant.uncertain_entries))
        Av, Bv = plant.members_from_signs(signs)
        Asm, Bsm = plant.sample(512, rng)
        As, Bs = np.concatenate([Av, Asm]), np.concatenate([Bv, Bsm])
    return _Members(As, Bs, plant.C, nc)


def plant_scale(plant: IntervalPlant) -> float:
    """A magnitude for eigenvalues of the loop: 0.2 max(1, ‖A0‖₂)."""
    return 0.2 * max(1.0, float(np.linalg.norm(plant.nominal()[0], 2)))


def seed_search(
    plant: IntervalPlant,
    order: int,
    bound: float = DEFAULT_SEARCH_BOUND,
    starts: Sequence[Controller] = (),
    restarts: int = 3,
    seed: int = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    members: _Members | None = None,
    maxfev: int | None = None,
) -> tuple[Controller, float]:
    """Nelder–Mead on :func:`surrogate` over a growing subset of the vertices, from K = 0,
    the given controllers and ``restarts`` random points; returns (best, its surrogate on
    all members).  Lower orders are searched first and padded with decoupled stable modes;
    order >= 2 only polishes the padded order-1 result.
    """
    l, m, alpha = plant.l, plant.m, plant.alpha
    scale = plant_scale(plant)
    if order >= 1:  # the best lower-order controller, padded, is a start too
        low, _ = seed_search(plant, min(order - 1, 1), bound,
                             [s for s in starts if s.order < order], restarts, seed,
                             vertex_limit, maxfev=maxfev)
        starts = [*starts, low]
        if order >= 2:
            restarts, maxfev = 0, maxfev or 200
    mem = members or _members(plant, order, vertex_limit, seed)
    rng = np.random.default_rng(seed)
    shape = (l + order, m + order)
    p = shape[0] * shape[1]
    A0, B0 = plant.nominal()
    spread = max(1.0, np.linalg.norm(A0, 2)) / max(np.linalg.norm(B0, 2)
                                                   * np.linalg.norm(plant.C, 2), 1e-6)
    x0s = [np.zeros(p)]
    for c in starts:
        if c.order <= order and c.D_C.shape == (l, m):
            x0s.append(controller_matrix(pad_controller(c, order, _pole(plant))).ravel())
    x0s += [rng.normal(scale=spread, size=p) for _ in range(restarts)]
    subset = list(rng.permutation(len(mem))[: min(24, len(mem))])
    full = np.arange(len(mem))
    good = -0.3 * np.sin(min(np.pi / 2, np.pi - alpha * np.pi / 2))  # early stop

    def value(z: np.ndarray, idx) -> float:
        K = z.reshape(shape)
        nK = np.linalg.norm(K, 2)
        pen = max(0.0, nK / bound - 1.0) * 10.0 + 0.01 * nK / spread  # moderate gains
        return surrogate(mem.closed_loop(K, idx), alpha, scale) + pen

    fev = maxfev or int(np.clip(60 * p, 200, 800))
    best_z, best_f = x0s[0], value(x0s[0], full)
    for x0 in x0s:
        z = x0
        for _ in range(3):  # grow the subset with the worst members at z
            res = minimize(value, z, args=(subset,), method="Nelder-Mead",
                           options={"maxfev": fev, "xatol": 1e-6, "fatol": 1e-7,
                                    "adaptive": p > 4})
            z = res.x
            per = surrogates(mem.closed_loop(z.reshape(shape)), alpha, scale)
            new = [int(i) for i in np.argsort(per)[::-1][:8] if int(i) not in subset]
            if not new:
                break
            subset.extend(new)
        f = value(z, full)
        if f < best_f:
            best_z, best_f = z, f
        if best_f < good:
            break
    return controller_from_matrix(best_z.reshape(shape), l, m), float(best_f)


def _pole(plant: IntervalPlant) -> float:
    A0, _ = plant.nominal()
    return -max(1.0, float(np.abs(np.linalg.eigvals(A0)).max()) if plant.n else 1.0)


# ------------------------------------------------------------ cutting-plane LMI engine
def _affine_data(f: AffineMap, p: int, idx) -> tuple[np.ndarray, np.ndarray]:
    """L(z) = c + Σ z_j G_j of an affine matrix map, read off at 0 and the unit vectors."""
    c = f(np.zeros(p), idx)
    G = np.stack([f(np.eye(p)[j], idx) - c for j in range(p)], axis=-1)
    return c, G


@dataclass
class _Extras:
    """Constraints besides the family: affine z ↦ matrix ≽ 0, z_i >= 0, t <= cap, and the
    objective term −reg‖z[reg_index] − reg_center‖₂."""

    psd: list[Callable[[np.ndarray], np.ndarray]] = field(default_factory=list)
    nonneg: np.ndarray | None = None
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


def _solve_clarabel(p: int, fam: list, psd: list, ex: _Extras):
    """max t (− reg τ) over x = (z, t, τ) by Clarabel directly (no CVXPY compilation).

    fam: (c, G, D) with c + Σ z_j G_j + t D ≼ 0; psd: (c, G) with c + Σ z_j G_j ≽ 0.
    """
    import clarabel
    import scipy.sparse as sps

    nx = p + 1 + (1 if ex.reg else 0)
    blocks_A, blocks_b, cones = [], [], []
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


def _solve_cvxpy(p: int, fam: list, psd: list, ex: _Extras, solver: str):
    """The same problem through CVXPY, for solvers other than Clarabel."""
    z, t = cp.Variable(p), cp.Variable()

    def expr(c, G):
        s = c.shape[0]
        E = cp.reshape(G.reshape(s * s, p) @ z + c.ravel(), (s, s), order="C")
        return (E + E.T) / 2

    cons = [expr(c, G) + t * D << 0 for c, G, D in fam]
    cons += [expr(c, G) >> 0 for c, G in psd]
    if ex.nonneg is not None and len(ex.nonneg):
        cons.append(z[ex.nonneg] >= 0)
    if ex.t_cap is not None:
        cons.append(t <= ex.t_cap)
    obj = t - (ex.reg * cp.norm(z[ex.reg_index] - ex.reg_center, 2) if ex.reg else 0)
    prob = cp.Problem(cp.Maximize(obj), cons)
    try:
        with warnings.catch_warnings():  # inaccuracy is caught by the numpy re-check
            warnings.simplefilter("ignore")
            prob.solve(solver=solver)
        status = str(prob.status)
    except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
        return None, None, f"solver_error: {exc}".splitlines()[0]
    if z.value is None or t.value is None:
        return None, None, status
    return np.asarray(z.value, dtype=float), float(t.value), status


def _max_t(
    f: AffineMap,
    p: int,
    extras: _Extras,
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
        c, G = _affine_data(lambda zz, _idx, g=g: g(zz)[None], p, None)
        psd.append((_symm(c[0]), _symm(G[0])))
    cache: dict[int, tuple] = {}
    best_z, best_t, status = None, -np.inf, "not run"
    active = list(dict.fromkeys(active)) or [0]
    for _ in range(max_rounds):
        new = [v for v in active if v not in cache]
        if new:
            c, G = _affine_data(f, p, np.array(new))
            D = np.diag(np.ones(c.shape[-1]) if tmask is None else tmask)
            for i, v in enumerate(new):
                cache[v] = (_symm(c[i]), _symm(G[i]), D)
        fam = [cache[v] for v in active]
        if solver == "CLARABEL":
            zv, tv, status = _solve_clarabel(p, fam, psd, extras)
        else:
            zv, tv, status = _solve_cvxpy(p, fam, psd, extras, solver)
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


def _symm(M: np.ndarray) -> np.ndarray:
    """Symmetric part over the first two axes."""
    return (M + np.swapaxes(M, 0, 1)) / 2


class _Lyap:
    """X (real symmetric, or Hermitian X_R + i X_I for α < 1) from a parameter vector."""

    def __init__(self, N: int, alpha: float):
        self.N, self.complex = N, alpha < 1
        self.iu = np.triu_indices(N)
        self.ius = np.triu_indices(N, 1)
        self.p = len(self.iu[0]) + (len(self.ius[0]) if self.complex else 0)

    def X(self, z: np.ndarray) -> np.ndarray:
        N, k = self.N, len(self.iu[0])
        XR = np.zeros((N, N))
        XR[self.iu] = z[:k]
        XR = XR + np.triu(XR, 1).T
        if not self.complex:
            return XR
        XI = np.zeros((N, N))
        XI[self.ius] = z[k:]
        return XR + 1j * (XI - XI.T)

    def z(self, X: np.ndarray) -> np.ndarray:
        out = [np.real(X)[self.iu]]
        if self.complex:
            out.append(np.imag(X)[self.ius])
        return np.concatenate(out)

    def bounds(self, kappa: float = KAPPA) -> list[Callable[[np.ndarray], np.ndarray]]:
        """I ≼ X ≼ κI in real form, as affine maps of z that must be ≽ 0."""
        p = self.p
        pos = lambda z: positivity_matrix(self.X(z[:p]))  # noqa: E731
        return [lambda z: pos(z) - np.eye(pos(z).shape[0]),
                lambda z: kappa * np.eye(pos(z).shape[0]) - pos(z)]


def _gain_lmi(K: np.ndarray, bound: float) -> np.ndarray:
    """[[gI, K], [Kᵀ, gI]] ≽ 0 ⟺ ‖K‖₂ <= g."""
    a, b = K.shape
    return np.block([[bound * np.eye(a), K], [K.T, bound * np.eye(b)]])


# ------------------------------------------------------------ the two steps
class _Problem:
    """Data of the alternation for one plant (α' already applied) and order."""

    def __init__(self, plant: IntervalPlant, order: int, vertex_limit: int, solver: str):
        self.plant, self.order, self.alpha, self.solver = plant, order, plant.alpha, solver
        self.l, self.m, self.N = plant.l, plant.m, plant.n + order
        self.shape = (self.l + order, self.m + order)
        self.pK = self.shape[0] * self.shape[1]
        self.lyap = _Lyap(self.N, self.alpha)
        self.mode = "vertex" if plant.vertex_count <= vertex_limit else "norm-bound"
        if self.mode == "vertex":
            As, Bs = plant.vertices()
            self.mem = _Members(As, Bs, plant.C, order)
        else:
            d = decompose(plant)
            self.mem = _Members(d.A0[None], d.B0[None], plant.C, order)
            N, n, q = self.N, plant.n, d.q
            self.M = np.zeros((N, q))
            self.M[:n, : d.A.q] = d.M_A
            self.M[:n, d.A.q:] = d.M_B
            self.R0 = np.zeros((q, N))
            self.R0[: d.A.q, :n] = d.R_A
            self.Rb = np.zeros((q, self.shape[0]))
            self.Rb[d.A.q:, : self.l] = d.R_B
            self.q = q
            self.nlam = q if self.alpha < 1 else 2 * q
        self.active_P: list[int] = []
        self.active_K: list[int] = []

    def K(self, z: np.ndarray) -> np.ndarray:
        return z[: self.pK].reshape(self.shape)

    def _R(self, K: np.ndarray) -> np.ndarray:
        return self.R0 + self.Rb @ K @ self.mem.Ch  # R_cl = [[R_A, 0], [R_B D_C C, R_B C_C]]

    def lmi(self, K: np.ndarray, X: np.ndarray, lam: np.ndarray | None, idx) -> np.ndarray:
        """The certificate matrices at (K, X[, Λ]) for the members idx (None: all)."""
        if self.mode == "vertex":
            return lmi_matrices(self.mem.closed_loop(K, idx), X, self.alpha)
        A0 = self.mem.closed_loop(K)[0]
        return norm_bound_matrix(A0, self.M, self._R(K), X, lam, self.alpha)[None]

    def p_step(self, K: np.ndarray):
        """max t over X (and Λ) with K fixed; (X, Λ, t)."""
        pX = self.lyap.p
        nl = 0 if self.mode == "vertex" else self.nlam

        def f(z, idx):
            lam = z[pX:] if nl else None
            return self.lmi(K, self.lyap.X(z[:pX]), lam, idx)

        if not self.active_P:
            self.active_P = self._worst(K, 8)
        ex = _Extras(psd=self.lyap.bounds(),
                     nonneg=np.arange(pX, pX + nl) if nl else None)
        zv, t, status, self.active_P = _max_t(f, pX + nl, ex, self.solver, self.active_P)
        if zv is None:
            return None, None, -np.inf, status
        return self.lyap.X(zv[:pX]), (zv[pX:] if nl else None), t, status

    def k_step(self, X: np.ndarray, K0: np.ndarray, bound: float, reg: float):
        """max t − reg‖K − K0‖_F over K (and Λ) with X fixed; (K, t)."""
        pK = self.pK
        nl = 0 if self.mode == "vertex" else self.nlam

        def f(z, idx):
            return self.lmi(self.K(z), X, z[pK:] if nl else None, idx)

        ex = _Extras(psd=[lambda z: _gain_lmi(self.K(z), bound)], t_cap=1.0,
                     nonneg=np.arange(pK, pK + nl) if nl else None,
                     reg=reg, reg_index=np.arange(pK), reg_center=K0.ravel())
        if not self.active_K:
            self.active_K = list(self.active_P) or self._worst(K0, 8)
        zv, t, status, self.active_K = _max_t(f, pK + nl, ex, self.solver, self.active_K)
        if zv is None:
            return None, -np.inf, status
        return self.K(zv), t, status

    def true_t(self, K: np.ndarray, X: np.ndarray) -> float:
        """−max over all vertices of λ_max L(A_cl,v(K), X), numpy (vertex mode)."""
        return -float(max_eigs(self.lmi(K, X, None, None)).max())

    def joint_step(self, K0: np.ndarray, X0: np.ndarray, bound: float):
        """One convex inner approximation step in (K, X) jointly (vertex mode).

        W = ÂQ + B̂K₀ĈQ + B̂ΔKĈQ₀ + B̂ΔKĈΔQ with Q = Q₀ + ΔQ; the bilinear term obeys
        Sym(Θ⊗(UV)) ≼ ε⁻¹ (Θ⊗U)(Θ⊗U)ᵀ + ε (I⊗V)ᵀ(I⊗V), U = B̂ΔK, V = ĈΔQ (Young), so
        [[L_lin + tI, Θ⊗U, I⊗Vᵀ], [·, −εI, 0], [·, 0, −ε⁻¹I]] ≼ 0 implies L(K, X) ≼ −tI.
        ΔK = 0 with the P-step's X is feasible: t never decreases.  Returns (K, X, t).
        """
        alpha, lyap, mem = self.alpha, self.lyap, self.mem
        pX, pK, shape = lyap.p, self.pK, self.shape
        Q0 = q_matrix(X0, alpha)
        CQ0 = mem.Ch @ Q0
        r = mem.Ch.shape[0]
        big = alpha >= 1
        theta = sector_angle(alpha)
        sn, cs = np.sin(theta), np.cos(theta)
        Bn = max(float(np.abs(mem.Bh).max()), 1e-12)
        eps = Bn * max(1.0, float(np.linalg.norm(K0, 2))) / max(
            float(np.linalg.norm(mem.Ch, 2)) * float(np.linalg.norm(Q0, 2)), 1e-12)
        s = self.N * (2 if big else 1)
        w = r * (2 if big else 1)
        tmask = np.concatenate([np.ones(s), np.zeros(2 * w)])

        def f(z, idx):
            X = lyap.X(z[:pX])
            dK = z[pX:].reshape(shape)
            Q = q_matrix(X, alpha)
            sel = slice(None) if idx is None else idx
            Ah, Bh = mem.Ah[sel], mem.Bh[sel]
            W = Ah @ Q + Bh @ (K0 @ mem.Ch @ Q) + Bh @ (dK @ CQ0)
            L = sector_np(W, alpha)
            U = Bh @ dK  # (V, N, r)
            Vt = (mem.Ch @ (Q - Q0)).T  # (N, r)
            if big:  # Θ ⊗ U and I₂ ⊗ Vᵀ
                U = np.concatenate([np.concatenate([sn * U, -cs * U], -1),
                                    np.concatenate([cs * U, sn * U], -1)], -2)
                Z = np.zeros_like(Vt)
                Vt = np.block([[Vt, Z], [Z, Vt]])
            n_v = L.shape[0]
            out = np.zeros((n_v, s + 2 * w, s + 2 * w))
            out[:, :s, :s] = L
            out[:, :s, s:s + w] = U
            out[:, s:s + w, :s] = np.swapaxes(U, -1, -2)
            out[:, :s, s + w:] = Vt
            out[:, s + w:, :s] = Vt.T
            out[:, s:s + w, s:s + w] = -eps * np.eye(w)
            out[:, s + w:, s + w:] = -np.eye(w) / eps
            return out

        ex = _Extras(psd=[*lyap.bounds(),
                          lambda z: _gain_lmi(K0 + z[pX:].reshape(shape), bound)])

        def score(z):
            return self.true_t(K0 + z[pX:].reshape(shape), lyap.X(z[:pX]))

        if not self.active_K:
            self.active_K = list(self.active_P) or self._worst(K0, 8)
        zv, t, status, self.active_K = _max_t(f, pX + pK, ex, self.solver, self.active_K,
                                              score=score, tmask=tmask)
        if zv is None:
            return None, None, -np.inf, status
        return K0 + zv[pX:].reshape(shape), lyap.X(zv[:pX]), t, status

    def _worst(self, K: np.ndarray, k: int) -> list[int]:
        if self.mode != "vertex":
            return [0]
        Acl = self.mem.closed_loop(K)
        eig = np.linalg.eigvals(Acl)
        mu = (np.abs(np.angle(eig)) - self.alpha * np.pi / 2).min(axis=-1)
        return [int(i) for i in np.argsort(mu)[:k]]


# ------------------------------------------------------------ local search and continuation
def _local_search(prob: _Problem, K, X, t, bound, reg, step, max_iter, stall, deadline, say,
                  warnings_: list[str]):
    """Steps from (K, X) with value t until t > CERTIFY_T, a stall, max_iter or deadline.

    Returns ((t, K, X) best, history, iterations, last solver status).
    """
    best = (t, K, X) if X is not None else (-np.inf, K, None)
    history: list[dict] = [{"iteration": 0, "t": t}]
    it, flat, status = 0, 0, ""
    while X is not None and t <= CERTIFY_T and it < max_iter:
        if time.perf_counter() > deadline:
            warnings_.append("time_limit reached")
            break
        it += 1
        tries = []
        if step in ("alternate", "auto") or prob.mode != "vertex":
            Kn, _, status = prob.k_step(X, K, bound, reg)
            if Kn is not None:
                Xn, _, tn, status = prob.p_step(Kn)
                if Xn is not None:
                    tries.append((tn, Kn, Xn, "K then P"))
        small = not tries or tries[0][0] - t < 1e-3 * max(1.0, abs(t))
        if prob.mode == "vertex" and (step == "joint" or (step == "auto" and small)):
            Kn, Xn, tn, status = prob.joint_step(K, X, bound)
            if Xn is not None:
                tries.append((tn, Kn, Xn, "joint"))
        if not tries:
            break
        tn, Kn, Xn, kind = max(tries, key=lambda x: x[0])
        history.append({"iteration": it, "t": tn, "step": kind})
        say(f"iterative: iteration {it} ({kind}), t = {tn:.3e}")
        flat = flat + 1 if tn - t < 1e-4 * max(1.0, abs(t)) else 0
        if tn > best[0]:
            best = (tn, Kn, Xn)
        K, X, t = Kn, Xn, tn
        if flat >= stall:
            break
    return best, history, it, status


def shrink(plant: IntervalPlant, rho: float) -> IntervalPlant:
    """The box A0 ± ρΔA, B0 ± ρΔB (ρ = 0: the nominal plant, ρ = 1: the plant)."""
    A0, B0 = plant.nominal()
    dA, dB = rho * plant.A.radius, rho * plant.B.radius
    return IntervalPlant(plant.alpha, IntervalMatrix(A0 - dA, A0 + dA),
                         IntervalMatrix(B0 - dB, B0 + dB), plant.C, plant.name)


def _homotopy(dp, order, solver, vertex_limit, bound, reg, step, stall, deadline, say, seed,
              restarts, starts, warnings_):
    """Certify the box shrunk to ρ = 1/2 (or else ρ = 0), then raise ρ to 1 with an
    adaptive increment, each level starting from the last certified controller.

    Returns ((t, K, X) on the full plant, history, iterations) or None.
    """
    total, history = 0, []

    def attempt(level: float, K: np.ndarray):
        nonlocal total
        prob = _Problem(shrink(dp, level), order, vertex_limit, solver)
        X, _, t, _ = prob.p_step(K)
        best, hist, it, _ = _local_search(prob, K, X, t, bound, reg, step, 15, stall,
                                          deadline, lambda _m: None, [])
        total += it
        history.extend(dict(h, rho=level) for h in hist)
        ok = best[0] > CERTIFY_T
        say(f"iterative: radius x{level:.3f}: {'certified' if ok else 'not certified'} "
            f"(t = {best[0]:.3e})")
        return ok, best

    rho = None
    for start_level in (0.5, 0.0):
        c0, _ = seed_search(shrink(dp, start_level), order, bound, starts, restarts, seed,
                            vertex_limit)
        ok, best = attempt(start_level, controller_matrix(c0))
        if ok:
            rho, K = start_level, best[1]
            break
        if time.perf_counter() > deadline:
            return None
    if rho is None:
        return None
    inc = 0.25
    while time.perf_counter() < deadline and inc >= 1e-2:
        level = min(1.0, rho + inc)
        ok, best = attempt(level, K)
        if ok:
            rho, K = level, best[1]
            if rho >= 1.0:
                return best, history, total
            inc = min(1.5 * inc, 1.0 - rho)
        else:
            inc /= 2
    warnings_.append(f"radius continuation stopped at {rho:.3f} x the interval radii")
    return None


# ------------------------------------------------------------ the method
def _as_list(initial) -> list[Controller]:
    if initial is None:
        return []
    if isinstance(initial, Controller):
        return [initial]
    return [c for c in initial if c is not None]


def design_iterative(
    plant: IntervalPlant,
    order: int,
    solver: str = "CLARABEL",
    initial: Controller | Sequence[Controller] | None = None,
    stability_margin: float = 0.0,
    gain_bound: float | None = None,
    margin: float | None = None,
    search: bool = True,
    one_shot: Sequence[str] = ("paper", "scaled"),
    restarts: int = 4,
    seed: int = 0,
    max_iter: int = 60,
    stall: int = 3,
    time_limit: float = 60.0,
    reg: float = 1e-3,
    step: str = "auto",
    screen: int = 3,
    homotopy: bool = True,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    progress: Progress = None,
) -> DesignResult:
    """Alternate P-steps and K-steps from the best start; see the module docstring.

    ``initial``: controller(s) to start from (lower orders are padded with decoupled
    stable modes).  ``search``: also run the Nelder–Mead seed search.  ``one_shot``:
    methods whose controllers are candidate starts.  ``gain_bound`` bounds ‖K‖₂ of
    K = [[D_C, C_C], [B_C, A_C]] in every step (default search bound 1e4).  ``margin`` is
    accepted for CLI compatibility: the loop stops at t >= 1e-4 (any t > 0 certifies).
    ``step``: "alternate" (K-step then P-step), "joint" (convex inner approximation in
    (K, X), vertex mode) or "auto" (alternate, and joint when alternating gains little).
    ``screen``: how many of the best starts (by the Matignon surrogate) get a P-step.
    ``homotopy``: if the direct search fails, certify the nominal plant and grow the
    interval radii ρΔ from ρ = 0 to 1, re-certifying at each level (continuation).
    """
    t0 = time.perf_counter()
    order = validate_order(order)
    solver = check_solver(solver)
    if gain_bound is not None and not gain_bound > 0:
        raise ValueError(f"gain_bound must be > 0, got {gain_bound}")
    if step not in ("auto", "joint", "alternate"):
        raise ValueError(f"step must be 'auto', 'joint' or 'alternate', got {step!r}")
    dp = shifted_plant(plant, stability_margin)
    bound = float(gain_bound) if gain_bound is not None else DEFAULT_SEARCH_BOUND
    say = progress or (lambda _msg: None)
    starts = _as_list(initial)
    for c in starts:
        c.check_fits(plant)
        if c.order > order:
            raise ValueError(f"initial controller has order {c.order} > requested {order}")
    warnings_: list[str] = []
    if one_shot:
        from . import METHODS  # late import: the registry imports this module

        for name in one_shot:
            kw = {"solver": solver}
            if name not in ("paper", "exact"):
                kw["stability_margin"] = stability_margin
            try:
                r = METHODS[name](dp if name in ("paper", "exact") else plant, order, **kw)
            except (ValueError, KeyError) as exc:
                warnings_.append(f"one-shot {name} skipped: {exc}")
                continue
            if r.controller is not None:
                starts.append(r.controller)
    prob = _Problem(dp, order, vertex_limit, solver)
    search_mem = _members(dp, order, vertex_limit, seed)
    scale = plant_scale(dp)
    cands: list[tuple[float, str, Controller]] = []
    for i, c in enumerate(starts):
        c = pad_controller(c, order, _pole(dp))
        K = controller_matrix(c)
        nK = np.linalg.norm(K, 2)
        if nK > bound:
            c = controller_from_matrix(K * bound / nK, dp.l, dp.m)
        cands.append((surrogate(search_mem.closed_loop(controller_matrix(c)), dp.alpha, scale),
                      f"start {i}", c))
    if search:
        say(f"iterative: seed search (Nelder-Mead, order {order})")
        c, val = seed_search(dp, order, bound, [c for _, _, c in cands], restarts, seed,
                             vertex_limit, members=search_mem if order < 2 else None)
        cands.append((surrogate(search_mem.closed_loop(controller_matrix(c)), dp.alpha, scale),
                      "seed search", c))
    if not cands:
        cands.append((np.inf, "zero", pad_controller(
            Controller.static(np.zeros((dp.l, dp.m))), order)))
    cands.sort(key=lambda x: x[0])
    # P-step on the most promising starts and on every given/one-shot start (an LMI
    # design may be certifiable even if its Matignon surrogate ranks it low)
    chosen = cands[:screen] + [x for x in cands[screen:] if x[1] != "seed search"]
    screened = []
    for value, name, c in chosen[: screen + 4]:
        Kc = controller_matrix(c)
        Xc, _, tc, status = prob.p_step(Kc)
        say(f"iterative: start {name}: surrogate {value:.3f}, P-step t = {tc:.3e}")
        screened.append((tc, value, name, Kc, Xc))
        if tc > CERTIFY_T:
            break
    t, start_value, start_name, K, X = max(screened, key=lambda x: x[0])
    say(f"iterative: start from {start_name}, mode {prob.mode}, "
        f"{time.perf_counter() - t0:.1f} s")
    deadline = t0 + time_limit
    best, history, it, st = _local_search(prob, K, X, t, bound, reg, step, max_iter, stall,
                                          deadline, say, warnings_)
    status = st or status
    route = "direct"
    if best[0] <= CERTIFY_T and homotopy and not dp.is_certain and \
            time.perf_counter() < deadline:
        say("iterative: no certificate yet; continuation in the interval radii")
        hom = _homotopy(dp, order, solver, vertex_limit, bound, reg, step, stall, deadline,
                        say, seed, restarts, [c for _, _, c in cands], warnings_)
        if hom is not None and hom[0][0] > best[0]:
            best, route = hom[0], "radius continuation"
            history += hom[1]
            it += hom[2]
    tbest, Kbest, Xbest = best
    if tbest <= 0:
        warnings_.append(f"no common Lyapunov matrix found (best t = {tbest:.3e}); the "
                         "returned controller is the best iterate, not certified by the LMI")
    ctrl = controller_from_matrix(Kbest, dp.l, dp.m)
    result = DesignResult(
        method="iterative", order=order, status="infeasible", controller=ctrl, solver=solver,
        solver_status=status, margin=CERTIFY_T, normalisation=f"I <= X <= {KAPPA:g} I",
        objective="max t: L <= -tI at every vertex", warnings=warnings_,
    )
    if Xbest is not None:
        result.lmi_residual = -float(tbest)
        result.min_eig_P = float(np.linalg.eigvalsh(positivity_matrix(Xbest))[0])
        result.values = {"X": Xbest, "K": Kbest}
        ok = result.lmi_residual < 0 and result.min_eig_P > 0
        result.status = "feasible" if ok else "infeasible"
    result.recovery_residual = 0.0  # the controller is the LMI's own variable
    finish_controller(result, gain_bound)
    result.extra.update(
        iterations=it, history=history, start=start_name, start_surrogate=float(start_value),
        route=route,
        mode=prob.mode, alpha_design=dp.alpha, stability_margin=float(stability_margin),
        search_bound=bound, final_t=float(tbest),
    )
    result.seconds = time.perf_counter() - t0
    return result
