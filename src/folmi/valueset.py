"""Zero exclusion: a value-set certificate of robust stability for a box of closed loops.

For a fixed controller the closed loop is affine in the uncertain entries,
A_cl(δ) = A_cl0 + Σ δ_i E_i, and every E_i has rank one (an entry of A, or an entry of B
times a row of the controller), so p(s, δ) = det(sI − A_cl(δ)) is *multi-affine* in δ: on a
box it is the multilinear interpolation of its vertex values, with weights >= 0 that sum
to 1.  Hence, for every member of the box, p(s, δ) lies in the convex hull of the vertex
values p(s, v), and so does each coefficient c_k(δ) of the characteristic polynomial.

The box is robustly stable (every eigenvalue in |arg λ| > απ/2) iff one member is stable
and no member has an eigenvalue on the boundary rays s = ω e^{±iαπ/2}, ω >= 0 (the
eigenvalues move continuously and the box is connected).  This module proves the second
part: it covers [0, R] (R bounds the spectral radius of every member) by intervals
[c − h, c + h] on each of which a direction u separates 0 from the vertex values,

    min_v Re(ū p(s(c), v)) > h · sup |∂p/∂ω|,   sup |∂p/∂ω| <= Σ_k k max_v |c_k(v)| (c + h)^{k−1},

so that Re(ū p(s(ω), δ)) > 0 for every ω in the interval and every δ in the box.  The
coefficients are computed in ball arithmetic from the exact vertex closed loops
(Faddeev-LeVerrier), and every evaluation carries its rounding bound, so a ``holds`` is a
proof for the exact data.  The convex hull overestimates the value set by O(w²) on a box of
width w, so on sub-boxes (branch and bound) the test converges to the exact answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lmi.rigorous import ALPHA_REL, ETA, INFL, Ball, U, ball, bmatmul, gamma

__all__ = ["ZeroExclusion", "zero_exclusion", "charpoly_ball"]

MAX_INTERVALS = 4096  # frequency intervals per box before the test gives up
MAX_ROUNDS = 48  # bisection rounds of the frequency intervals


@dataclass
class ZeroExclusion:
    """Outcome of :func:`zero_exclusion` on one box."""

    holds: bool
    intervals: int  # frequency intervals that cover [0, R]
    omega_max: float  # R: no member has an eigenvalue of modulus >= R (inf: overflow)
    omega: float | None = None  # a frequency where the test failed
    scores: np.ndarray | None = None  # per uncertain entry: how much splitting it helps
    note: str = ""


def _ball_eye_scale(c: Ball, n: int) -> Ball:
    """c_b I for a stack of scalar balls c (V,): exact (products with 0 and 1)."""
    eye = np.eye(n)
    return Ball(c.mid[:, None, None] * eye, c.rad[:, None, None] * eye)


def charpoly_ball(A: Ball) -> Ball:
    """Balls (V, N + 1) of the coefficients c_0..c_N (c_N = 1) of det(sI − A) for a stack
    of ball matrices A (V, N, N), by Faddeev-LeVerrier:  M_1 = I, c_{N−k} = −tr(A M_k)/k,
    M_{k+1} = A M_k + c_{N−k} I."""
    V, N, _ = A.mid.shape
    coef_mid = np.zeros((V, N + 1))
    coef_rad = np.zeros((V, N + 1))
    coef_mid[:, N] = 1.0
    M = ball(np.broadcast_to(np.eye(N), (V, N, N)).copy())
    for k in range(1, N + 1):
        AM = bmatmul(A, M)
        d_mid = np.trace(AM.mid, axis1=-2, axis2=-1)
        d_rad = (np.trace(AM.rad, axis1=-2, axis2=-1)
                 + gamma(N) * np.sum(np.abs(np.diagonal(AM.mid, axis1=-2, axis2=-1)), -1))
        inv = Ball(np.float64(-1.0 / k), np.float64(U / k))  # −1/k within u/k
        c = Ball(d_mid, d_rad * INFL).scale(inv)
        coef_mid[:, N - k], coef_rad[:, N - k] = c.mid, c.rad
        if k < N:
            M = AM + _ball_eye_scale(c, N)
    return Ball(coef_mid, coef_rad)


def _basis(omega: np.ndarray, phi: float, N: int) -> Ball:
    """Balls (N + 1, 2G): ω^k cos kφ, then ω^k sin kφ, for the exact φ = απ/2 (φ̂ within
    8u·max(1, φ̂) of it; numpy's cos and sin within 1 ulp; |d/dφ| <= k)."""
    k = np.arange(N + 1)[:, None]
    w = omega[None, :]
    pw = w ** k  # within γ_k relative (repeated products; numpy's pow is more accurate)
    err_phi = 8 * U * max(1.0, abs(phi)) + ALPHA_REL * abs(phi)  # φ for α within ALPHA_REL
    ang = k * phi
    eps = k * err_phi + gamma(1) * np.abs(ang) + 4 * U  # |fl(cos kφ̂) − cos kφ|
    ones = np.ones((1, w.shape[1]))
    t = np.concatenate([np.cos(ang) * ones, np.sin(ang) * ones], axis=1)
    pw = np.concatenate([pw, pw], axis=1)
    rad = (np.abs(pw) * eps + gamma(int(N) + 2) * np.abs(pw) * (np.abs(t) + eps)) * INFL \
        + (N + 2) * ETA  # underflow of ω^k (k products) and of ω^k·cos kφ
    return Ball(pw * t, rad)


CHUNK = 2**14  # vertices whose closed loops are formed at once
BLOCK = 2**19  # vertex values p(s, v) evaluated at once (vertices x frequencies)


def loop_scale(plant, controller, decay=0.0) -> float:
    """A power of two 2^e >= a bound of ‖A_cl + σI‖_∞ over the box, from entrywise bounds of
    |A|, |B|, |C| and |K| (inf if it overflows).  Dividing the closed loops by it is exact
    up to underflow and keeps every coefficient of the characteristic polynomial within
    binomial size: no overflow for any scaling of the data."""
    from .models import augmented

    def absmax(X) -> np.ndarray:
        rlo, rhi = X.bound_radii()
        return np.maximum(np.abs(X.lower) + rlo, np.abs(X.upper) + rhi)

    with np.errstate(over="ignore", invalid="ignore"):
        Ah, Bh, Ch = augmented(absmax(plant.A)[None], absmax(plant.B)[None],
                               np.abs(plant.C) + plant.C_radius, controller.order)
        K = np.abs(controller.matrix()) + controller.matrix_radius()
        bound = (Ah[0] + Bh[0] @ K @ Ch).sum(axis=-1).max(initial=0.0) * 2 + float(decay) * 2
    if not np.isfinite(bound):
        return np.inf
    return float(2.0 ** np.ceil(np.log2(bound))) if bound > 0 else 1.0


def _coefficients(plant, controller, decay, scale: float) -> tuple[Ball, np.ndarray, float]:
    """Coefficient balls (V, N + 1) at all 2^k vertices of (A_cl + σI) / scale (formed in
    chunks, so memory stays bounded), upper bounds K_k of max_v |c_k(v)|, and one of the
    largest ∞-norm of a scaled vertex closed loop."""
    from .certificates import ball_closed_loops, plant_vertex_balls

    k = plant.uncertain_entries
    V = 2**k
    mid = rad = None
    K, row = None, 0.0
    for start in range(0, V, CHUNK):
        idx = np.arange(start, min(V, start + CHUNK), dtype=np.int64)
        Av, Bv, C = plant_vertex_balls(plant, idx)
        Acl = ball_closed_loops(Av, Bv, C, controller, decay)
        Acl = Ball(Acl.mid / scale, Acl.rad / scale * INFL + ETA)  # exact but for underflow
        c = charpoly_ball(Acl)
        if mid is None:
            mid, rad = np.empty((V, c.mid.shape[1])), np.empty((V, c.mid.shape[1]))
            K = np.zeros(c.mid.shape[1])
        mid[idx[0]:idx[-1] + 1], rad[idx[0]:idx[-1] + 1] = c.mid, c.rad
        K = np.maximum(K, c.upper_abs.max(axis=0))
        row = max(row, float(np.max(np.sum(Acl.upper_abs, axis=-1))) * INFL)
    return Ball(mid, rad), K * INFL, row


def _blocks(V: int, G: int):
    step = max(1, BLOCK // max(G, 1))
    for start in range(0, V, step):
        yield slice(start, min(V, start + step))


def _values(coef: Ball, basis: Ball, sl: slice) -> tuple[Ball, Ball]:
    """Balls of Re and Im p(s(c), v) for the vertices in ``sl``: (V_sl, G) each, from the
    :func:`_basis` of the frequencies c (one product for Re and Im)."""
    G = basis.mid.shape[1] // 2
    P = bmatmul(Ball(coef.mid[sl], coef.rad[sl]), basis)
    return Ball(P.mid[:, :G], P.rad[:, :G]), Ball(P.mid[:, G:], P.rad[:, G:])


def _column(coef: Ball, omega: float, phi: float) -> tuple[Ball, Ball]:
    """Re and Im p(s(ω), v) at one frequency for every vertex: balls (V, 1)."""
    basis = _basis(np.array([omega]), phi, coef.mid.shape[1] - 1)
    parts = [_values(coef, basis, sl) for sl in _blocks(coef.mid.shape[0], 1)]
    return (Ball(np.concatenate([p[0].mid for p in parts]),
                 np.concatenate([p[0].rad for p in parts])),
            Ball(np.concatenate([p[1].mid for p in parts]),
                 np.concatenate([p[1].rad for p in parts])))


def _hull_direction(x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """A unit vector u with min_v u·(x_v, y_v) as large as possible: the direction of the
    point of the convex hull of the points closest to 0; None if 0 lies in the hull.  (Only
    the choice of u depends on this; the margin it gives is re-evaluated rigorously.)"""
    pts = np.column_stack([x, y])
    cand = _outside_octagon(pts) if len(pts) > 4096 else pts
    try:
        from scipy.spatial import ConvexHull, QhullError

        try:
            ring = cand[ConvexHull(cand).vertices]  # counter-clockwise
        except (QhullError, ValueError):  # collinear or too few points: all of them
            ring = cand[np.unique(cand, axis=0, return_index=True)[1]]
            if len(ring) > 1:
                d = ring[-1] - ring[0]
                ring = ring[np.argsort(ring @ d)][[0, -1]]  # a segment's two ends
    except ImportError:  # pragma: no cover - scipy is a dependency
        ring = cand
    a, b = ring, np.roll(ring, -1, axis=0)
    e = b - a
    if len(ring) >= 3 and np.all(a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0] > 0):
        return None  # 0 strictly left of every counter-clockwise edge: inside the hull
    ee = np.einsum("ij,ij->i", e, e)
    t = np.clip(np.where(ee > 0, -np.einsum("ij,ij->i", a, e) / np.where(ee > 0, ee, 1), 0),
                0, 1)
    q = a + t[:, None] * e  # the nearest point of each edge
    nq = np.hypot(q[:, 0], q[:, 1])
    i = int(np.argmin(nq))
    if not nq[i] > 0:
        return None
    u = q[i] / nq[i]
    return u if (pts @ u).min() > 0 else None


def _outside_octagon(pts: np.ndarray) -> np.ndarray:
    """The points that can be vertices of the convex hull: the extreme points in 16
    directions, and the points not strictly inside the polygon they span (Akl-Toussaint)."""
    x, y = pts[:, 0], pts[:, 1]
    ext = np.unique([int(np.argmax(np.cos(t) * x + np.sin(t) * y))  # one vector at a time
                     for t in np.arange(16) * (np.pi / 8)])
    poly = pts[ext]
    poly = poly[np.argsort(np.arctan2(*(poly - poly.mean(axis=0)).T[::-1]))]  # CCW
    if len(poly) < 3:
        return pts
    a, e = poly, np.roll(poly, -1, axis=0) - poly
    inside = np.ones(len(pts), dtype=bool)
    for (ax, ay), (ex, ey) in zip(a, e, strict=True):
        inside &= ex * (y - ay) - ey * (x - ax) > 0
    return np.concatenate([poly, pts[~inside]])


def zero_exclusion(plant, controller, decay: float = 0.0, alpha: float | None = None,
                   max_intervals: int = MAX_INTERVALS) -> ZeroExclusion:
    """Prove that no member of the box has an eigenvalue on |arg s| = απ/2 (see module).

    ``plant``: the box (its vertices are the exact bounds); ``decay`` σ >= 0 tests the
    eigenvalues of A_cl + σI; ``alpha`` overrides the plant's order (a stability margin).
    Together with one stable member, ``holds`` proves the whole box robustly stable.
    Memory is bounded: vertices are handled in chunks (2^20 vertices take about 100 MB).
    """
    alpha = plant.alpha if alpha is None else float(alpha)
    scale = loop_scale(plant, controller, decay)  # eigenvalues / scale: the same sectors
    if not np.isfinite(scale):
        return ZeroExclusion(False, 0, np.inf, note="closed-loop entries overflow")
    coef, K, row = _coefficients(plant, controller, decay, scale)  # |c_k(δ)| <= K_k
    V, N = coef.mid.shape[0], coef.mid.shape[1] - 1
    if not (coef.finite and np.all(np.isfinite(K)) and np.isfinite(row)):  # fail closed
        return ZeroExclusion(False, 0, np.inf, note="characteristic polynomial overflows")
    R = float(min(row, max(1.0, K[:N].sum()))) * (1 + 1e-9) + 1e-300
    phi = alpha * np.pi / 2
    kk = np.arange(N + 1)
    centre = Ball(coef.mid.mean(axis=0)[None], np.zeros((1, N + 1)))  # p at the box centre

    def dbound(b: np.ndarray) -> np.ndarray:  # Σ_k k K_k b^{k−1} >= |∂p/∂ω| on [0, b]
        return (K[1:, None] * kk[1:, None] * b[None, :] ** (kk[1:, None] - 1)).sum(0) \
            * (1 + 1e-10)

    edges = np.linspace(0.0, R, 65)
    lo, hi = edges[:-1], edges[1:]
    inherited = np.full((len(lo), 2), np.nan)  # a hull direction found for the parent
    done = 0
    for _ in range(MAX_ROUNDS):
        c = (lo + hi) / 2
        h = np.maximum(c - lo, hi - c) * (1 + 4 * U)
        basis = _basis(c, phi, N)  # once per round, for every block of vertices
        cr, ci = _values(centre, basis, slice(0, 1))
        dirs = [_unit(cr.mid[0], ci.mid[0])]  # the centre's value, and the parent's choice
        has = ~np.isnan(inherited[:, 0])
        if has.any():
            dirs.append((np.where(has, inherited[:, 0], 0.0), np.where(has, inherited[:, 1], 0.0)))
        margs = [np.full(len(c), np.inf) for _ in dirs]
        for sl in _blocks(V, len(c)):
            Pr, Pi = _values(coef, basis, sl)  # balls of p(s(c), v)
            for m, (ur, ui) in zip(margs, dirs, strict=True):
                np.minimum(m, _margins(Pr, Pi, ur, ui), out=m)
        marg = np.max(margs, axis=0)
        best = np.where((np.argmax(margs, axis=0) == 1)[:, None],
                        np.column_stack(dirs[-1]), inherited)
        need = h * dbound(hi) + 1e-300
        bad = ~(marg > need)  # NaN or inf: not proved
        for g in np.flatnonzero(bad & (marg <= 0.5 * need)):  # try the best direction
            Pr, Pi = _column(coef, float(c[g]), phi)
            u = _hull_direction(Pr.mid[:, 0], Pi.mid[:, 0])
            if u is None:  # 0 in the hull of the vertex values at ω = c: no interval helps
                return _fail(plant, Pr.mid[:, 0] + 1j * Pi.mid[:, 0], float(c[g]) * scale,
                             done + int(np.count_nonzero(bad)), R * scale)
            u = u / (1 + 4 * U)  # |u| <= 1
            best[g] = u
            if _margins(Pr, Pi, u[:1], u[1:])[0] > need[g]:
                bad[g] = False
        done += int(np.count_nonzero(~bad))
        if not bad.any():
            return ZeroExclusion(True, done, R * scale)
        idx = np.flatnonzero(bad)
        lo, hi, cb = lo[idx], hi[idx], c[idx]
        inherited = np.concatenate([best[idx], best[idx]])
        stuck = hi - lo <= 1e-12 * np.maximum(hi, 1.0)
        if stuck.any() or done + 2 * len(lo) > max_intervals:
            g = int(idx[np.argmax(stuck)]) if stuck.any() else int(idx[np.argmin(marg[idx])])
            Pr, Pi = _column(coef, float(c[g]), phi)
            return _fail(plant, Pr.mid[:, 0] + 1j * Pi.mid[:, 0], float(c[g]) * scale,
                         done + len(lo), R * scale)
        lo, hi = np.concatenate([lo, cb]), np.concatenate([cb, hi])
    g = int(np.argmin(marg))
    Pr, Pi = _column(coef, float(c[g]), phi)
    return _fail(plant, Pr.mid[:, 0] + 1j * Pi.mid[:, 0], float(c[g]) * scale, done + len(lo),
                 R * scale)


def _unit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) / |(x, y)|, shrunk so that |u| <= 1 despite rounding ((1, 0) for 0)."""
    nrm = np.hypot(x, y)
    zero = ~(nrm > 0)
    nrm = np.where(zero, 1.0, nrm * (1 + 4 * U))
    return np.where(zero, 1.0, x) / nrm, np.where(zero, 0.0, y) / nrm


def _margins(Pr: Ball, Pi: Ball, ur: np.ndarray, ui: np.ndarray) -> np.ndarray:
    """Rigorous lower bounds (G,) of min_v Re(ū p_v) per column; −inf where |u| <= 1 is not
    certain (the derivative bound the margin is compared with assumes it)."""
    ur, ui = np.broadcast_to(ur, Pr.mid.shape[-1:]), np.broadcast_to(ui, Pr.mid.shape[-1:])
    val = Pr.mid * ur + Pi.mid * ui
    err = (Pr.rad * np.abs(ur) + Pi.rad * np.abs(ui)
           + gamma(3) * (np.abs(Pr.mid * ur) + np.abs(Pi.mid * ui))) * INFL
    unit = ur * ur + ui * ui <= 1 - 4 * U  # computed within 2u: the exact |u|² <= 1
    return np.where(unit, (val - err).min(axis=0), -np.inf)


def _fail(plant, p: np.ndarray, omega: float, intervals: int, R: float) -> ZeroExclusion:
    """The failure at frequency ω with vertex values p (V,), and split scores: for each
    uncertain entry the largest change of p between two vertices that differ in it only."""
    from .models import face_spread

    scores = face_spread(p, plant.uncertain_entries)
    return ZeroExclusion(False, intervals, R, omega, scores,
                         f"0 not separated from the value set near omega = {omega:.6g}")
