"""Stability of fractional-order systems: Matignon margins, Lemma 2 / Lemma 3 LMIs, and
robust verification of an interval closed loop.

Conventions: for 0 < α < 1 (Lemma 2) the Lyapunov matrix is a complex Hermitian
X = X_R + i X_I ≻ 0 and the inequality is Sym(A Q) ≺ 0 with Q = rX + r̄X̄ = 2 Re(rX),
r = e^{iθ}, θ = (1 − α)π/2.  For 1 <= α < 2 (Lemma 3) X is real symmetric ≻ 0 and the
inequality is Sym(Θ ⊗ (A X)) ≺ 0 with Θ = [[sin θ, −cos θ], [cos θ, sin θ]], θ = π − απ/2
(eq. 16).  Both are affine in A, hence in the entries of an interval box: one common X
at every vertex certifies the whole box.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .models import Controller, IntervalPlant, closed_loop, closed_loop_batch, iter_chunks
from .uncertainty import closed_loop_factors

__all__ = [
    "DEFAULT_VERTEX_LIMIT",
    "DEFAULT_SAMPLES",
    "matignon_margin",
    "matignon_margins",
    "sector_angle",
    "lmi_matrices",
    "Certificate",
    "lyapunov_test",
    "vertex_certificate",
    "norm_bound_certificate",
    "Verification",
    "verify",
    "check_solver",
]

DEFAULT_VERTEX_LIMIT = 2**16  # vertices enumerated (eigenvalues and vertex-LMI) up to 65,536
DEFAULT_SAMPLES = 10_000
CERT_TOL = 1e-9  # relative: max eig < −CERT_TOL·‖A‖‖Q‖ and min eig X > CERT_TOL·‖X‖


def check_solver(solver: str) -> str:
    """Upper-cased solver name, or ValueError naming the installed solvers."""
    name = solver.upper()
    installed = cp.installed_solvers()
    if name not in installed:
        raise ValueError(f"solver {solver!r} is not installed; installed: {', '.join(installed)}")
    return name


def matignon_margins(As: np.ndarray, alpha: float) -> np.ndarray:
    """μ = min |arg λ| − απ/2 (radians) for each matrix of a stack (K, N, N): shape (K,)."""
    As = np.asarray(As, dtype=float)
    if As.shape[-1] == 0:
        return np.full(As.shape[0], np.pi - alpha * np.pi / 2)
    eig = np.linalg.eigvals(As)
    return np.abs(np.angle(eig)).min(axis=-1) - alpha * np.pi / 2


def matignon_margin(A, alpha: float) -> float:
    """Matignon's margin μ(A, α) = min |arg λ(A)| − απ/2; the system is stable iff μ > 0."""
    return float(matignon_margins(np.asarray(A, dtype=float)[None], alpha)[0])


def sector_angle(alpha: float) -> float:
    """θ of Lemma 2 ((1 − α)π/2, α < 1) or Lemma 3 (π − απ/2, α >= 1)."""
    return (1 - alpha) * np.pi / 2 if alpha < 1 else np.pi - alpha * np.pi / 2


def q_matrix(X: np.ndarray, alpha: float) -> np.ndarray:
    """Q = rX + r̄X̄ (Lemma 2) for complex Hermitian X; Q = X for α >= 1."""
    if alpha >= 1:
        return np.real(X)
    theta = sector_angle(alpha)
    return 2 * np.real(np.exp(1j * theta) * X)


def lmi_matrices(As: np.ndarray, X: np.ndarray, alpha: float) -> np.ndarray:
    """The Lemma 2 (N x N) or Lemma 3 (2N x 2N) matrix for each A of a stack (K, N, N)."""
    As = np.asarray(As, dtype=float)
    AQ = As @ q_matrix(X, alpha)
    S = AQ + np.swapaxes(AQ, -1, -2)
    if alpha < 1:
        return S  # eq. (13)
    theta = sector_angle(alpha)
    s, c = np.sin(theta), np.cos(theta)
    D = AQ - np.swapaxes(AQ, -1, -2)
    top = np.concatenate([s * S, -c * D], axis=-1)  # eq. (16): Sym(Θ ⊗ (A X))
    bottom = np.concatenate([c * D, s * S], axis=-1)
    return np.concatenate([top, bottom], axis=-2)


def positivity_matrix(X: np.ndarray) -> np.ndarray:
    """Real form [[X_R, −X_I], [X_I, X_R]] of a Hermitian X (positive iff X ≻ 0)."""
    if not np.iscomplexobj(X):
        return X
    XR, XI = X.real, X.imag
    return np.block([[XR, -XI], [XI, XR]])


def max_eigs(Ls: np.ndarray, chunk: int = 8192) -> np.ndarray:
    """Largest eigenvalue of the symmetric part of each matrix of a stack (K,), in chunks."""
    out = np.empty(Ls.shape[0])
    for sl in iter_chunks(Ls.shape[0], chunk):
        L = Ls[sl]
        out[sl] = np.linalg.eigvalsh((L + np.swapaxes(L, -1, -2)) / 2)[:, -1]
    return out


def sym(E):
    """(E + Eᵀ) / 2, for numpy arrays and CVXPY expressions."""
    return (E + E.T) / 2


class _LyapunovVariables:
    """CVXPY variables for X (real symmetric, or Hermitian in real form) with trace(X) = N."""

    def __init__(self, N: int, alpha: float):
        self.alpha, self.N = alpha, N
        self.XR = cp.Variable((N, N), symmetric=True)
        self.constraints = [cp.trace(self.XR) == N]
        if alpha < 1:
            self.XI = cp.Variable((N, N))
            self.constraints.append(self.XI + self.XI.T == 0)
            theta = sector_angle(alpha)
            self.Q = 2 * (np.cos(theta) * self.XR - np.sin(theta) * self.XI)
            self.pos = cp.bmat([[self.XR, -self.XI], [self.XI, self.XR]])
        else:
            self.XI = None
            self.Q = self.XR
            self.pos = self.XR

    def lmi(self, A: np.ndarray):
        AQ = A @ self.Q
        S = AQ + AQ.T
        if self.alpha < 1:
            return S
        theta = sector_angle(self.alpha)
        s, c = np.sin(theta), np.cos(theta)
        D = AQ - AQ.T
        return cp.bmat([[s * S, -c * D], [c * D, s * S]])

    def value(self) -> np.ndarray:
        if self.XI is None:
            return np.asarray(self.XR.value)
        return np.asarray(self.XR.value) + 1j * np.asarray(self.XI.value)


@dataclass
class Certificate:
    """A sufficient robust-stability certificate, re-checked with numpy."""

    kind: str  # "vertex-lmi" | "norm-bound-lmi" | "lyapunov-lmi" | "none"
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

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "holds": self.holds, "max_eig": self.max_eig}
        d.update(min_eig_P=self.min_eig_P, solver=self.solver, status=self.status)
        d.update(iterations=self.iterations, active_vertices=self.active_vertices)
        d.update(seconds=round(self.seconds, 4), note=self.note)
        return d


def solve_problem(problem: cp.Problem, solver: str) -> tuple[str, float, float]:
    """Solve; return (solver status or 'solver_error: ...', compile s, solve s).

    Solver warnings are silenced: whatever comes back is re-checked with numpy.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            problem.solve(solver=solver)
        status = str(problem.status)
    except (cp.error.SolverError, ArithmeticError, ValueError) as exc:
        status = "solver_error: " + (str(exc).splitlines() or [type(exc).__name__])[0]
    comp = float(getattr(problem, "compilation_time", None) or 0.0)
    solve = float(getattr(problem, "_solve_time", None) or 0.0)
    return status, comp, solve



def _common_lyapunov(As: np.ndarray, alpha: float, solver: str):
    """max t s.t. L(A_v, X) ≼ −tI for all A_v, X ≽ tI, trace X = N; returns (X, status)."""
    N = As.shape[-1]
    V = _LyapunovVariables(N, alpha)
    t = cp.Variable()
    cons = list(V.constraints)
    cons.append(sym(V.pos) >> t * np.eye(V.pos.shape[0]))
    for A in As:
        L = V.lmi(A)
        cons.append(sym(L) << -t * np.eye(L.shape[0]))
    cons.append(t <= 1)
    prob = cp.Problem(cp.Maximize(t), cons)
    status = solve_problem(prob, solver)[0]
    X = V.value() if V.XR.value is not None else None
    return X, status


def tolerances(As: np.ndarray, X: np.ndarray, alpha: float) -> tuple[float, float]:
    """Scale-aware thresholds (for the inequality, for X ≻ 0), far above rounding error."""
    scale_L = float(np.abs(As).sum(axis=(-2, -1)).max()) * float(np.abs(q_matrix(X, alpha)).sum())
    scale_P = float(np.abs(X).sum())
    return CERT_TOL * max(scale_L, 1e-300), CERT_TOL * max(scale_P, 1e-300)


def _recheck(As: np.ndarray, X: np.ndarray | None, alpha: float):
    """(max eig over all A, min eig of X, per-matrix max eigs, (tol_L, tol_P)), with numpy."""
    if X is None or not np.all(np.isfinite(X)):
        return np.inf, -np.inf, np.full(As.shape[0], np.inf), (0.0, 0.0)
    per = max_eigs(lmi_matrices(As, X, alpha))
    min_p = float(np.linalg.eigvalsh(positivity_matrix(X))[0])
    return float(per.max()), min_p, per, tolerances(As, X, alpha)


def lyapunov_test(A, alpha: float, solver: str = "CLARABEL") -> Certificate:
    """Lemma 2 (α < 1) or Lemma 3 (α >= 1) LMI for one certain matrix, re-checked."""
    t0 = time.perf_counter()
    As = np.asarray(A, dtype=float)[None]
    X, status = _common_lyapunov(As, alpha, check_solver(solver))
    mx, mp, _, (tl, tp) = _recheck(As, X, alpha)
    holds = bool(mx < -tl and mp > tp)
    return Certificate("lyapunov-lmi", holds, mx, mp, X, solver, status, 1, 1,
                       time.perf_counter() - t0)


def vertex_certificate(
    As: np.ndarray,
    alpha: float,
    solver: str = "CLARABEL",
    initial: int = 8,
    add: int = 8,
    max_iter: int = 60,
) -> Certificate:
    """One common X for every matrix of the stack As (K, N, N), by cutting planes.

    Solves on a few vertices, re-checks all of them with numpy and adds the most
    violated, until every vertex satisfies the inequality or the LMI on the active set
    has no strictly feasible point.  The returned max_eig is over all K vertices.
    """
    t0 = time.perf_counter()
    solver = check_solver(solver)
    As = np.asarray(As, dtype=float)
    order = np.argsort(matignon_margins(As, alpha))
    active = list(order[:initial])
    X, status, mx, mp = None, "not run", np.inf, -np.inf
    it = 0
    while it < max_iter:
        it += 1
        X, status = _common_lyapunov(As[active], alpha, solver)
        mx, mp, per, (tl, tp) = _recheck(As, X, alpha)
        if mx < -tl and mp > tp:
            break
        sub_mx = per[active].max() if X is not None else np.inf
        if not sub_mx < -tl or not mp > tp:
            break  # no strictly feasible X even on the active subset
        worst = [i for i in np.argsort(per)[::-1] if per[i] >= -tl and i not in active]
        if not worst:
            break
        active.extend(worst[:add])
    holds = bool(mx < -tl and mp > tp)
    note = "" if holds else "no common Lyapunov matrix found on the vertices"
    return Certificate("vertex-lmi", holds, mx, mp, X, solver, status, it, len(active),
                       time.perf_counter() - t0, note)


def norm_bound_matrix(A0, M, R, X, lam, alpha):
    """The norm-bound (Lemma 4, diagonal multiplier Λ) certificate matrix, numpy."""
    Q = q_matrix(X, alpha)
    L0 = lmi_matrices(A0[None], X, alpha)[0]
    if alpha < 1:
        Mx, Y = M, R @ Q
    else:
        theta = sector_angle(alpha)
        Theta = np.array([[np.sin(theta), -np.cos(theta)], [np.cos(theta), np.sin(theta)]])
        Mx, Y = np.kron(Theta, M), np.kron(np.eye(2), R @ Q)
    Lam = np.diag(lam)
    return np.block([[L0 + Mx @ Lam @ Mx.T, Y.T], [Y, -Lam]])


def norm_bound_certificate(A0, M, R, alpha: float, solver: str = "CLARABEL") -> Certificate:
    """Common X for A0 + M diag(δ) R, |δ| <= 1, by the norm bound with a diagonal multiplier.

    Sym(Mx F Y) ≼ Mx Λ Mxᵀ + Yᵀ Λ⁻¹ Y for diagonal Λ ≻ 0 commuting with F; Schur complement.
    """
    t0 = time.perf_counter()
    solver = check_solver(solver)
    A0, M, R = (np.asarray(v, dtype=float) for v in (A0, M, R))
    N, q = M.shape
    V = _LyapunovVariables(N, alpha)
    t = cp.Variable()
    if alpha < 1:
        lam = cp.Variable(q)
        Mx, Y = M, R @ V.Q
    else:
        lam = cp.Variable(2 * q)
        theta = sector_angle(alpha)
        Theta = np.array([[np.sin(theta), -np.cos(theta)], [np.cos(theta), np.sin(theta)]])
        Mx = np.kron(Theta, M)
        RQ = R @ V.Q
        Z = np.zeros((q, N))
        Y = cp.bmat([[RQ, Z], [Z, RQ]])
    L0 = V.lmi(A0)
    Lam = cp.diag(lam)
    big = cp.bmat([[L0 + Mx @ Lam @ Mx.T, Y.T], [Y, -Lam]])
    cons = list(V.constraints) + [
        sym(V.pos) >> t * np.eye(V.pos.shape[0]),
        sym(big) << -t * np.eye(big.shape[0]),
        lam >= 0,
        t <= 1,
    ]
    prob = cp.Problem(cp.Maximize(t), cons)
    status = solve_problem(prob, solver)[0]
    X = V.value() if V.XR.value is not None else None
    if X is None or lam.value is None:
        mx, mp = np.inf, -np.inf
    else:
        big_np = norm_bound_matrix(A0, M, R, X, np.asarray(lam.value), alpha)
        mx = float(np.linalg.eigvalsh(sym(big_np))[-1])
        mp = float(np.linalg.eigvalsh(positivity_matrix(X))[0])
        tl = CERT_TOL * float(np.abs(big_np).sum())
        tp = CERT_TOL * float(np.abs(X).sum())
    holds = bool(mx < -tl and mp > tp) if X is not None and lam.value is not None else False
    return Certificate("norm-bound-lmi", holds, mx, mp, X, solver, status, 1, 0,
                       time.perf_counter() - t0,
                       "" if holds else "norm-bound LMI has no strictly feasible point")


@dataclass
class Verification:
    """The outcome of :func:`verify`: verdict, margins (radians), certificate, counterexample."""

    verdict: str  # "certified" | "violated" | "inconclusive"
    alpha: float
    nominal_margin: float
    worst_vertex_margin: float | None
    vertices_checked: int
    vertex_count: int
    worst_sample_margin: float | None
    samples_checked: int
    seed: int | None
    certificate: Certificate
    counterexample: dict | None
    worst_member: tuple[np.ndarray, np.ndarray] | None = None
    worst_margin: float | None = None
    worst_kind: str = ""  # "vertex I" or "sample I"
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        return {"certified": 0, "violated": 1, "inconclusive": 3}[self.verdict]

    def to_dict(self) -> dict:
        return {
            "verdict": self.verdict,
            "nominal_margin": self.nominal_margin,
            "worst_vertex_margin": self.worst_vertex_margin,
            "vertices_checked": self.vertices_checked,
            "vertex_count": self.vertex_count,
            "worst_sample_margin": self.worst_sample_margin,
            "samples_checked": self.samples_checked,
            "seed": self.seed,
            "worst_member": self.worst_kind,
            "worst_margin": self.worst_margin,
            "certificate": self.certificate.to_dict(),
            "counterexample": self.counterexample,
            "seconds": round(self.seconds, 4),
        }


def _members_closed_loop(As, Bs, C, controller, chunk=16384):
    parts = [closed_loop_batch(As[s], Bs[s], C, controller) for s in iter_chunks(len(As), chunk)]
    return np.concatenate(parts)


def open_loop(plant: IntervalPlant) -> Controller:
    """The zero static gain: its closed loop is the open-loop plant."""
    return Controller.static(np.zeros((plant.l, plant.m)))


def verify(
    plant: IntervalPlant,
    controller: Controller | None = None,
    samples: int = DEFAULT_SAMPLES,
    seed: int | None = 0,
    vertex_limit: int = DEFAULT_VERTEX_LIMIT,
    solver: str = "CLARABEL",
    certificate: bool = True,
) -> Verification:
    """Robust stability of the interval closed loop (eq. 19-20), or of the open-loop plant.

    Necessary test: Matignon margins at every vertex (when 2^k <= vertex_limit) and at
    ``samples`` seeded uniform interior members; an unstable member is a counterexample
    (verdict ``violated``).  Sufficient test: a common Lyapunov matrix at every vertex
    (``vertex-lmi``) or, for larger boxes, the norm-bound LMI; ``certified`` only if it is
    re-checked with numpy.  Otherwise ``inconclusive``.
    """
    t0 = time.perf_counter()
    controller = open_loop(plant) if controller is None else controller
    controller.check_fits(plant)
    if samples < 0:
        raise ValueError("samples must be >= 0")
    alpha, C = plant.alpha, plant.C
    A0, B0 = plant.nominal()
    nominal = matignon_margin(closed_loop(A0, B0, C, controller), alpha)

    k = plant.uncertain_entries
    enumerate_vertices = 2**k <= vertex_limit
    candidates = []  # (margin, kind, A, B)
    Acl_vertices = None
    worst_v = None
    if enumerate_vertices:
        Av, Bv = plant.vertices()
        Acl_vertices = _members_closed_loop(Av, Bv, C, controller)
        mv = matignon_margins(Acl_vertices, alpha)
        i = int(np.argmin(mv))
        worst_v = float(mv[i])
        candidates.append((worst_v, f"vertex {i}", Av[i], Bv[i]))
    worst_s = None
    if samples and not plant.is_certain:
        As, Bs = plant.sample(samples, seed)
        ms = matignon_margins(_members_closed_loop(As, Bs, C, controller), alpha)
        i = int(np.argmin(ms))
        worst_s = float(ms[i])
        candidates.append((worst_s, f"sample {i}", As[i], Bs[i]))
    candidates.append((nominal, "nominal", A0, B0))
    worst_margin, worst_kind, wA, wB = min(candidates, key=lambda c: c[0])

    counterexample = None
    if worst_margin < 0:
        Acl = closed_loop(wA, wB, C, controller)
        eig = np.linalg.eigvals(Acl)
        counterexample = {
            "member": worst_kind,
            "A": wA.tolist(),
            "B": wB.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in eig],
            "margin": float(worst_margin),
        }
        cert = Certificate("none", False, note="skipped: a member of the family is unstable")
    elif not certificate:
        cert = Certificate("none", False, note="not requested")
    elif enumerate_vertices:
        cert = vertex_certificate(Acl_vertices, alpha, solver)
    else:
        A_cl0, M, R = closed_loop_factors(plant, controller)
        cert = norm_bound_certificate(A_cl0, M, R, alpha, solver)

    if counterexample is not None:
        verdict = "violated"
    elif cert.holds:
        verdict = "certified"
    else:
        verdict = "inconclusive"
    return Verification(
        verdict=verdict,
        alpha=alpha,
        nominal_margin=nominal,
        worst_vertex_margin=worst_v,
        vertices_checked=len(Acl_vertices) if Acl_vertices is not None else 0,
        vertex_count=2**k,
        worst_sample_margin=worst_s,
        samples_checked=samples if not plant.is_certain else 0,
        seed=seed,
        certificate=cert,
        counterexample=counterexample,
        worst_member=(wA, wB),
        worst_margin=float(worst_margin),
        worst_kind=worst_kind,
        seconds=time.perf_counter() - t0,
    )
