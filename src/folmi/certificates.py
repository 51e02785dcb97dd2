"""Sufficient robust-stability certificates of a fixed closed loop, re-checked with numpy.

- ``vertex-lmi``: one common X satisfying the Lemma 2 / Lemma 3 inequality at every vertex
  of the box (the inequality is affine in A_cl, and A_cl is affine in the box), found by
  cutting planes;
- ``norm-bound-lmi``: one X for A_cl0 + M F R, |δ| <= 1, by the norm bound with a
  diagonal multiplier (Lemma 4), for boxes with too many vertices;
- ``lyapunov-lmi``: the inequality for one certain matrix.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .defaults import CERT_TOL, CUT_ADD, CUT_INITIAL, CUT_MAX_ITER, SOLVER
from .lmi import (
    LyapunovBlock,
    check_solver,
    max_eig,
    min_eig,
    norm_bound_lmi,
    positivity_matrix,
    q_matrix,
    recheck,
    sector,
    solve_problem,
    sym,
    uncertainty_blocks,
    uses_lemma3,
)
from .lmi.check import lmi_matrices

__all__ = ["Certificate", "lyapunov_test", "vertex_certificate", "norm_bound_certificate",
           "norm_bound_matrix"]


@dataclass
class Certificate:
    """A sufficient robust-stability certificate, re-checked with numpy."""

    kind: str  # "vertex-lmi" | "norm-bound-lmi" | "mu-scaling" | "lyapunov-lmi" | "none"
    holds: bool
    max_eig: float | None = None  # largest eigenvalue of the inequality, re-checked
    min_eig_P: float | None = None  # smallest eigenvalue of X (real form), re-checked
    P: np.ndarray | None = None
    solver: str | None = None
    status: str | None = None
    iterations: int = 0
    active_vertices: int = 0
    seconds: float = 0.0
    note: str = ""
    multiplier: np.ndarray | None = None  # norm-bound: the diagonal of Λ
    rigorous: bool = False  # every rounding error bounded (lmi.rigorous)
    bound: float | None = None  # largest rigorous shift used by the definiteness proofs
    solvers_tried: list = field(default_factory=list)
    partition: object = None  # partition-lmi: a folmi.margin.Partition
    mu: object = None  # mu-scaling: a folmi.mu.MuCertificate

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "holds": self.holds, "max_eig": self.max_eig,
             "rigorous": self.rigorous, "bound": self.bound}
        d.update(min_eig_P=self.min_eig_P, solver=self.solver, status=self.status)
        d.update(iterations=self.iterations, active_vertices=self.active_vertices)
        d.update(seconds=round(self.seconds, 4), note=self.note,
                 solvers_tried=list(self.solvers_tried))
        if self.partition is not None:
            d.update(leaves=self.partition.leaves, covered=self.partition.covered)
        if self.mu is not None:
            d.update(intervals=len(self.mu.intervals))
        return d


def _common_lyapunov(As: np.ndarray, alpha: float, solver: str, direct: bool | None = None):
    """max t s.t. L(A_v, X) ≼ −tI for all A_v, X ≽ tI, trace X = N; returns (X, status).

    ``direct`` (default: for Clarabel) skips CVXPY (:func:`_common_lyapunov_direct`)."""
    if direct if direct is not None else solver == "CLARABEL":
        return _common_lyapunov_direct(As, alpha)
    import cvxpy as cp

    N = As.shape[-1]
    V = LyapunovBlock(N, alpha)
    t = cp.Variable()
    cons = [*V.constraints, cp.trace(V.XR) == N, sym(V.pos) >> t * np.eye(V.pos.shape[0])]
    for A in As:
        L = sector(A @ V.Q, alpha)
        cons.append(sym(L) << -t * np.eye(L.shape[0]))
    cons.append(t <= 1)
    prob = cp.Problem(cp.Maximize(t), cons)
    status = solve_problem(prob, solver).status
    return (V.value() if V.solved else None), status


_CLARABEL_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
                    "PrimalInfeasible": "infeasible", "DualInfeasible": "unbounded",
                    "AlmostPrimalInfeasible": "infeasible_inaccurate",
                    "AlmostDualInfeasible": "unbounded_inaccurate"}


def _common_lyapunov_direct(As: np.ndarray, alpha: float):
    """:func:`_common_lyapunov` passed to Clarabel directly: X = X(z) affine in the free
    entries z (:class:`~folmi.lmi.LyapunovParam`), every block as c + Σ z_j G_j + tD ≼ 0.
    CVXPY's compilation took 94 % of the solve time of ``folmi reproduce``; the point is
    re-checked with numpy and then rigorously, as any solver's."""
    from .lmi import LyapunovParam
    from .lmi.affine import Extras, affine_data, solve_clarabel, symm_first
    from .lmi.variables import positivity_matrix

    As = np.asarray(As, dtype=float)
    N = As.shape[-1]
    lyap = LyapunovParam(N, alpha)
    c, G = affine_data(lambda z, _i: lmi_matrices(As, lyap.X(z), alpha), lyap.p, None)
    eye = np.eye(c.shape[-1])
    fam = [(symm_first(c[i]), symm_first(G[i]), eye) for i in range(len(As))]
    pc, pG = affine_data(lambda z, _i: positivity_matrix(lyap.X(z))[None], lyap.p, None)
    fam.append((-symm_first(pc[0]), -symm_first(pG[0]), np.eye(pc.shape[-1])))  # X ≽ tI
    trace = np.array([np.trace(np.real(lyap.X(e))) for e in np.eye(lyap.p)])
    z, _t, status = solve_clarabel(lyap.p, fam, [], Extras(eq=(trace[None], [float(N)]),
                                                           t_cap=1.0))
    return (None if z is None else lyap.X(z)), _CLARABEL_STATUS.get(status, status.lower())


def lyapunov_test(A, alpha: float, solver: str = SOLVER) -> Certificate:
    """Lemma 2 (α < 1) or Lemma 3 (α >= 1) LMI for one certain matrix, re-checked."""
    t0 = time.perf_counter()
    As = np.asarray(A, dtype=float)[None]
    X, status = _common_lyapunov(As, alpha, check_solver(solver))
    r = recheck(As, X, alpha)
    return Certificate("lyapunov-lmi", r.holds, r.max_eig, r.min_eig_P, X, solver, status, 1, 1,
                       time.perf_counter() - t0)


class VertexSource:
    """The closed loops (A_cl + σI) at the vertices of a box, produced in chunks on demand,
    so that 2^k vertices never need to be in memory at once.  Vertex i has the sign of
    uncertain entry j in bit j of i (as :meth:`IntervalPlant.vertices`)."""

    def __init__(self, plant, controller, decay: float = 0.0, chunk: int = 2**14):
        self.plant, self.controller, self.decay, self.chunk = plant, controller, decay, chunk
        self.k = plant.uncertain_entries
        self.count = 2**self.k

    def members(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        idx = np.asarray(idx, dtype=np.int64)
        signs = 2.0 * ((idx[:, None] >> np.arange(self.k)[None, :]) & 1) - 1.0
        return self.plant.members_from_signs(signs)

    def get(self, idx: np.ndarray) -> np.ndarray:
        from .models import closed_loop_batch

        Av, Bv = self.members(idx)
        Acl = closed_loop_batch(Av, Bv, self.plant.C, self.controller)
        return Acl + self.decay * np.eye(Acl.shape[-1]) if self.decay else Acl

    def chunks(self):
        for start in range(0, self.count, self.chunk):
            yield np.arange(start, min(start + self.chunk, self.count))


class _ArraySource:
    def __init__(self, As: np.ndarray):
        self.As, self.count = As, len(As)

    def get(self, idx):
        return self.As[np.asarray(idx)]

    def chunks(self):
        for start in range(0, self.count, 2**14):
            yield np.arange(start, min(start + 2**14, self.count))


def _recheck_source(src, X, alpha: float):
    """:func:`folmi.lmi.recheck` over a source, chunk by chunk (bounded memory)."""
    from .lmi.check import Recheck, max_eigs

    if X is None or not np.all(np.isfinite(X)):
        return Recheck(np.inf, -np.inf, np.full(src.count, np.inf), (0.0, 0.0))
    per = np.empty(src.count)
    scale_A = 0.0
    for idx in src.chunks():
        As = src.get(idx)
        per[idx] = max_eigs(lmi_matrices(As, X, alpha))
        scale_A = max(scale_A, float(np.abs(As).sum(axis=(-2, -1)).max()))
    tl = CERT_TOL * max(scale_A * float(np.abs(q_matrix(X, alpha)).sum()), 1e-300)
    tp = CERT_TOL * max(float(np.abs(X).sum()), 1e-300)
    return Recheck(float(per.max()), min_eig(positivity_matrix(X)), per, (tl, tp))


def vertex_certificate(
    As,
    alpha: float,
    solver: str = SOLVER,
    initial: int = CUT_INITIAL,
    add: int = CUT_ADD,
    max_iter: int = CUT_MAX_ITER,
    order: np.ndarray | None = None,
    progress: bool = False,
) -> Certificate:
    """One common X for every matrix of the stack As (K, N, N) (or a :class:`VertexSource`),
    by cutting planes.

    Solves on a few vertices, re-checks all of them with numpy and adds the most
    violated, until every vertex satisfies the inequality or the LMI on the active set
    has no strictly feasible point.  The returned max_eig is over all K vertices.
    ``order``: vertex indices worst first (default: by Matignon margin).
    """
    from .stability import matignon_margins

    t0 = time.perf_counter()
    solver = check_solver(solver)
    src = As if hasattr(As, "chunks") else _ArraySource(np.asarray(As, dtype=float))
    if order is None:
        order = np.argsort(matignon_margins(src.get(np.arange(src.count)), alpha)) \
            if src.count <= 2**16 else np.arange(min(src.count, initial))
    active = [int(i) for i in order[:initial]]
    X, status, r = None, "not run", _recheck_source(src, None, alpha)
    it = 0
    from .progress import bar

    rounds = bar(None, "certificate: cutting-plane rounds", progress)
    while it < max_iter:
        it += 1
        rounds.update()
        X, status = _common_lyapunov(src.get(np.array(active)), alpha, solver)
        r = _recheck_source(src, X, alpha)
        rounds.set_postfix_str(f"{len(active)} active vertices, max eig {r.max_eig:.2e}")
        tl, tp = r.tol
        if r.holds:
            break
        sub_mx = r.per[active].max() if X is not None else np.inf
        if not sub_mx < -tl or not r.min_eig_P > tp:
            break  # no strictly feasible X even on the active subset
        act = set(active)
        cand = np.argsort(r.per)[::-1][:add + len(active)]
        worst = [int(i) for i in cand if r.per[i] >= -tl and int(i) not in act]
        if not worst:
            break
        active.extend(worst[:add])
    rounds.close()
    note = "" if r.holds else "no common Lyapunov matrix found on the vertices"
    return Certificate("vertex-lmi", r.holds, r.max_eig, r.min_eig_P, X, solver, status, it,
                       len(active), time.perf_counter() - t0, note)


def rigorous_source_check(src: VertexSource, X: np.ndarray, alpha: float) -> RigorousCheck:
    """:func:`rigorous_vertex_check` over every vertex of a source, chunk by chunk."""
    failed, bound, checked = 0, 0.0, 0
    for idx in src.chunks():
        r = rigorous_vertex_check(src.plant, src.controller, X, alpha, src.decay, idx)
        if not r.holds and r.note.startswith("X"):
            return r
        failed, bound, checked = failed + r.failed, max(bound, r.bound), checked + r.checked
    return RigorousCheck(failed == 0, bound, failed, checked,
                         "" if failed == 0 else f"{failed} vertices not proved")


def direct_vertex_certificate(As: np.ndarray, alpha: float, kappa: float = 1e4,
                              active: list[int] | None = None) -> tuple[np.ndarray | None, float]:
    """max t s.t. L(A_v, X) ≼ −tI at every matrix of the stack, I ≼ X ≼ κI, by cutting planes
    with Clarabel called directly (no CVXPY compilation): (X, t), t > 0 certifies.

    Fast enough for branch and bound over many sub-boxes; the caller re-checks rigorously.
    """
    from .lmi import LyapunovParam
    from .lmi.affine import Extras, max_t
    from .stability import matignon_margins

    As = np.asarray(As, dtype=float)
    N = As.shape[-1]
    lyap = LyapunovParam(N, alpha)

    def f(z, idx):
        X = lyap.X(z)
        return lmi_matrices(As if idx is None else As[idx], X, alpha)

    if not active:
        active = [int(i) for i in np.argsort(matignon_margins(As, alpha))[:8]]
    z, t, _status, _ = max_t(f, lyap.p, Extras(psd=lyap.bounds(kappa)), "CLARABEL", active)
    if z is None:
        return None, -np.inf
    return lyap.X(z), float(t)


def norm_bound_matrix(A0, M, R, X, lam, alpha: float) -> np.ndarray:
    """The norm-bound (Lemma 4, diagonal multiplier Λ) certificate matrix, numpy."""
    Q = q_matrix(X, alpha)
    Mx, Y = uncertainty_blocks(M, R @ Q, alpha)
    return norm_bound_lmi(lmi_matrices(A0[None], X, alpha)[0], Mx, Y, np.asarray(lam))


def norm_bound_certificate(A0, M, R, alpha: float, solver: str = SOLVER) -> Certificate:
    """Common X for A0 + M diag(δ) R, |δ| <= 1, by the norm bound with a diagonal multiplier.

    Sym(M̂ F̂ Ŷ) ≼ M̂ Λ M̂ᵀ + Ŷᵀ Λ⁻¹ Ŷ for diagonal Λ ≻ 0 commuting with F̂; Schur complement.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    solver = check_solver(solver)
    A0, M, R = (np.asarray(v, dtype=float) for v in (A0, M, R))
    N, q = M.shape
    V = LyapunovBlock(N, alpha)
    t = cp.Variable()
    lam = cp.Variable(2 * q if uses_lemma3(alpha) else q)
    Mx, Y = uncertainty_blocks(M, R @ V.Q, alpha)
    big = norm_bound_lmi(sector(A0 @ V.Q, alpha), Mx, Y, lam)
    cons = [*V.constraints, cp.trace(V.XR) == N,
            sym(V.pos) >> t * np.eye(V.pos.shape[0]),
            sym(big) << -t * np.eye(big.shape[0]), lam >= 0, t <= 1]
    prob = cp.Problem(cp.Maximize(t), cons)
    status = solve_problem(prob, solver).status
    holds, mx, mp = False, np.inf, -np.inf
    if V.solved and lam.value is not None:
        X = V.value()
        big_np = norm_bound_matrix(A0, M, R, X, np.asarray(lam.value), alpha)
        mx, mp = max_eig(big_np), min_eig(positivity_matrix(X))
        holds = bool(mx < -CERT_TOL * float(np.abs(big_np).sum())
                     and mp > CERT_TOL * float(np.abs(X).sum()))
    else:
        X = None
    return Certificate("norm-bound-lmi", holds, mx, mp, X, solver, status, 1, 0,
                       time.perf_counter() - t0,
                       "" if holds else "norm-bound LMI has no strictly feasible point",
                       multiplier=None if lam.value is None else np.asarray(lam.value))


# ---------------------------------------------------------------- rigorous re-checks
@dataclass(frozen=True)
class RigorousCheck:
    """The outcome of a rigorous check: holds, the largest shift (bound) used, failures."""

    holds: bool
    bound: float  # largest Rump shift c over the matrices tested (their units)
    failed: int  # how many matrices could not be proved definite
    checked: int
    note: str = ""


def ball_closed_loops(Av, Bv, C, controller, decay=0.0):
    """Balls of the exact closed loops (A_cl + σI) of members (V, n, n), (V, n, l): eq. (20)
    in ball arithmetic.  ``Av``, ``Bv`` and ``C`` are arrays (exact doubles) or balls that
    contain the exact entries (:meth:`folmi.models.IntervalPlant.vertex_balls`); the
    controller's matrix and σ are taken as written (their rounding radii included)."""
    from .lmi.rigorous import as_ball, bmatmul, scalar_ball
    from .models import augmented

    Av, Bv, C = as_ball(Av), as_ball(Bv), as_ball(C)
    nc = controller.order
    n, l, m = Av.mid.shape[-1], Bv.mid.shape[-1], C.mid.shape[0]
    Ah, Bh, Ch = augmented(Av.mid, Bv.mid, C.mid, nc)
    rA, rB, rC = augmented(Av.rad, Bv.rad, C.rad, nc)
    rB[:, n:, l:] = 0.0  # the identity blocks are exact
    rC[m:, n:] = 0.0
    from .lmi.rigorous import Ball

    K = Ball(controller.matrix(), controller.matrix_radius())
    Acl = Ball(Ah, rA) + bmatmul(Ball(Bh, rB), bmatmul(K, Ball(Ch, rC)))
    if decay:
        Acl = Acl + scalar_ball(decay).scale_eye(Acl.mid.shape)
    return Acl


def plant_vertex_balls(plant, idx: np.ndarray | None = None):
    """Balls of the plant's vertices (all, or those numbered ``idx``) and of C."""
    from .lmi.rigorous import Ball
    from .models import sign_patterns

    k = plant.uncertain_entries
    if idx is None:
        signs = sign_patterns(k)
    else:
        idx = np.asarray(idx, dtype=np.int64)
        signs = 2.0 * ((idx[:, None] >> np.arange(k)[None, :]) & 1) - 1.0
    Av, Bv = plant.vertex_balls(signs)
    return Av, Bv, Ball(np.asarray(plant.C, dtype=float), plant.C_radius)


def rigorous_vertex_check(plant, controller, X: np.ndarray, alpha: float | None = None,
                          decay: float = 0.0, indices: np.ndarray | None = None,
                          chunk: int = 4096) -> RigorousCheck:
    """Prove L(A_cl,v, X) ≺ 0 at every vertex v of the plant's box as written (or at the
    vertices numbered ``indices``) and X ≻ 0, with every rounding error bounded.

    The vertices are balls that contain the exact vertices (:func:`plant_vertex_balls`);
    the closed loop is formed in ball arithmetic from the exact controller, and the
    Lemma 2 / 3 matrix with the exact θ(α) (default: the plant's α), of (A_cl + σI) Q for
    a decay rate σ.  X must be exactly Hermitian (α < 1) or real symmetric (α >= 1): any
    other X proves nothing.
    """
    alpha = plant.alpha if alpha is None else alpha
    Av, Bv, C = plant_vertex_balls(plant, indices)
    return _rigorous_vertex_balls(Av, Bv, C, controller, X, alpha, chunk, decay)


def _rigorous_vertex_balls(Av, Bv, C, controller, X, alpha: float, chunk: int,
                           decay) -> RigorousCheck:
    from .lmi.rigorous import (
        as_ball,
        ball,
        bmatmul,
        hermitian_problem,
        q_ball,
        rigorous_sector,
        scalar_ball,
        spd_proof,
    )

    Av, Bv = as_ball(Av), as_ball(Bv)
    V = len(Av.mid)
    X = np.asarray(X)
    problem = hermitian_problem(X, alpha)
    if problem:
        return RigorousCheck(False, np.inf, V, V, f"X {problem}")
    pos = spd_proof(ball(positivity_matrix(X)))
    if not pos.ok[0]:
        return RigorousCheck(False, float(pos.shift[0]), V, V,
                             "X is not proved positive definite")
    Q = q_ball(X, alpha)
    failed, bound = 0, float(pos.shift[0])
    for start in range(0, V, chunk):
        sl = slice(start, start + chunk)
        W = bmatmul(ball_closed_loops(Av[sl], Bv[sl], C, controller), Q)
        if decay:
            W = W + Q.scale(scalar_ball(decay))  # (A_cl + σI) Q
        L = rigorous_sector(W, alpha)
        proof = spd_proof(-L)
        failed += int(np.count_nonzero(~proof.ok))
        bound = max(bound, float(np.max(proof.shift)))
    return RigorousCheck(failed == 0, bound, failed, V,
                         "" if failed == 0 else f"{failed} vertices not proved")


def exact_box_factors(plant, controller):
    """(A_cl0 ball, M, R(K) ball) of a box that contains the plant's box as written.

    Midpoints are rounded; each radius is enlarged to cover the exact bounds' distance from
    the rounded midpoint and split as s·s with s >= √r (the next double above fl(√r)).
    Certain entries, C and the controller enter as balls about their doubles.
    """
    import math

    from .lmi.rigorous import ETA, Ball, U, bmatmul
    from .models import augmented

    n, l, nc = plant.n, plant.l, controller.order
    N = n + nc
    cols_M, rows_R0, rows_Rb = [], [], []
    mids, rads = [], []
    for X, is_A in ((plant.A, True), (plant.B, False)):
        mid = (X.lower + X.upper) / 2
        rlo, rhi = X.bound_radii()
        unc = X.uncertain_mask
        with np.errstate(over="ignore"):
            # the bounds' radii are added to the differences (each rounded with a relative
            # error <= u), not to the bounds, where they would be lost to rounding
            need = (np.maximum((X.upper - mid) + rhi, (mid - X.lower) + rlo) * (1 + 8 * U)
                    + ETA)
        mids.append(mid)
        rads.append(np.where(unc, 0.0, np.maximum(rlo, rhi)))
        for i, j in np.argwhere(unc):
            s = math.nextafter(math.sqrt(need[i, j]), math.inf)
            m = np.zeros(N)
            m[i] = s
            cols_M.append(m)
            r0, rb = np.zeros(N), np.zeros(l + nc)
            if is_A:
                r0[j] = s
            else:
                rb[j] = s
            rows_R0.append(r0)
            rows_Rb.append(rb)
    (A0, B0), (rA, rB) = mids, rads
    M = np.array(cols_M).T.reshape(N, -1)
    R0 = np.array(rows_R0).reshape(-1, N)
    Rb = np.array(rows_Rb).reshape(-1, l + nc)
    C = Ball(np.asarray(plant.C, dtype=float), plant.C_radius)
    A_cl0 = ball_closed_loops(Ball(A0[None], rA[None]), Ball(B0[None], rB[None]), C,
                              controller)[0]
    _, _, Ch = augmented(A0[None], B0[None], C.mid, nc)
    _, _, rCh = augmented(A0[None], B0[None], C.rad, nc)
    rCh[plant.m:, n:] = 0.0
    K = Ball(controller.matrix(), controller.matrix_radius())
    R = Ball(R0, np.zeros(R0.shape)) + bmatmul(Ball(Rb, np.zeros(Rb.shape)),
                                               bmatmul(K, Ball(Ch, rCh)))
    return A_cl0, M, R


def rigorous_norm_bound_check(plant, controller, X: np.ndarray, lam: np.ndarray,
                              alpha: float, decay: float = 0.0) -> RigorousCheck:
    """Prove the norm-bound certificate (Lemma 4, diagonal Λ) for the exact box and loop."""
    from .lmi.rigorous import (
        ball,
        block,
        bmatmul,
        cos_sin_ball,
        hermitian_problem,
        q_ball,
        rigorous_sector,
        scalar_ball,
        spd_proof,
    )

    X, lam = np.asarray(X), np.asarray(lam, dtype=float)
    problem = hermitian_problem(X, alpha)
    if problem:
        return RigorousCheck(False, np.inf, 1, 1, f"X {problem}")
    if lam.ndim != 1 or not np.all(np.isfinite(lam)):
        return RigorousCheck(False, np.inf, 1, 1, "multiplier is not a finite vector")
    pos = spd_proof(ball(positivity_matrix(X)))
    if not pos.ok[0]:
        return RigorousCheck(False, float(pos.shift[0]), 1, 1, "X is not proved positive definite")
    A_cl0, M, R = exact_box_factors(plant, controller)
    Q = q_ball(X, alpha)
    W0 = bmatmul(A_cl0, Q)
    if decay:
        W0 = W0 + Q.scale(scalar_ball(decay))
    L0 = rigorous_sector(W0, alpha)
    Y = bmatmul(R, Q)
    if uses_lemma3(alpha):
        c, s = cos_sin_ball(alpha)
        Mb = ball(M)
        Mx = block([[Mb.scale(s), -Mb.scale(c)], [Mb.scale(c), Mb.scale(s)]])  # Θ ⊗ M
        Z = ball(np.zeros(Y.mid.shape))
        Y = block([[Y, Z], [Z, Y]])  # I₂ ⊗ (R Q)
    else:
        Mx = ball(M)
    if lam.shape != (Mx.mid.shape[1],):
        return RigorousCheck(False, np.inf, 1, 1, "multiplier has the wrong size")
    Lam = ball(np.diag(lam))
    top = L0 + bmatmul(bmatmul(Mx, Lam), Mx.T)
    big = block([[top, Y.T], [Y, -Lam]])
    proof = spd_proof(-big)
    ok = bool(proof.ok[0])
    return RigorousCheck(ok, max(float(proof.shift[0]), float(pos.shift[0])), 0 if ok else 1,
                         1, "" if ok else "norm-bound matrix not proved negative definite")
