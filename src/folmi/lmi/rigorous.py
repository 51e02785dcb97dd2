"""Rigorous re-checks: every rounding error of forming and testing an LMI is bounded.

A certificate holds only if it holds for the *exact* data: the exact closed loop of every
member (computed from the exact float entries of A, B, C and the controller), the exact
θ(α), and the exact matrix X that the certificate stores.  Everything is computed in
double precision with midpoint-radius ("ball") arithmetic: each quantity is a centre and
an entrywise bound of its distance to the exact value, with the a-priori bounds
|fl(x ∘ y) − x ∘ y| <= u|x ∘ y| and |fl(XY) − XY| <= γ_k |X||Y| (Higham, Thm. 3.5),
γ_k = k u / (1 − k u), u = 2⁻⁵³.  Bounds are themselves rounded, so each is inflated by
a factor 1 + 1e-12, far above the relative rounding of the few operations that form it.

Definiteness is proved by Rump's floating-point Cholesky test (BIT 46, 2006): if the
floating-point Cholesky factorisation of fl(A − cI) runs to completion with
c >= Σ_j (j + 2) u a_jj + ‖ΔA‖₂ + 6n(n + max a_jj) η (η the smallest subnormal), then
every symmetric A + ΔA is positive definite.  ‖ΔA‖₂ is bounded by the Frobenius norm of
the radius.  Diagonal scaling by powers of two (exact) is applied first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .region import sector_angle, uses_lemma3

__all__ = ["Ball", "ball", "as_ball", "scalar_ball", "bmatmul", "spd_proof",
           "rigorous_sector", "cos_sin_ball", "hermitian_problem", "SpdProof", "U"]

U = 2.0**-53  # unit roundoff (round to nearest)
ETA = 2.0**-1074  # smallest positive subnormal
INFL = 1.0 + 1e-12  # inflation of computed bounds (covers their own rounding)
# Proofs hold for every order within ALPHA_REL·α of the double α they are given: this covers
# the rounding of α as written (u) and of α' = α + 2δ/π for a stability margin δ (a few u).
ALPHA_REL = 16 * U


def gamma(k: int) -> float:
    """γ_k = k u / (1 − k u), inflated."""
    return k * U / (1 - k * U) * INFL


@dataclass(frozen=True)
class Ball:
    """An array of balls: exact values lie within ``rad`` (entrywise) of ``mid``."""

    mid: np.ndarray
    rad: np.ndarray

    @property
    def T(self) -> Ball:
        return Ball(np.swapaxes(self.mid, -1, -2), np.swapaxes(self.rad, -1, -2))

    def __add__(self, other: Ball) -> Ball:
        m = self.mid + other.mid
        return Ball(m, (self.rad + other.rad + U * np.abs(m)) * INFL + ETA)

    def __neg__(self) -> Ball:
        return Ball(-self.mid, self.rad)

    def __sub__(self, other: Ball) -> Ball:
        return self + (-other)

    def scale(self, s: Ball) -> Ball:
        """Scalar ball s (mid, rad floats) times this array."""
        m = s.mid * self.mid
        r = (abs(s.mid) * self.rad + s.rad * np.abs(self.mid) + s.rad * self.rad
             + U * np.abs(m)) * INFL + ETA
        return Ball(m, r)

    @property
    def upper_abs(self) -> np.ndarray:
        return (np.abs(self.mid) + self.rad) * INFL

    def __getitem__(self, key) -> Ball:
        return Ball(self.mid[key], self.rad[key])

    def scale_eye(self, shape: tuple) -> Ball:
        """This scalar ball times the identity, broadcast to a stack of ``shape`` (exact)."""
        eye = np.broadcast_to(np.eye(shape[-1]), shape)
        return Ball(self.mid * eye, self.rad * eye)

    @property
    def finite(self) -> bool:
        """True if every centre and radius is finite (an overflow proves nothing)."""
        return bool(np.all(np.isfinite(self.mid)) and np.all(np.isfinite(self.rad)))


def as_ball(x) -> Ball:
    """A ball as it is; an array as an exact ball."""
    return x if isinstance(x, Ball) else ball(x)


def scalar_ball(x) -> Ball:
    """A ball containing the exact value of the scalar x (an :class:`folmi.exactnum.Exact`
    or a double, exact as it is)."""
    from fractions import Fraction

    from ..exactnum import fraction, up

    q = fraction(x)
    f = float(x)
    d = abs(q - Fraction(f))
    return Ball(np.float64(f), np.float64(up(d) if d else 0.0))


def hermitian_problem(X, alpha: float) -> str:
    """Why X cannot carry a Lemma 2 / Lemma 3 certificate ("" if it can): X must be finite,
    square and exactly Hermitian for α < 1, exactly real symmetric for α >= 1."""
    X = np.asarray(X)
    if X.ndim != 2 or X.shape[0] != X.shape[1] or not X.size:
        return f"is not a square matrix (shape {X.shape})"
    if not np.all(np.isfinite(X)):
        return "is not finite"  # pragma: no mutate
    if uses_lemma3(alpha):
        if np.iscomplexobj(X) and np.any(np.imag(X) != 0):
            return "is complex (alpha >= 1 needs a real symmetric X)"  # pragma: no mutate
        if np.any(np.real(X) != np.real(X).T):
            return "is not exactly symmetric"  # pragma: no mutate
    elif np.any(X != np.conj(X).T):
        return "is not exactly Hermitian"  # pragma: no mutate
    return ""


def ball(x, rad=None) -> Ball:
    """An exact array (rad = 0) or a ball with the given radius."""
    x = np.asarray(x, dtype=float)
    return Ball(x, np.zeros_like(x) if rad is None else np.broadcast_to(rad, x.shape).copy())


def bmatmul(a: Ball, b: Ball) -> Ball:
    """Ball product: the exact product of any members lies in the result."""
    k = a.mid.shape[-1]
    m = a.mid @ b.mid
    am, bm = np.abs(a.mid), np.abs(b.mid)
    r = am @ (b.rad + gamma(k) * bm) + a.rad @ (bm + b.rad)  # two products, not three
    return Ball(m, r * INFL + (k + 1) * ETA)


def block(rows: list[list[Ball]]) -> Ball:
    """Block matrix of balls (stacks along the leading axes too)."""
    mid = np.concatenate([np.concatenate([b.mid for b in r], axis=-1) for r in rows], axis=-2)
    rad = np.concatenate([np.concatenate([b.rad for b in r], axis=-1) for r in rows], axis=-2)
    return Ball(mid, rad)


def cos_sin_ball(alpha: float) -> tuple[Ball, Ball]:
    """Balls containing cos θ and sin θ for the exact θ(α) of Lemma 2 or 3.

    θ̂ = fl((1 − α)π̂/2) or fl(π̂ − απ̂/2) is within 8u·max(1, θ̂) of θ (π̂ = fl(π) is
    within 1.3e-16 of π); numpy's cos/sin are within 1 ulp; |cos'|, |sin'| <= 1.  The balls
    hold for every order within ALPHA_REL·α of α.  Lemma 3 at an exact order just below 1
    proves a narrower region (sound); Lemma 2 within that distance of 1 would not, so its
    balls are NaN there (nothing is proved).
    """
    if not uses_lemma3(alpha) and alpha * (1 + ALPHA_REL) >= 1:  # Lemma 2 may not apply
        nan = Ball(np.float64(np.nan), np.float64(np.nan))
        return nan, nan
    th = sector_angle(alpha)
    err = 8 * U * max(1.0, abs(th)) + 4 * U + ALPHA_REL * alpha * np.pi / 2
    c, s = np.cos(th), np.sin(th)
    return Ball(np.float64(c), np.float64(err)), Ball(np.float64(s), np.float64(err))


def q_ball(X: np.ndarray, alpha: float) -> Ball:
    """Q = 2(cos θ X_R − sin θ X_I) (Lemma 2) or X (Lemma 3), for the exact stored X."""
    if uses_lemma3(alpha):
        return ball(np.real(X))
    c, s = cos_sin_ball(alpha)
    XR, XI = ball(np.real(X)), ball(np.imag(X))
    two = Ball(np.float64(2.0), np.float64(0.0))
    return (XR.scale(c) - XI.scale(s)).scale(two)


def rigorous_sector(W: Ball, alpha: float) -> Ball:
    """Ball of Sym(W) (eq. 13) or Sym(Θ ⊗ W) (eq. 16) with the exact Θ(α)."""
    S = W + W.T
    if not uses_lemma3(alpha):
        return S
    c, s = cos_sin_ball(alpha)
    D = W - W.T
    return block([[S.scale(s), -D.scale(c)], [D.scale(c), S.scale(s)]])


@dataclass(frozen=True)
class SpdProof:
    """Per matrix: proved positive definite, and the shift c the proof used."""

    ok: np.ndarray  # (K,) bool
    shift: np.ndarray  # (K,) float: Rump's c including the perturbation bound


def _cholesky_ok(A: np.ndarray) -> np.ndarray:
    """Whether the floating-point Cholesky factorisation of each matrix completes."""
    try:
        L = np.linalg.cholesky(A)  # pragma: no mutate
        return np.all(np.isfinite(L), axis=(-2, -1))
    except np.linalg.LinAlgError:
        out = np.zeros(A.shape[0], dtype=bool)
        for i in range(A.shape[0]):
            try:
                out[i] = bool(np.all(np.isfinite(np.linalg.cholesky(A[i]))))
            except np.linalg.LinAlgError:
                out[i] = False
        return out


def spd_proof(B: Ball) -> SpdProof:
    """Prove that every symmetric matrix in each ball of a stack (K, n, n) is ≻ 0 (Rump)."""
    mid = np.asarray(B.mid, dtype=float)
    if mid.ndim == 2:
        mid, rad = mid[None], np.asarray(B.rad)[None]
    else:
        rad = np.asarray(B.rad)
    K, n, _ = mid.shape
    # The exact matrix is symmetric (callers check it: hermitian_problem), so it lies in the
    # transposed ball too and hence within max(rad, radᵀ) of (mid + midᵀ)/2, whose own
    # rounding (u relative, and an underflow of the halving) is added.
    asym = mid != np.swapaxes(mid, -1, -2)  # where the halving of the sum rounds
    mid = (mid + np.swapaxes(mid, -1, -2)) / 2
    rad = np.maximum(rad, np.swapaxes(rad, -1, -2))
    if np.any(asym):
        rad = np.where(asym, (rad + U * np.abs(mid)) * INFL + ETA, rad)
    diag = np.diagonal(mid, axis1=-2, axis2=-1)
    ok = np.all(diag > 0, axis=-1) & np.all(np.isfinite(mid), axis=(-2, -1)) \
        & np.all(np.isfinite(rad), axis=(-2, -1))
    shift = np.full(K, np.inf)
    if not np.any(ok):
        return SpdProof(ok, shift)
    # van der Sluis scaling by powers of two (exact): diagonal in [1/4, 1)
    with np.errstate(divide="ignore", invalid="ignore"):  # pragma: no mutate
        d = np.where(diag > 0, 2.0 ** (-np.ceil(0.5 * np.log2(np.where(diag > 0, diag, 1.0)))),
                     1.0)
    Dm = d[:, :, None] * d[:, None, :]
    A = mid * Dm
    R = rad * Dm
    aii = np.diagonal(A, axis1=-2, axis2=-1)
    alpha_j = (np.arange(1, n + 1) + 2) * U * INFL  # dense: j − 1 entries left of the diagonal
    pert = np.sqrt(np.sum(R * R, axis=(-2, -1))) * INFL  # ‖ΔA‖₂ <= ‖ΔA‖_F
    c = (np.sum(alpha_j * aii, axis=-1) + pert + 6 * n * (n + aii.max(axis=-1)) * ETA) * INFL
    As = A.copy()
    idx = np.arange(n)
    shifted = As[:, idx, idx] - c[:, None]
    As[:, idx, idx] = np.nextafter(shifted, -np.inf)  # <= the exact a_ii − c
    good = ok & np.all(As[:, idx, idx] > 0, axis=-1)
    res = np.zeros(K, dtype=bool)
    if np.any(good):
        res[good] = _cholesky_ok(As[good])
    shift[ok] = c[ok] / np.min(d[ok] ** 2, axis=-1)  # in the units of the unscaled matrix
    return SpdProof(res & ok, shift)
